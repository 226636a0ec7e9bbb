//! The control goals' plants and their step responses, shared by the goal tests
//! (tests/model_control.rs) and the benchmark that prints the figures (benches/control.rs).
//! Everything in lock-step on the model: same bits every run.

#![allow(dead_code)] // each user takes what it needs

use valve_sim::model::actuator::table;
use valve_sim::model::{
    Bank, BankSpec, Change, JointDraft, JointTarget, ParamValue, ValveParams, ValveSpec,
    DEFAULT_PRESET,
};

/// The default valve with `chambers`, `substeps` and `control`, and more settings by name.
pub fn valve(name: &str, chambers: i64, control: &str, more: &[(&str, ParamValue)]) -> ValveSpec {
    let mut params = ValveParams::preset(DEFAULT_PRESET).unwrap();
    params.set("chambers", &ParamValue::I64(chambers)).unwrap();
    params.set("substeps", &ParamValue::I64(10)).unwrap();
    params
        .set("control", &ParamValue::Str(control.into()))
        .unwrap();
    for (n, v) in more {
        params.set(n, v).unwrap();
    }
    ValveSpec {
        name: name.into(),
        params,
    }
}

/// The muscle-pair elbow (two DMSP-20 on the default valves, 6 bar), in position mode.
pub fn elbow() -> Bank {
    let valves = vec![
        valve("flexor", 1, "position", &[]),
        valve("extensor", 1, "position", &[]),
    ];
    let joint = JointDraft {
        name: "elbow".into(),
        valves: vec!["flexor".into(), "extensor".into()],
        actuator: table::actuator_of("muscle_pair").unwrap(),
    };
    Bank::new(&BankSpec::new(valves, vec![joint]).unwrap())
}

/// The DSNU-25 cylinder axis on one default valve, in position mode.
pub fn cylinder() -> Bank {
    let valves = vec![valve("axis", 2, "position", &[])];
    let joint = JointDraft {
        name: "cylinder".into(),
        valves: vec!["axis".into()],
        actuator: table::actuator_of("cylinder").unwrap(),
    };
    Bank::new(&BankSpec::new(valves, vec![joint]).unwrap())
}

/// A closed 50 cm^3 chamber on port A of the default valve, in pressure mode.
pub fn chamber() -> Bank {
    let v = valve(
        "p",
        1,
        "pressure",
        &[
            ("volume_a", ParamValue::F64(50.0e-6)),
            ("dead_volume_a", ParamValue::F64(0.0)),
        ],
    );
    Bank::new(&BankSpec::new(vec![v], Vec::new()).unwrap())
}

/// A trace: per tick, the time since the step (s) and the measured value.
pub type Trace = Vec<(f64, f64)>;

/// Runs `ticks` ticks of `bank`, reading `measure` after each.
pub fn run(bank: &mut Bank, ticks: usize, measure: impl Fn(&Bank) -> f64) -> Trace {
    let rate = bank.params()[0].rate_hz;
    (1..=ticks)
        .map(|k| {
            bank.step(&mut ());
            (k as f64 / rate, measure(bank))
        })
        .collect()
}

/// A step response's figures: from `from` to `to`, the time after which it stays within
/// `band` of `to`, the overshoot past `to` (in the step's direction, >= 0), and the final error.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    pub settle_s: f64,
    pub overshoot: f64,
    pub final_error: f64,
}

pub fn step_figures(trace: &Trace, from: f64, to: f64, band: f64) -> Step {
    let dir = (to - from).signum();
    let settle_s = trace
        .iter()
        .rposition(|&(_, x)| (x - to).abs() > band)
        .map_or(0.0, |i| trace.get(i + 1).map_or(f64::INFINITY, |p| p.0));
    let overshoot = trace
        .iter()
        .map(|&(_, x)| dir * (x - to))
        .fold(0.0, f64::max);
    let final_error = trace.last().unwrap().1 - to;
    Step {
        settle_s,
        overshoot,
        final_error,
    }
}

/// The load step's figures: the largest deviation from `target` and the deviation `after_s` in.
#[derive(Debug, Clone, Copy)]
pub struct Hold {
    pub peak: f64,
    pub after: f64,
}

pub fn hold_figures(trace: &Trace, target: f64, after_s: f64) -> Hold {
    let peak = trace
        .iter()
        .map(|&(_, x)| (x - target).abs())
        .fold(0.0, f64::max);
    let after = trace
        .iter()
        .find(|&&(t, _)| t >= after_s)
        .map_or(f64::INFINITY, |&(_, x)| (x - target).abs());
    Hold { peak, after }
}

fn target(bank: &mut Bank, position: f64) {
    let t = JointTarget {
        position,
        ..Default::default()
    };
    bank.set_target(0, t);
}

/// Sets parameter `name` of every valve (a valve's) or of the joint (a joint's, through its
/// first valve) to `value`.
pub fn set(bank: &mut Bank, name: &str, value: f64) {
    let value = ParamValue::F64(value);
    let n = if valve_sim::model::param_spec(name).is_ok() {
        bank.len()
    } else {
        1
    };
    let changes = (0..n).map(|valve| Change {
        valve,
        name,
        value: &value,
    });
    bank.set_params(changes).unwrap();
}

fn load(bank: &mut Bank, name: &str, value: f64) {
    let value = ParamValue::F64(value);
    let change = Change {
        valve: 0,
        name,
        value: &value,
    };
    bank.set_params([change]).unwrap();
}

fn joint_position(bank: &Bank) -> f64 {
    bank.joint_states()[0].position
}

/// Elbow: settled at 0 rad, a 0.5 rad step (1.5 s), then a 1 N m load step (2 s).
pub fn elbow_goals(mut bank: Bank) -> (Step, Hold, Trace) {
    run(&mut bank, 1000, joint_position);
    target(&mut bank, 0.5);
    let trace = run(&mut bank, 1500, joint_position);
    let step = step_figures(&trace, 0.0, 0.5, 0.02);
    load(&mut bank, "load_torque", 1.0);
    let held = run(&mut bank, 2000, joint_position);
    (step, hold_figures(&held, 0.5, 1.0), trace)
}

/// Cylinder: settled at 10 mm, a move to 90 mm (1.5 s), then a 100 N load step (2 s).
pub fn cylinder_goals(mut bank: Bank) -> (Step, Hold, Trace) {
    target(&mut bank, 0.010);
    run(&mut bank, 1500, joint_position);
    target(&mut bank, 0.090);
    let trace = run(&mut bank, 1500, joint_position);
    let step = step_figures(&trace, 0.010, 0.090, 0.5e-3);
    load(&mut bank, "load_force", 100.0);
    let held = run(&mut bank, 2000, joint_position);
    (step, hold_figures(&held, 0.090, 1.0), trace)
}

/// Pressure: settled at 2 bar (absolute), a step to 5 bar (0.5 s).
pub fn pressure_goals(mut bank: Bank) -> (Step, Trace) {
    bank.set_pressure(0, 2.0e5);
    let p = |b: &Bank| b.outputs()[0].pressure_a;
    run(&mut bank, 500, p);
    bank.set_pressure(0, 5.0e5);
    let trace = run(&mut bank, 500, p);
    (step_figures(&trace, 2.0e5, 5.0e5, 2.0e3), trace)
}
