# The antagonistic muscle pair (muscle_pair.launch.*): one valve_sim node serving two valves,
# `flexor` and `extensor` (topics <pair>/flexor/command_voltage, <pair>/extensor/state, ...),
# loaded after the preset's file. Each valve feeds one muscle from its working port A (port B
# plugged). A muscle is a volume that should not be held open without a live controller: each
# valve's watchdog closes it (5 V, closed centre) after 0.5 s without a command.
# Command each valve faster than 2 Hz (`ros2 topic pub -r 10 ...`: its default 1 Hz trips it).
# muscle_pair.launch.* adds the joint the two muscles drive (`joints:=[elbow]`,
# `elbow.actuator:=muscle_pair`, `elbow.valves:=[flexor,extensor]`: the flexor pulls the joint
# positive). The muscles run on the presets' 4 RK4 substeps per 1 kHz tick; 10 is a margin.
/**:
  ros__parameters:
    valves: [flexor, extensor]
    substeps: 10
    flexor:
      chambers: 1
      command_timeout: 0.5
      failsafe_voltage: 5.0
    extensor:
      chambers: 1
      command_timeout: 0.5
      failsafe_voltage: 5.0
