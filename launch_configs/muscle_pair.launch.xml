<!-- An antagonistic muscle pair: ONE valve_sim node, PAIR/valve_sim, serving two valves, flexor
     and extensor (topics PAIR/flexor/command_voltage, PAIR/extensor/state, PAIR/states,
     PAIR/command_voltages), whose two DMSP-20 muscles drive one revolute joint, JOINT (default
     elbow) on PAIR/joint_states (rad, rad/s, N m); same as muscle_pair.launch.py.
       ros2 launch launch_configs/muscle_pair.launch.xml pair:=/arm/elbow -->
<launch>
  <arg name="valve_sim" default="valve_sim" description="valve_sim binary"/>
  <arg name="preset" default="mpye_5_1_8_hf" description="preset of both valves"/>
  <arg name="pair" default="/" description="namespace of the pair"/>
  <arg name="joint" default="elbow" description="joint name on joint_states"/>
  <executable name="muscle_pair" cmd="$(var valve_sim) --ros-args -r __ns:=$(var pair) --params-file $(dirname)/params/$(var preset).yaml --params-file $(dirname)/params/muscle_pair.yaml -p joints:=[$(var joint)] -p $(var joint).actuator:=muscle_pair -p $(var joint).valves:=[flexor,extensor]" output="screen"/>
</launch>
