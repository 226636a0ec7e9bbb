# Valve `middle` of the gripper terminal (terminal.launch.*): one chamber, a lower supply.
/**:
  ros__parameters:
    middle:
      chambers: 1
      volume_a: 5.0e-05
      supply_pressure: 601325.0
