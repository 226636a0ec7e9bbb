# The states of every valve of a valve_sim valve terminal (one node serving several valves) at
# one output tick, all advanced in the same tick of the same loop. Published on `states`.
# SI units throughout, as in ValveState.msg; pressures are absolute.

# Stamp of the tick (wall or sim time, by clock_mode); frame_id is the node's name.
std_msgs/Header header
# The valves' names, in the order of the node's `valves` parameter.
string[] names
# One state per valve, in the order of `names`; each state's header is this header.
valve_sim_msgs/ValveState[] states
