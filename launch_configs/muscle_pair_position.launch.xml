<!-- The muscle pair in position mode (same as muscle_pair_position.launch.py): ONE node,
     PAIR/valve_sim, valves flexor and extensor driving the joint elbow, both valves' control
     position, so the joint's servo drives them from PAIR/joint_commands or the node's
     ~/follow_joint_trajectory (description/elbow/); the joint on PAIR/joint_states.
       ros2 launch launch_configs/muscle_pair_position.launch.xml pair:=/arm/elbow -->
<launch>
  <arg name="valve_sim" default="valve_sim" description="valve_sim binary"/>
  <arg name="preset" default="mpye_5_1_8_hf" description="preset of both valves"/>
  <arg name="pair" default="/" description="namespace of the pair"/>
  <executable name="muscle_pair" cmd="$(var valve_sim) --ros-args -r __ns:=$(var pair) --params-file $(dirname)/params/$(var preset).yaml --params-file $(dirname)/params/muscle_pair_position.yaml" output="screen"/>
</launch>
