# The muscle pair of muscle_pair.yaml in position mode (muscle_pair_position.launch.*), loaded
# after the preset's file instead of muscle_pair.yaml: the joint `elbow` on `flexor` and
# `extensor` (each one chamber, port A), both valves' `control` `position`, so the joint's
# position servo drives them; targets on joint_commands (sensor_msgs/JointState, rad, clamped to
# the end stops) or trajectories on ~/follow_joint_trajectory. With no target yet it holds
# position 0. No watchdog on the valves: their voltages come from the servo, not from a
# command_voltage publisher. description/elbow/ has the URDF and the MoveIt and ros2_control
# files for this joint.
/**:
  ros__parameters:
    valves: [flexor, extensor]
    substeps: 10
    joints: [elbow]
    flexor:
      chambers: 1
      control: position
    extensor:
      chambers: 1
      control: position
    elbow:
      actuator: muscle_pair
      valves: [flexor, extensor]
