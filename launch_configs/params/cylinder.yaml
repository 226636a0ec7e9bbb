# One valve on a double-acting cylinder (cylinder.launch.*), loaded after the preset's file:
# port A on the piston side, port B on the rod side, so both chambers (`chambers: 2`); the
# Festo DSNU-25 preset (bore 25 mm, rod 10 mm, stroke 100 mm). The cylinder's chambers are
# smallest at the end stops, where the chamber mode is fastest: at 1 kHz the default valve needs
# 9 RK4 substeps there (the node refuses fewer, saying how many), so 10. joint_states names the
# joint `cylinder` (launch argument `joint`); position m (0 retracted .. stroke), velocity m/s,
# effort N (the pressures' net force on the piston).
/**:
  ros__parameters:
    actuator: cylinder
    chambers: 2
    substeps: 10
    load_force: 0.0
