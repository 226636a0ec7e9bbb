//! Recordings of runs with loops: a terminal with a valve in `pressure` mode and a cylinder in
//! `position` mode records its pressure setpoints and joint targets (on the setpoint schedule,
//! in file order with the valves' schedules) and re-simulates bit for bit, through a reset, a
//! refused setpoint and a command array the node refused for the loop-driven valves; a
//! tampered target diverges. Split at a step where both loops hold setpoints, each file replays
//! alone from its start state and the run replays as a set.

mod common;
mod record_common;

use std::path::{Path, PathBuf};

use record_common::*;
use valve_sim::model::actuator::table::{actuator_of, params_of};
use valve_sim::model::{
    Bank, BankSpec, ControlMode, JointDraft, JointTarget, ParamValue, ValveParams, ValveSpec,
};
use valve_sim::record::cdr::encode;
use valve_sim::record::reader::scan;
use valve_sim::record::split::{SplitPolicy, SplitRun};
use valve_sim::record::verify::run_set::{files_of, verify_run, RunOutcome};
use valve_sim::record::verify::{verify, Outcome, Report};
use valve_sim::record::{
    CommandRecord, Compression, JointRun, Joints, Recorder, RunInfo, SetpointEvent,
    TerminalTopicNames, TopicNames, ValveRun,
};

const NAMES: [&str; 2] = ["regulator", "slide"];

fn params(control: ControlMode) -> ValveParams {
    let mut p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    p.set("substeps", &ParamValue::I64(10)).unwrap();
    p.set("chambers", &ParamValue::I64(2)).unwrap();
    p.control = control;
    p
}

/// The terminal `/arm/terminal`: `regulator` in `pressure` mode on its chambers, `slide` in
/// `position` mode on the cylinder `piston`; its run info and its bank.
fn terminal() -> (RunInfo, Bank) {
    let controls = [ControlMode::Pressure, ControlMode::Position];
    let actuator = actuator_of("cylinder").unwrap();
    let joint = JointRun {
        name: "piston".into(),
        actuator: "cylinder".into(),
        preset: None,
        valves: vec![1],
        params: params_of(&actuator)
            .map(|p| (p.name.to_string(), (p.get)(&actuator).unwrap()))
            .collect(),
    };
    let mut info = RunInfo {
        valves: (NAMES.iter().zip(controls))
            .map(|(n, c)| ValveRun {
                name: n.to_string(),
                params: params(c),
                topics: TopicNames::for_valve("/arm", "terminal", n),
            })
            .collect(),
        terminal: Some(TerminalTopicNames::for_node("/arm")),
        joints: Some(Joints {
            topic: "/arm/joint_states".into(),
            joints: vec![joint],
        }),
        ..info("lockstep")
    };
    info.node_name = "terminal".into();
    info.namespace = "/arm".into();
    let valves = (info.valves.iter())
        .map(|v| ValveSpec {
            name: v.name.clone(),
            params: v.params.clone(),
        })
        .collect();
    let draft = JointDraft {
        name: "piston".into(),
        valves: vec!["slide".into()],
        actuator,
    };
    let bank = Bank::new(&BankSpec::new(valves, vec![draft]).unwrap());
    (info, bank)
}

fn times(now: i64) -> (i64, i64) {
    (now + 17, now - 1000)
}

/// Step `step`'s inputs, as the node hands them over: pressure setpoints, targets (one in
/// the step of the reset, after it), a command array to both valves (refused: loops drive
/// them), the reset.
fn inputs(rec: &mut Recorder, bank: &mut Bank, step: u64, now: i64) {
    let pressure = |rec: &mut Recorder, bank: &mut Bank, pa: f64| {
        bank.set_pressure(0, pa);
        rec.setpoint(&SetpointEvent::pressure(step, times(now), 0, pa));
    };
    let target = |rec: &mut Recorder, bank: &mut Bank, position: f64, velocity: f64| {
        let t = JointTarget {
            position,
            velocity,
            effort: 0.0,
        };
        bank.set_target(0, t);
        rec.setpoint(&SetpointEvent::target(step, times(now), 0, &t));
    };
    match step {
        0 => {
            pressure(rec, bank, 3.0e5);
            target(rec, bank, 0.06, 0.0);
        }
        150 => {
            let c = CommandRecord {
                voltage: f64::NAN,
                ..topic_command(step, now, 0.0)
            };
            rec.command_voltages(&c, &[12.0, f64::NAN]);
        }
        200 => pressure(rec, bank, f64::NAN),
        250 => target(rec, bank, 0.02, -0.05),
        400 => pressure(rec, bank, 2.2e5),
        500 => {
            target(rec, bank, 0.09, 0.0); // wiped by the reset that follows
            bank.reset();
            rec.reset(step, now);
            target(rec, bank, 0.04, 0.0);
        }
        _ => {}
    }
}

/// Records the terminal's run of 700 steps into `rec`, each step's inputs then its outputs
/// (`states` and `joint_states`); returns the joint's positions and the regulator's pressures.
fn run_steps(rec: &mut Recorder, bank: &mut Bank, steps: std::ops::Range<u64>) -> Vec<(f64, f64)> {
    steps
        .map(|step| {
            let now = (step as i64 + 1000) * PERIOD_NS;
            inputs(rec, bank, step, now);
            bank.step(&mut ());
            rec.states(step, bank.outputs(), now + PERIOD_NS);
            rec.joint_states(step, bank.joint_states(), now + PERIOD_NS);
            (
                bank.joint_states()[0].position,
                bank.outputs()[0].pressure_a,
            )
        })
        .collect()
}

fn record(dir: &Path) -> (PathBuf, Vec<(f64, f64)>) {
    let (info, mut bank) = terminal();
    let mut rec = Recorder::create(&options(dir, Compression::Zstd), &info).unwrap();
    let live = run_steps(&mut rec, &mut bank, 0..700);
    rec.finish().unwrap();
    (dir.join("run.mcap"), live)
}

fn identical(path: &Path) -> Report {
    match verify(path, false).unwrap() {
        Outcome::Identical(r) => r,
        other => panic!("{other:?}"),
    }
}

#[test]
fn pressure_setpoints_and_joint_targets_replay_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, live) = record(tmp.path());
    // The loops do something: the piston goes out towards 0.06 m, back to 0.02 m, out again
    // after the reset towards 0.04 m; the regulator holds about 3 bar, then 2.2 bar, and
    // exhaust pressure after the reset.
    let near = |x: f64, want: f64, tol: f64| (x - want).abs() < tol;
    assert!(near(live[200].0, 0.06, 0.015), "{:?}", live[200]);
    assert!(near(live[450].0, 0.02, 0.005), "{:?}", live[450]);
    assert!(near(live[675].0, 0.04, 0.01), "{:?}", live[675]);
    assert!(near(live[390].1, 3.0e5, 0.2e5), "{:?}", live[390]);
    assert!(near(live[499].1, 2.2e5, 0.2e5), "{:?}", live[499]);
    assert!(live[699].1 < 1.2e5, "{:?}", live[699]);
    let r = identical(&path);
    assert_eq!((r.steps, r.resets, r.setpoints_applied), (700, 1, 7));
    assert_eq!(r.commands_applied, 0, "the array's command went to a loop");
    assert_eq!(r.messages_checked, 700 * 2);
    let s = scan(&path).unwrap();
    let ch = (s.channels.values())
        .find(|c| c.topic == "/arm/terminal/setpoint_schedule")
        .expect("a setpoint schedule");
    assert_eq!(
        (ch.schema_name.as_str(), ch.count),
        ("valve_sim_msgs/msg/SetpointEvent", 7)
    );
}

#[test]
fn a_tampered_target_or_pressure_setpoint_diverges() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, _) = record(tmp.path());
    let tampered = |name: &str, edit: fn(&mut SetpointEvent)| {
        let dst = tmp.path().join(name);
        rewrite(&path, &dst, |topic, _, data| {
            if topic.ends_with("setpoint_schedule") {
                let mut ev: SetpointEvent = body(data);
                edit(&mut ev);
                *data = encode(&ev);
            }
        });
        match verify(&dst, false).unwrap() {
            Outcome::Diverged(d, _) => d,
            other => panic!("{name} replayed: {other:?}"),
        }
    };
    let d = tampered("target.mcap", |ev| {
        if ev.kind == SetpointEvent::KIND_TARGET && ev.step == 250 {
            ev.velocity = 0.0;
        }
    });
    assert!(d.step >= 250 && d.step < 300, "{d}");
    let d = tampered("pressure.mcap", |ev| {
        if ev.kind == SetpointEvent::KIND_PRESSURE && ev.step == 400 {
            ev.value = 2.3e5;
        }
    });
    assert_eq!(
        (d.step, d.valve.as_deref()),
        (400, Some("regulator")),
        "{d}"
    );
}

fn create(
    opts: &valve_sim::record::RecordOptions,
    info: &RunInfo,
) -> Result<Recorder, valve_sim::record::Error> {
    Recorder::create(opts, info)
}

/// The bug it guards against: a split file's start state without the loops' setpoints and
/// integrals replays its second file from loops at rest.
#[test]
fn a_split_run_carries_the_loops_state_across_its_seam() {
    let tmp = tempfile::tempdir().unwrap();
    let (info, mut bank) = terminal();
    let opts = options(tmp.path(), Compression::Zstd);
    let mut split = SplitRun::new(&opts, "run.mcap", SplitPolicy::new(0.0, 1).unwrap());
    let mut rec = split.create(&opts, &info, create).unwrap();
    run_steps(&mut rec, &mut bank, 0..350);
    let state = bank.state();
    let io = (&opts, &info, create as fn(&_, &_) -> _);
    split.rotate(&mut rec, io, &state, 350).unwrap();
    run_steps(&mut rec, &mut bank, 350..700);
    rec.finish().unwrap();
    let files = files_of(split.dir()).unwrap();
    assert_eq!(files.len(), 2);
    // The second file alone, from its start state.
    let r = identical(&files[1]);
    assert_eq!(r.steps, 700);
    let start = r.start.unwrap().state.unwrap();
    assert_eq!(start.pressure_loops, state.pressure_loops);
    assert_eq!(start.servos, state.servos);
    match verify_run(&files, true, false).unwrap() {
        RunOutcome::Identical(r) => assert_eq!(r.files.len(), 2),
        other => panic!("{other:?}"),
    }
}
