# Valve `thumb` of the gripper terminal (terminal.launch.*): a smaller valve, one chamber.
/**:
  ros__parameters:
    thumb:
      preset: mpye_5_m5
      chambers: 1
      volume_a: 2.0e-05
