<!-- A valve terminal: ONE valve_sim node, NAMESPACE/valve_sim, serving the valves of
     params/gripper.yaml (thumb, index, middle), each with its own params file
     params/gripper/<valve>.yaml, after the preset's file. Topics NAMESPACE/<valve>/command_voltage, NAMESPACE/states,
     NAMESPACE/command_voltages (same as terminal.launch.py).
       ros2 launch launch_configs/terminal.launch.xml namespace:=/hand -->
<launch>
  <arg name="valve_sim" default="valve_sim" description="valve_sim binary"/>
  <arg name="namespace" default="/gripper" description="namespace of the terminal"/>
  <arg name="preset" default="mpye_5_1_8_hf" description="preset of the valves without their own"/>
  <executable name="terminal" cmd="$(var valve_sim) --ros-args -r __ns:=$(var namespace) --params-file $(dirname)/params/$(var preset).yaml --params-file $(dirname)/params/gripper.yaml --params-file $(dirname)/params/gripper/thumb.yaml --params-file $(dirname)/params/gripper/index.yaml --params-file $(dirname)/params/gripper/middle.yaml" output="screen"/>
</launch>
