# Valve `index` of the gripper terminal (terminal.launch.*): one chamber.
/**:
  ros__parameters:
    index:
      chambers: 1
      volume_a: 5.0e-05
