//! The loop's pressure setpoints and joint targets: the bank's loop inputs, their counts, the
//! events they hand on, and `~/step` carrying them.

use super::*;

/// The setpoint events of `out`: (setpoint, effective tick, outcome).
fn setpoints(out: &[Effect]) -> Vec<(Setpoint, u64, SetpointOutcome)> {
    out.iter()
        .filter_map(|e| match e {
            Effect::Bank(Event::Setpoint(s)) => Some((s.setpoint, s.effective_tick, s.outcome)),
            _ => None,
        })
        .collect()
}

#[test]
fn a_target_drives_a_position_joint_is_counted_and_handed_on_as_an_input() {
    use crate::model::ControlMode;
    let mut c = cylinder_core_in(ClockMode::Lockstep, ControlMode::Position);
    let mut out = Vec::new();
    let t = JointTarget {
        position: 0.05,
        ..JointTarget::default()
    };
    assert_eq!(
        c.target(0, t, Time::default(), None, &mut out),
        SetpointOutcome::Accepted
    );
    let nan = JointTarget {
        velocity: f64::INFINITY,
        ..t
    };
    let refused = c.target(0, nan, Time::default(), None, &mut out);
    assert_eq!(refused, SetpointOutcome::Rejected);
    assert_eq!(
        c.target(7, t, Time::default(), None, &mut out),
        SetpointOutcome::WrongMode,
        "no joint 7"
    );
    c.refuse_target();
    assert_eq!(
        setpoints(&out),
        vec![
            (
                Setpoint::Target {
                    joint: 0,
                    target: t
                },
                1,
                SetpointOutcome::Accepted
            ),
            (
                Setpoint::Target {
                    joint: 0,
                    target: nan
                },
                1,
                SetpointOutcome::Rejected
            ),
            (
                Setpoint::Target {
                    joint: 7,
                    target: t
                },
                1,
                SetpointOutcome::WrongMode
            ),
        ]
    );
    assert_eq!((c.counts().targets, c.counts().targets_refused), (1, 3));
    c.begin_step(&voltage_step(f64::NAN, 300), Time::default(), &mut out)
        .unwrap();
    for _ in 0..300 {
        c.step_tick(&mut out);
    }
    let x = joint_ticks(&out).last().unwrap().2.position;
    assert!(x > 0.0, "the servo moved the piston out: {x}");
    assert_eq!(c.bank().targets().next(), Some(t));
}

#[test]
fn a_voltage_command_to_a_valve_a_loop_drives_is_refused_and_counted_not_overwritten() {
    use crate::model::ControlMode;
    let mut c = cylinder_core_in(ClockMode::Lockstep, ControlMode::Position);
    let mut out = Vec::new();
    c.command(command(f64::NAN), &mut out);
    c.command_all(vec![12.0], command(f64::NAN), &mut out);
    let commands = out
        .iter()
        .filter(|e| {
            matches!(
                e,
                Effect::Valve {
                    event: Event::Command(_),
                    ..
                }
            )
        })
        .count();
    assert_eq!(commands, 0, "no command reached the bank");
    assert_eq!((c.counts().commands, c.counts().commands_refused), (2, 2));
    c.begin_step(&voltage_step(f64::NAN, 1), Time::default(), &mut out)
        .unwrap();
    c.step_tick(&mut out);
    let o = ticks(&out)[0].output;
    assert_eq!((o.rejected_commands, o.clamped_commands), (0, 0));
}

#[test]
fn pressure_setpoints_take_one_per_valve_nan_keeps_and_a_wrong_length_is_refused() {
    use crate::model::ControlMode;
    let spec = bank(
        &["a", "b"],
        |_, p| p.control = ControlMode::Pressure,
        vec![],
    );
    let mut c = core_of(&spec, ClockMode::Lockstep, |_| {});
    let mut out = Vec::new();
    assert!(c.pressure_all(&[3e5, f64::NAN], Time::default(), None, &mut out));
    assert!(!c.pressure_all(&[3e5], Time::default(), None, &mut out));
    let outcome = c.pressure(1, 1e9, Time::default(), None, &mut out);
    assert_eq!(outcome, SetpointOutcome::Clamped);
    let refused = c.pressure(1, f64::INFINITY, Time::default(), None, &mut out);
    assert_eq!(refused, SetpointOutcome::Rejected);
    let counts = c.counts();
    assert_eq!(
        (
            counts.pressure_setpoints,
            counts.pressure_setpoints_refused,
            counts.rejected_pressure_arrays
        ),
        (2, 1, 1)
    );
    assert_eq!(setpoints(&out).len(), 3);
    let supply = c.bank().params()[1].supply_pressure;
    let held: Vec<f64> = c.bank().pressure_setpoints().collect();
    assert_eq!(held, [3e5, supply]);
    c.begin_step(&voltage_step(f64::NAN, 200), Time::default(), &mut out)
        .unwrap();
    for _ in 0..200 {
        c.step_tick(&mut out);
    }
    let last = c.last_step().unwrap().valves[0].output;
    assert!(
        last.pressure_a > 1.5e5,
        "the loop filled chamber A: {}",
        last.pressure_a
    );
}

#[test]
fn a_step_applies_per_valve_voltages_pressures_and_targets_before_its_first_tick() {
    use crate::model::ControlMode;
    let controls = [
        ControlMode::Voltage,
        ControlMode::Pressure,
        ControlMode::Position,
    ];
    let cylinder = JointDraft {
        name: "slide".into(),
        valves: vec!["c".into()],
        actuator: table::actuator_of("cylinder").unwrap(),
    };
    let spec = bank(
        &["a", "b", "c"],
        |i, p| (p.substeps, p.chambers, p.control) = (10, 2, controls[i]),
        vec![cylinder],
    );
    let mut c = core_of(&spec, ClockMode::Lockstep, |_| {});
    let mut out = Vec::new();
    let request = StepRequest {
        ticks: 1,
        command_voltages: vec![8.0, f64::NAN, f64::NAN],
        pressure_setpoints: vec![f64::NAN, 3e5, f64::NAN],
        joint_names: vec!["slide".into()],
        joint_positions: vec![0.05],
        ..StepRequest::default()
    };
    assert_eq!(c.begin_step(&request, Time::default(), &mut out), Ok(1));
    c.step_tick(&mut out);
    let reply = c.last_step().unwrap();
    assert_eq!(reply.valves.len(), 3);
    assert_eq!(reply.joints.len(), 1);
    // Valve a took 8 V at the first tick; b's and c's loops hold their setpoints.
    assert_eq!(reply.valves[0].output.command_voltage, 8.0);
    let held: Vec<f64> = c.bank().pressure_setpoints().collect();
    assert_eq!(held[1], 3e5);
    assert_eq!(c.bank().targets().next().unwrap().position, 0.05);
    assert_eq!((c.counts().pressure_setpoints, c.counts().targets), (1, 1));
    // Wrong sizes and unknown joints are refused as a whole, naming the field.
    let refused = |r: StepRequest| {
        let mut c = core_of(&spec, ClockMode::Lockstep, |_| {});
        let e = c
            .begin_step(&r, Time::default(), &mut Vec::new())
            .unwrap_err();
        assert_eq!(c.counts().commands, 0, "nothing applied");
        e.to_string()
    };
    let e = refused(StepRequest {
        command_voltages: vec![8.0, 1.0],
        ..request.clone()
    });
    assert_eq!(e, "`command_voltages` has 2 values; expected 3");
    let e = refused(StepRequest {
        joint_velocities: vec![1.0, 2.0],
        ..request.clone()
    });
    assert_eq!(e, "`joint_velocities` has 2 values; expected 1");
    let e = refused(StepRequest {
        joint_names: vec!["knee".into()],
        ..request.clone()
    });
    assert!(e.contains("`knee`") && e.contains("slide"), "{e}");
}
