# valve_sim on preset `mpye_5_1_4`: Festo MPYE-5-1/4 (1/4").
#   valve_sim --ros-args --params-file launch_configs/params/mpye_5_1_4.yaml
# `/**` applies to any valve_sim node, whatever its namespace and name (launch files rename it).
# The preset sets every model parameter; any of them can be overridden below (see
# `ros2 param describe /valve_sim <name>` or README.md for units and ranges).
/**:
  ros__parameters:
    preset: mpye_5_1_4
    clock_mode: wall
    command_timeout: 0.0
    failsafe_voltage: 5.0
    record: true
    record_dir: recordings
