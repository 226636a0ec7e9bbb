<!-- The cylinder in position mode (same as cylinder_position.launch.py): one valve on a DSNU-25
     cylinder, its control position, so the joint's servo drives it from /joint_commands or the
     node's ~/follow_joint_trajectory (description/cylinder/); the joint (default cylinder) on
     /joint_states, with the default namespace.
       ros2 launch launch_configs/cylinder_position.launch.xml joint:=lift namespace:=/arm -->
<launch>
  <arg name="valve_sim" default="valve_sim" description="valve_sim binary"/>
  <arg name="preset" default="mpye_5_1_8_hf" description="valve preset: params/PRESET.yaml"/>
  <arg name="namespace" default="/" description="node namespace"/>
  <arg name="joint" default="cylinder" description="joint name on joint_states"/>
  <executable name="cylinder" cmd="$(var valve_sim) --ros-args -r __ns:=$(var namespace) --params-file $(dirname)/params/$(var preset).yaml --params-file $(dirname)/params/cylinder_position.yaml -p joint:=$(var joint)" output="screen"/>
</launch>
