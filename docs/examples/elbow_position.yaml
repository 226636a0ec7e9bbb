# `valve_sim simulate --terminal docs/examples/elbow_position.yaml --duration 1.5 --out elbow.csv`
# A muscle-pair elbow (two DMSP-20 on two valves) in position control: its servo drives the
# valves through their pressure loops; the joint's `input` is its target angle, rad (from its
# rest, 0 rad). The valves take no `input` of their own.
valves:
  - {name: flexor, params: {chambers: 1, substeps: 10}}
  - {name: extensor, params: {chambers: 1, substeps: 10}}
joints:
  - name: elbow
    actuator: muscle_pair
    valves: [flexor, extensor]   # flexor first
    control: position            # sets both valves' `control` to `position`
    input: "step:to=0.5,at=0.1"  # target angle, rad
