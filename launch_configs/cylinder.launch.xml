<!-- One valve_sim node: one valve on a Festo DSNU-25 type double-acting cylinder (same as
     cylinder.launch.py). Topics /command_voltage in, /state and /joint_states (joint
     `cylinder`, m, m/s, N) out, with the default namespace.
       ros2 launch launch_configs/cylinder.launch.xml joint:=lift namespace:=/arm -->
<launch>
  <arg name="valve_sim" default="valve_sim" description="valve_sim binary"/>
  <arg name="preset" default="mpye_5_1_8_hf" description="valve preset: params/PRESET.yaml"/>
  <arg name="namespace" default="/" description="node namespace"/>
  <arg name="joint" default="cylinder" description="joint name on joint_states"/>
  <executable name="cylinder" cmd="$(var valve_sim) --ros-args -r __ns:=$(var namespace) --params-file $(dirname)/params/$(var preset).yaml --params-file $(dirname)/params/cylinder.yaml -p joint:=$(var joint)" output="screen"/>
</launch>
