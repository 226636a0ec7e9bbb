# MoveIt's controller for the elbow of valve_sim (moveit_simple_controller_manager): MoveIt sends
# its trajectories to the action valve_sim/follow_joint_trajectory, which is the node's own
# ~/follow_joint_trajectory (control_msgs/action/FollowJointTrajectory) when the node is named
# valve_sim in the root namespace, as launch_configs/muscle_pair_position.launch.* starts it.
moveit_controller_manager: moveit_simple_controller_manager/MoveItSimpleControllerManager
moveit_simple_controller_manager:
  controller_names:
    - valve_sim
  valve_sim:
    type: FollowJointTrajectory
    action_ns: follow_joint_trajectory
    default: true
    joints:
      - elbow
