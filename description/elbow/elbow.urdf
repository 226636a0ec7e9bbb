<?xml version="1.0"?>
<!-- The muscle-pair elbow of valve_sim (launch_configs/muscle_pair_position.launch.*): two
     DMSP-20 muscles of 200 mm on a 20 mm pulley drive the revolute joint `elbow`, the flexor
     pulling it positive. Its limits are the model's end stops at the preset (docs/actuators.md):
     +-min(pre_contraction, max_contraction - pre_contraction) * muscle_length / pulley_radius
     = +-min(0.125, 0.25 - 0.125) * 0.2 m / 0.02 m = +-1.25 rad; the info of `valve_sim replay` prints
     them for any recording. Effort and velocity are bounds for planners (the pair's torque at
     full supply is about 30 N m), not model parameters. The <ros2_control> block runs the joint
     through topic_based_ros2_control on the node's own topics (description/README.md). -->
<robot name="valve_sim_elbow">
  <link name="upper_arm">
    <visual>
      <origin xyz="-0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.3"/></geometry>
    </visual>
  </link>
  <link name="forearm">
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.3"/></geometry>
    </visual>
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.25" upper="1.25" effort="30.0" velocity="10.0"/>
  </joint>
  <ros2_control name="valve_sim_elbow" type="system">
    <hardware>
      <plugin>topic_based_ros2_control/TopicBasedSystem</plugin>
      <param name="joint_commands_topic">/joint_commands</param>
      <param name="joint_states_topic">/joint_states</param>
    </hardware>
    <joint name="elbow">
      <command_interface name="position"/>
      <state_interface name="position"/>
      <state_interface name="velocity"/>
      <state_interface name="effort"/>
    </joint>
  </ros2_control>
</robot>
