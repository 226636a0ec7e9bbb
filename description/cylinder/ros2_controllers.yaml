# ros2_control over the node's topics instead of its action server: controller_manager's
# ros2_control_node loads cylinder.urdf, whose TopicBasedSystem publishes the position command on
# /joint_commands and reads /joint_states, the node's own topics. A joint_trajectory_controller
# then serves /joint_trajectory_controller/follow_joint_trajectory. No joint_state_broadcaster:
# the node already publishes /joint_states, and a broadcaster would publish a second stream on
# the topic the TopicBasedSystem reads.
controller_manager:
  ros__parameters:
    update_rate: 100
    joint_trajectory_controller:
      type: joint_trajectory_controller/JointTrajectoryController
joint_trajectory_controller:
  ros__parameters:
    joints:
      - cylinder
    command_interfaces:
      - position
    state_interfaces:
      - position
      - velocity
