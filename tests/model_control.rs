//! The control loops in lock-step on the model: the goals at the default gains (6 bar), and the
//! loops' contracts (modes, limits, rest, determinism).

mod control_common;

use control_common::{
    chamber, cylinder, cylinder_goals, elbow, elbow_goals, pressure_goals, run, valve,
};
use valve_sim::model::actuator::table;
use valve_sim::model::{Bank, BankSpec, JointDraft, JointTarget, SetpointOutcome, SpecError};

#[test]
fn the_elbow_settles_a_half_radian_step_and_holds_a_newton_metre() {
    let (step, hold, _) = elbow_goals(elbow());
    assert!(step.settle_s <= 0.5, "settles in {} s", step.settle_s);
    assert!(step.overshoot <= 0.05, "overshoot {} rad", step.overshoot);
    assert!(hold.after <= 0.01, "{} rad after 1 s of 1 N m", hold.after);
}

#[test]
fn the_cylinder_moves_10_to_90_mm_and_holds_100_n() {
    let (step, hold, _) = cylinder_goals(cylinder());
    assert!(step.settle_s <= 0.6, "settles in {} s", step.settle_s);
    assert!(step.overshoot <= 2e-3, "overshoot {} m", step.overshoot);
    assert!(hold.after <= 0.5e-3, "{} m after 1 s of 100 N", hold.after);
}

#[test]
fn the_pressure_loop_steps_2_to_5_bar_in_50_cm3() {
    let (step, _) = pressure_goals(chamber());
    assert!(
        step.settle_s <= 0.05,
        "within 2 kPa after {} s",
        step.settle_s
    );
    assert!(step.overshoot <= 5e3, "overshoot {} Pa", step.overshoot);
}

#[test]
fn setpoints_go_only_to_the_mode_that_takes_them() {
    let mut b = chamber();
    assert_eq!(b.set_pressure(0, 3e5), SetpointOutcome::Accepted);
    assert_eq!(b.set_pressure(0, f64::NAN), SetpointOutcome::Rejected);
    assert_eq!(b.set_pressure(0, 50e5), SetpointOutcome::Clamped);
    let supply = b.params()[0].supply_pressure;
    assert_eq!(b.pressure_setpoints().next(), Some(supply));
    let t = |position| JointTarget {
        position,
        ..Default::default()
    };
    let mut c = cylinder();
    assert_eq!(c.set_pressure(0, 3e5), SetpointOutcome::WrongMode);
    assert_eq!(c.set_target(0, t(0.05)), SetpointOutcome::Accepted);
    assert_eq!(c.set_target(0, t(0.5)), SetpointOutcome::Clamped);
    assert_eq!(c.targets().next().unwrap().position, 0.1, "the stroke");
    let nan_velocity = JointTarget {
        velocity: f64::NAN,
        ..t(0.05)
    };
    assert_eq!(c.set_target(0, nan_velocity), SetpointOutcome::Rejected);
    assert_eq!(c.targets().next().unwrap().position, 0.1, "kept");
}

#[test]
fn a_voltage_mode_joint_refuses_a_target_and_keeps_its_valves_commands() {
    let valves = vec![valve("axis", 2, "voltage", &[])];
    let joint = JointDraft {
        name: "cylinder".into(),
        valves: vec!["axis".into()],
        actuator: table::actuator_of("cylinder").unwrap(),
    };
    let mut b = Bank::new(&BankSpec::new(valves, vec![joint]).unwrap());
    let target = JointTarget {
        position: 0.05,
        ..Default::default()
    };
    assert_eq!(b.set_target(0, target), SetpointOutcome::WrongMode);
    b.command(0, 6.5);
    b.step(&mut ());
    assert_eq!(b.outputs()[0].command_voltage, 6.5);
}

#[test]
fn position_mode_needs_a_servo_joint_with_all_its_valves() {
    let lone = BankSpec::new(vec![valve("v", 1, "position", &[])], Vec::new());
    assert!(matches!(lone, Err(SpecError::Control { valve: 0, .. })));
    let mixed = BankSpec::new(
        vec![
            valve("flexor", 1, "position", &[]),
            valve("extensor", 1, "pressure", &[]),
        ],
        vec![JointDraft {
            name: "elbow".into(),
            valves: vec!["flexor".into(), "extensor".into()],
            actuator: table::actuator_of("muscle_pair").unwrap(),
        }],
    );
    assert!(matches!(mixed, Err(SpecError::Control { valve: 1, .. })));
    let muscle = BankSpec::new(
        vec![valve("m", 1, "position", &[])],
        vec![JointDraft {
            name: "muscle".into(),
            valves: vec!["m".into()],
            actuator: table::actuator_of("muscle").unwrap(),
        }],
    );
    assert!(matches!(muscle, Err(SpecError::Control { valve: 0, .. })));
}

#[test]
fn a_position_servo_holds_the_rest_position_until_a_target_arrives() {
    let mut b = elbow();
    let q = |b: &Bank| b.joint_states()[0].position;
    let trace = run(&mut b, 1000, q);
    assert!(
        trace.iter().all(|&(_, x)| x.abs() < 1e-3),
        "the elbow stays at 0"
    );
    let p = b.outputs()[0].pressure_a;
    let co = 4.0e5;
    assert!(
        (p - co).abs() < 5e3,
        "the flexor at its co-contraction pressure: {p} Pa"
    );
}

#[test]
fn a_reset_returns_the_loops_to_rest_and_the_run_repeats_bit_for_bit() {
    let mut b = cylinder();
    let target = JointTarget {
        position: 0.07,
        ..Default::default()
    };
    let q = |b: &Bank| b.joint_states()[0].position;
    b.set_target(0, target);
    let first = run(&mut b, 500, q);
    b.reset();
    assert_eq!(b.targets().next().unwrap(), JointTarget::default());
    b.set_target(0, target);
    let second = run(&mut b, 500, q);
    let bits = |t: &[(f64, f64)]| t.iter().map(|p| p.1.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&first), bits(&second));
}

#[test]
fn a_restored_state_steps_on_to_the_same_bits_in_position_mode() {
    let mut b = elbow();
    let target = JointTarget {
        position: 0.4,
        ..Default::default()
    };
    b.set_target(0, target);
    let q = |b: &Bank| b.joint_states()[0].position;
    run(&mut b, 120, q);
    let state = b.state();
    let mut copy = elbow();
    copy.restore(&state).unwrap();
    let bits = |t: Vec<(f64, f64)>| t.iter().map(|p| p.1.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(run(&mut b, 300, q)), bits(run(&mut copy, 300, q)));
}
