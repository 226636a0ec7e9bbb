<!-- One valve_sim node on a preset's params file (same as valve_sim.launch.py).
       ros2 launch launch_configs/valve_sim.launch.xml preset:=mpye_5_1_4 namespace:=/arm -->
<launch>
  <arg name="valve_sim" default="valve_sim" description="valve_sim binary"/>
  <arg name="preset" default="mpye_5_1_8_hf" description="preset: params/PRESET.yaml"/>
  <arg name="namespace" default="/" description="node namespace"/>
  <arg name="name" default="valve_sim" description="node name"/>
  <executable cmd="$(var valve_sim) --ros-args -r __ns:=$(var namespace) -r __node:=$(var name) --params-file $(dirname)/params/$(var preset).yaml" output="screen"/>
</launch>
