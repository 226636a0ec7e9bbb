# `valve_sim simulate --terminal docs/examples/cylinder_position.yaml --duration 1.5 --out cylinder.csv`
# A DSNU-25 cylinder (stroke 100 mm) in position control: its servo sets the valve's voltage;
# the joint's `input` is the piston's target position, m. It moves to 10 mm first, then
# from 10 to 90 mm.
valves:
  - {name: lift, params: {chambers: 2, substeps: 10}}
joints:
  - name: z
    actuator: cylinder
    valves: [lift]
    control: position
    input: "step:from=0.01,to=0.09,at=0.5"  # target position, m
