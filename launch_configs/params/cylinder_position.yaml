# The cylinder of cylinder.yaml in position mode (cylinder_position.launch.*), loaded after the
# preset's file instead of cylinder.yaml: the valve's `control` is `position`, so the joint's
# position servo drives it; targets on joint_commands (sensor_msgs/JointState, m, clamped to the
# end stops 0 .. stroke) or trajectories on ~/follow_joint_trajectory. With no target yet it
# holds position 0 (retracted). description/cylinder/ has the URDF and the MoveIt and
# ros2_control files for this joint.
/**:
  ros__parameters:
    actuator: cylinder
    chambers: 2
    substeps: 10
    load_force: 0.0
    control: position
