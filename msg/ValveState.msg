# Complete state of one simulated valve_sim spool valve at one output tick.
# SI units throughout; pressures are absolute. Published on `state`.

# Flow regime of the metering edge currently connected to working port A.
uint8 FLOW_REGIME_CLOSED=0
uint8 FLOW_REGIME_LAMINAR=1
uint8 FLOW_REGIME_SUBSONIC=2
uint8 FLOW_REGIME_CHOKED=3

# Stamp of the tick (wall or sim time, by clock_mode); frame_id is the node's name.
std_msgs/Header header
# Output tick counter since start or the last reset.
uint64 tick
# Setpoint as last received, V (the last finite one).
float64 command_voltage
# Setpoint after clamping to [0, 10] V and watchdog, V. 5 V is the closed centre.
float64 applied_voltage
# Solenoid control force, N.
float64 control_force
# Spool position from the centre, m; positive opens supply -> A (setpoint above 5 V).
float64 spool_position
# Spool velocity, m/s.
float64 spool_velocity
# Spool position over its travel x_max, in [-1, 1].
float64 normalized_opening
# Mass flow through each metering edge, kg/s, positive in the edge's nominal direction.
float64 mass_flow_supply_to_a
float64 mass_flow_a_to_exhaust
float64 mass_flow_supply_to_b
float64 mass_flow_b_to_exhaust
# Net mass flow into chamber A, kg/s.
float64 mass_flow
# Net volume flow into chamber A at chamber conditions, m^3/s (eq. 2).
float64 volume_flow
# Net volume flow into chamber A at DIN 1343 normal conditions (273.15 K, 101325 Pa), m^3/s.
float64 standard_volume_flow
# Chamber pressures, Pa absolute. With one chamber, pressure_b is the exhaust pressure.
float64 pressure_a
float64 pressure_b
# Supply and exhaust pressures, Pa absolute.
float64 supply_pressure
float64 exhaust_pressure
# One of the FLOW_REGIME_* constants.
uint8 flow_regime
# Axial gas-dynamic force on the spool, N (eq. 11), positive closing.
float64 gas_dynamic_force
# Commands outside [0, 10] V that were clamped, and non-finite commands that were rejected.
uint64 clamped_commands
uint64 rejected_commands
