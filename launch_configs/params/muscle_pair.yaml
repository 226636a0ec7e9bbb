# Per-valve settings of the antagonistic muscle pair (muscle_pair.launch.*), loaded after the
# preset's file. Each valve feeds one muscle from its working port A (port B plugged).
# A muscle is a volume that should not be held open without a live controller: the watchdog
# closes the valve (5 V, closed centre) after 0.5 s without a command.
/**/flexor/valve_sim:
  ros__parameters:
    chambers: 1
    command_timeout: 0.5
    failsafe_voltage: 5.0
/**/extensor/valve_sim:
  ros__parameters:
    chambers: 1
    command_timeout: 0.5
    failsafe_voltage: 5.0
