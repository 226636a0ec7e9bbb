# One closed-loop setpoint of a valve_sim run, as the recorder stores it for bit-exact replay:
# a valve's pressure setpoint (valve parameter `control` = pressure) or a joint's target (a
# joint in `position` mode), with the model step at which it took effect. Recorded on the
# `~/setpoint_schedule` channel of valve_sim MCAP files whose run has a valve not in `voltage`
# mode; never published on ROS.

# A valve's pressure setpoint, Pa absolute (chamber A).
uint8 KIND_PRESSURE=0
# A joint's target: position (m or rad), velocity and effort feed-forward.
uint8 KIND_TARGET=1

# One of the KIND_* constants.
uint8 kind
# Number of model steps completed before it took effect, as in ScheduleEvent: it is applied
# just before that step. Counts every step since the start of the run.
uint64 step
# Receive time and the sender's source time, ns (wall or sim time, by clock mode); 0 if unknown.
int64 receive_time_ns
int64 source_time_ns
# KIND_PRESSURE: the valve's index in the run's valves; KIND_TARGET: the joint's index in the
# run's joints.
uint32 index
# KIND_PRESSURE: the setpoint, Pa; KIND_TARGET: the target position. Exactly as received
# (NaN and out-of-range values included: the model refuses or limits them again on replay).
float64 value
# KIND_TARGET: velocity (m/s or rad/s) and effort (N or N m) feed-forward; 0: none.
float64 velocity
float64 effort
