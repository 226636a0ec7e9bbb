# `valve_sim simulate --terminal docs/examples/pressure_chamber.yaml --duration 1 --out chamber.csv`
# One valve in pressure control on a closed 50 cm^3 chamber: its pressure loop holds chamber A
# at the `input`, Pa absolute (not volts): 2 bar, then 5 bar from 0.4 s.
valves:
  - name: chamber
    params:
      control: pressure
      chambers: 1
      volume_a: 50.0e-6      # m^3: 50 cm^3
      dead_volume_a: 1.0e-6  # m^3: 1 cm^3 of fittings
    input: "step:from=2.0e5,to=5.0e5,at=0.4"  # chamber A setpoint, Pa absolute
