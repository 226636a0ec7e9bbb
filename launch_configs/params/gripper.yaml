# The valve terminal of terminal.launch.*: a soft gripper, one valve per finger. One node serves
# them all; each valve's own settings are in params/gripper/<valve>.yaml (a `/**` section with the
# valve's parameters nested under its name: `thumb: {preset: ..., supply_pressure: ...}`, which
# rcl reads as `thumb.preset`, `thumb.supply_pressure`). To add a valve: add its name here and a
# file there, and pass the file in terminal.launch.*.
/**:
  ros__parameters:
    valves: [thumb, index, middle]
    # Terminal-wide (one loop): rate_hz, substeps, clock_mode, per_valve_rate_hz. Each valve's own
    # topics at 10 Hz; every valve at the full rate on `states`.
    per_valve_rate_hz: 10.0
    # Defaults of every valve (a valve's own file wins; the preset comes from the launch file's
    # params/<preset>.yaml).
    command_timeout: 0.5
    failsafe_voltage: 5.0
