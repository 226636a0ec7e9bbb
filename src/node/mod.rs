//! The ROS 2 node shell (`valve_sim run`).
