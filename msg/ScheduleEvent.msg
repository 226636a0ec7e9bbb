# One input event of a valve_sim run, as the recorder stores it for bit-exact replay: a setpoint
# command, a parameter change or a model reset, with the model step at which it took effect; or
# a declaration of what the recording lacks. Recorded on the `~/replay_schedule` channel of
# valve_sim MCAP files; never published on ROS.

uint8 KIND_COMMAND=0
uint8 KIND_PARAMETER=1
uint8 KIND_RESET=2
# The outputs of `integer_value` steps from `step` on are not all in the file (the recorder
# fell behind and thinned them); replay re-simulates through them. In the first valve's
# schedule only.
uint8 KIND_GAP=3
# Inputs were lost from `step` on (the record input queue overflowed): the file replays up to
# that step. In the first valve's schedule only.
uint8 KIND_INPUTS_LOST=4

# Where a command came from.
uint8 ORIGIN_TOPIC=0
uint8 ORIGIN_LOCKSTEP=1
uint8 ORIGIN_WATCHDOG=2
uint8 ORIGIN_PROFILE=3

# One of the KIND_* constants.
uint8 kind
# One of the ORIGIN_* constants (KIND_COMMAND only).
uint8 origin
# Number of model steps completed before the event took effect: it is applied just before that
# step, so the output recorded with MCAP sequence == step is the first one that reflects it.
# Counts every step since the start of the run and does not restart at a reset.
uint64 step
# Receive time and the sender's source time, ns (wall or sim time, by clock mode); 0 if unknown.
int64 receive_time_ns
int64 source_time_ns
# KIND_COMMAND: the setpoint exactly as received, V (NaN, inf and out-of-range values included).
float64 command_voltage
# KIND_PARAMETER: the parameter's name and new value, typed as in
# rcl_interfaces/msg/ParameterType: 2 integer, 3 double, 4 string. KIND_GAP: `integer_value`
# is the number of steps.
string parameter_name
uint8 parameter_type
int64 integer_value
float64 double_value
string string_value
