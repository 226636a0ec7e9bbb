<?xml version="1.0"?>
<!-- The cylinder axis of valve_sim (launch_configs/cylinder_position.launch.*): one valve on a
     Festo DSNU-25 double-acting cylinder drives the prismatic joint `cylinder` (the node's
     `joint` parameter; rename both together), 0 retracted. Its limits are the model's end stops
     at the preset: 0 .. stroke = 0 .. 0.1 m; the info of `valve_sim replay` prints them for any
     recording. Effort and velocity are bounds for planners (the piston's force at full supply
     is about 300 N), not model parameters. The <ros2_control> block runs the joint through
     topic_based_ros2_control on the node's own topics (description/README.md). -->
<robot name="valve_sim_cylinder">
  <link name="barrel">
    <visual>
      <origin xyz="0.07 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.0175" length="0.14"/></geometry>
    </visual>
  </link>
  <link name="rod">
    <visual>
      <origin xyz="0.14 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.12"/></geometry>
    </visual>
    <inertial>
      <origin xyz="0.14 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="2.4e-4" iyz="0" izz="2.4e-4"/>
    </inertial>
  </link>
  <joint name="cylinder" type="prismatic">
    <parent link="barrel"/>
    <child link="rod"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="0.1" effort="300.0" velocity="1.0"/>
  </joint>
  <ros2_control name="valve_sim_cylinder" type="system">
    <hardware>
      <plugin>topic_based_ros2_control/TopicBasedSystem</plugin>
      <param name="joint_commands_topic">/joint_commands</param>
      <param name="joint_states_topic">/joint_states</param>
    </hardware>
    <joint name="cylinder">
      <command_interface name="position"/>
      <state_interface name="position"/>
      <state_interface name="velocity"/>
      <state_interface name="effort"/>
    </joint>
  </ros2_control>
</robot>
