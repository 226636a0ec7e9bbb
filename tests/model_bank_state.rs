//! A bank's state round trip: run a bank n steps, take its state, restore it into a fresh
//! bank built with the state's parameters, step both m more steps: every output (each valve's
//! and each joint's) is the same to the bit. Valves alone, a terminal, a cylinder joint and a
//! muscle pair; with setpoints, a parameter changed at run time and a clamped command in the
//! first part, so the counters and the parameters in force travel with the state.

use valve_sim::model::actuator::cylinder::Cylinder;
use valve_sim::model::actuator::joint::MusclePair;
use valve_sim::model::{
    Actuator, Bank, BankSpec, Change, JointDraft, ParamValue, ValveParams, ValveSpec,
};

fn valve(name: &str, chambers: i64) -> ValveSpec {
    let mut params = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    params.chambers = chambers;
    params.substeps = 10;
    ValveSpec {
        name: name.into(),
        params,
    }
}

/// Every bit of a step's outputs: each valve's and each joint's, as text (Rust's `{:?}` of an
/// `f64` is the shortest text that reads back to the same bits, `-0.0` included).
fn bits(bank: &Bank) -> String {
    format!("{:?} {:?}", bank.outputs(), bank.joint_states())
}

/// Drives `bank` for `n` steps: a sine-ish series of setpoints, one clamped.
fn drive(bank: &mut Bank, from: usize, n: usize) {
    for k in from..from + n {
        if k % 7 == 0 {
            for v in 0..bank.len() {
                let u = 5.0 + 4.0 * ((k + 3 * v) as f64 * 0.05).sin();
                bank.command(v, if k == 14 { 12.0 } else { u });
            }
        }
        bank.step(&mut ());
    }
}

/// The round trip of `spec`, with `change` applied after 20 steps when given.
fn round_trip(spec: &BankSpec, change: Option<(&str, ParamValue)>) {
    let (n, m) = (120, 200);
    let mut a = Bank::new(spec);
    drive(&mut a, 0, 20);
    if let Some((name, value)) = &change {
        a.set_params([Change {
            valve: 0,
            name,
            value,
        }])
        .unwrap();
    }
    drive(&mut a, 20, n - 20);
    let state = a.state();
    let mut b = Bank::new(spec);
    if let Some((name, value)) = &change {
        b.set_params([Change {
            valve: 0,
            name,
            value,
        }])
        .unwrap();
    }
    b.restore(&state).unwrap();
    assert_eq!(bits(&a), bits(&b), "the outputs of the restored step");
    assert_eq!(b.state(), state);
    for k in 0..m {
        drive(&mut a, n + k, 1);
        drive(&mut b, n + k, 1);
        assert_eq!(bits(&a), bits(&b), "step {} after the restore", k + 1);
    }
}

#[test]
fn valves_alone_restored_from_their_state_step_to_the_same_bits() {
    let spec = BankSpec::new(vec![valve("", 2)], Vec::new()).unwrap();
    round_trip(&spec, Some(("supply_pressure", ParamValue::F64(5.0e5))));
}

#[test]
fn a_terminal_restored_from_its_state_steps_to_the_same_bits() {
    let valves = vec![valve("a", 2), valve("b", 1), valve("c", 2)];
    let spec = BankSpec::new(valves, Vec::new()).unwrap();
    round_trip(&spec, None);
}

#[test]
fn a_cylinder_joint_restored_from_its_state_steps_to_the_same_bits() {
    let joint = JointDraft {
        name: "rod".into(),
        valves: vec!["a".into()],
        actuator: Actuator::Cylinder(Cylinder::dsnu_25()),
    };
    let spec = BankSpec::new(vec![valve("a", 2), valve("b", 2)], vec![joint]).unwrap();
    round_trip(&spec, Some(("load_force", ParamValue::F64(20.0))));
}

#[test]
fn a_muscle_pair_restored_from_its_state_steps_to_the_same_bits() {
    let joint = JointDraft {
        name: "elbow".into(),
        valves: vec!["flexor".into(), "extensor".into()],
        actuator: Actuator::MusclePair(MusclePair::dmsp_20()),
    };
    let valves = vec![valve("flexor", 1), valve("extensor", 1)];
    let spec = BankSpec::new(valves, vec![joint]).unwrap();
    round_trip(&spec, None);
}

#[test]
fn a_state_with_other_parameters_is_refused_naming_the_valve() {
    let spec = BankSpec::new(vec![valve("a", 2), valve("b", 2)], Vec::new()).unwrap();
    let mut a = Bank::new(&spec);
    let value = ParamValue::F64(5.0e5);
    let name = "supply_pressure";
    a.set_params([Change {
        valve: 1,
        name,
        value: &value,
    }])
    .unwrap();
    let e = Bank::new(&spec).restore(&a.state()).unwrap_err();
    assert!(e.to_string().contains("valve 1's parameters"), "{e}");
}
