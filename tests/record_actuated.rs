//! Recordings of actuated runs: a cylinder on the single valve with a runtime load
//! change, a muscle pair over two valves of a terminal with a runtime load torque and a valve
//! parameter change; both re-simulate bit for bit, `joint_states` included. A tampered actuator
//! parameter or load is a divergence; recordings of formats 1 and 2 keep replaying.

mod common;
mod record_common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use record_common::*;
use valve_sim::model::actuator::table::{actuator_of, muscle_of, muscle_preset, params_of};
use valve_sim::model::{Actuated, Actuator, JointState, Output, ParamValue, ValveParams};
use valve_sim::msgs::JointState as JointStateMsg;
use valve_sim::record::cdr::encode;
use valve_sim::record::reader::scan;
use valve_sim::record::verify::{verify, Outcome, Report};
use valve_sim::record::{
    Compression, Error, JointRun, Joints, Recorder, RunInfo, ScheduleEvent, TerminalTopicNames,
    TopicNames, ValveRun,
};

/// The joint `name` of kind `kind` at its preset, on `valves`, as the node writes it.
fn joint(name: &str, kind: &str, valves: Vec<usize>) -> (JointRun, Actuator) {
    let actuator = actuator_of(kind).unwrap();
    let params = params_of(&actuator)
        .map(|p| (p.name.to_string(), (p.get)(&actuator).unwrap()))
        .collect();
    let run = JointRun {
        name: name.into(),
        actuator: kind.into(),
        preset: muscle_preset(&actuator).map(str::to_string),
        valves,
        params,
    };
    (run, actuator)
}

fn valve_params(chambers: i64) -> ValveParams {
    let mut p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    p.set("chambers", &ParamValue::I64(chambers)).unwrap();
    p.set("substeps", &ParamValue::I64(10)).unwrap();
    p
}

fn cylinder_info() -> (RunInfo, Actuator) {
    let (j, actuator) = joint("cylinder", "cylinder", vec![0]);
    let mut info = info("lockstep");
    info.valves[0].params = valve_params(2);
    info.joints = Some(Joints {
        topic: "/left/joint_states".into(),
        joints: vec![j],
    });
    (info, actuator)
}

/// Records `info`, driven by `tick`, into `dir/run.mcap`.
fn record<T>(
    dir: &Path,
    info: &RunInfo,
    steps: u64,
    tick: impl FnMut(&mut Recorder, u64, i64) -> T,
) -> (PathBuf, Vec<T>) {
    let mut rec = Recorder::create(&options(dir, Compression::Zstd), info).unwrap();
    let outs = drive_with(&mut rec, steps, tick);
    rec.finish().unwrap();
    (dir.join("run.mcap"), outs)
}

/// The cylinder driven like the node: extend at 8 V, a 150 N load from step 200 (set as the
/// node sets it, through `Actuated::update`), retract at 2 V from 350, a reset at 450 and
/// extend again. Returns each step's joint state.
fn record_cylinder(dir: &Path) -> (PathBuf, Vec<JointState>) {
    let (info, mut actuator) = cylinder_info();
    let params = vec![info.valves[0].params.clone()];
    let mut system = Actuated::new(&params, actuator).unwrap();
    record(dir, &info, 600, |rec, step, now| {
        if let Some(v) = match step {
            0 | 451 => Some(8.0),
            350 => Some(2.0),
            _ => None,
        } {
            system.command(0, v);
            rec.command(&topic_command(step, now, v));
        }
        if step == 200 {
            let Actuator::Cylinder(c) = &mut actuator else {
                unreachable!()
            };
            c.load_force = 150.0;
            system.update(&params, actuator).unwrap();
            rec.parameter(step, now, "load_force", &ParamValue::F64(150.0));
        }
        if step == 450 {
            system.reset();
            rec.reset(step, now);
        }
        let o = system.step();
        let joint = o.joint.unwrap();
        rec.tick(step, &o.valves[0], now + PERIOD_NS);
        rec.joint_states(step, &[joint], now + PERIOD_NS);
        joint
    })
}

fn identical(path: &Path) -> Report {
    match verify(path, false).unwrap() {
        Outcome::Identical(r) => r,
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_actuated_cylinder_run_with_a_load_change_replays_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (path, live) = record_cylinder(dir);
    // The run does something: the piston extends, and the load slows it.
    // The run does something: the piston extends onto its end stop at 8 V (stroke 0.1 m,
    // the stiff contact compressed by the net force), the 150 N load against extension
    // compresses it less, 2 V retracts it.
    let x = |s: usize| live[s].position;
    assert!(live[20].velocity > 1.0 && x(199) > 0.1, "{:?}", live[199]);
    assert!(x(250) < x(199) && x(250) > 0.1, "{} {}", x(250), x(199));
    assert!(x(449) < 0.001, "{:?}", live[449]);
    let r = identical(&path);
    assert_eq!((r.steps, r.parameter_changes, r.resets), (600, 1, 1));
    assert_eq!(r.commands_applied, 3);
    // Four outputs and joint_states per tick.
    assert_eq!(r.messages_checked, 600 * 5);
    // joint_states is recorded, typed, and holds the live states bit for bit.
    let s = scan(&path).unwrap();
    let ch = s
        .channels
        .values()
        .find(|c| c.topic == "/left/joint_states")
        .expect("a joint_states channel");
    assert_eq!(ch.schema_name, "sensor_msgs/msg/JointState");
    assert_eq!(ch.count, 600);
    let mut seen = 0;
    rewrite(&path, &dir.join("copy.mcap"), |topic, seq, data| {
        if topic == "/left/joint_states" {
            let m: JointStateMsg = body(data);
            let j = live[seq as usize];
            assert_eq!(m.name, ["cylinder"]);
            assert_eq!(m.header.frame_id, "valve");
            let bits = |v: &[f64]| v[0].to_bits();
            assert_eq!(
                (bits(&m.position), bits(&m.velocity), bits(&m.effort)),
                (
                    j.position.to_bits(),
                    j.velocity.to_bits(),
                    j.effort.to_bits()
                )
            );
            seen += 1;
        }
    });
    assert_eq!(seen, 600);
    // The command line: `replay` says identical, `replay --info` lists the joint.
    let run = |args: &[&str]| {
        let o = common::valve_sim()
            .arg("replay")
            .args(args)
            .arg(&path)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        (o.status.code(), text + &String::from_utf8_lossy(&o.stderr))
    };
    let (code, out) = run(&[]);
    assert_eq!(code, Some(0), "{out}");
    assert!(
        out.contains("identical") && out.contains("600 steps"),
        "{out}"
    );
    let (code, out) = run(&["--info"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("joints:    on `/left/joint_states`"), "{out}");
    assert!(out.contains("  cylinder  cylinder on the valve"), "{out}");
    assert!(out.contains("    load_force = 0.0 N"), "{out}");
    assert!(out.contains("    bore = 0.025 m"), "{out}");
    assert!(!out.contains("WARNING"), "{out}");
}

/// `path` copied to `dst` with the parameter change `name` of the schedules set to `value`.
fn with_load(path: &Path, dst: &Path, name: &str, value: f64) {
    rewrite(path, dst, |topic, _, data| {
        if topic.ends_with("replay_schedule") {
            let mut ev: ScheduleEvent = body(data);
            if ev.parameter_name == name {
                ev.double_value = value;
                *data = encode(&ev);
            }
        }
    });
}

#[test]
fn a_tampered_actuator_parameter_or_load_is_a_divergence_or_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (path, _) = record_cylinder(dir);
    // A heavier piston: the run no longer reproduces.
    let heavy = dir.join("heavy.mcap");
    with_metadata(&path, &heavy, "joint.cylinder.param.piston_mass", "1.5");
    let Outcome::Diverged(d, _) = verify(&heavy, false).unwrap() else {
        panic!("a heavier piston replayed identically");
    };
    assert!(d.step < 200, "{d}");
    // A bore out of range: the actuator does not build, named.
    let bad = dir.join("bad.mcap");
    with_metadata(&path, &bad, "joint.cylinder.param.bore", "5.0");
    let e = verify(&bad, false).unwrap_err();
    assert!(
        matches!(&e, Error::Actuator { joint, .. } if joint == "cylinder"),
        "{e}"
    );
    assert!(e.to_string().contains("bore"), "{e}");
    // A different load in the schedule: diverges from step 200 on, on the joint or a valve
    // output, whichever is written first.
    let load = dir.join("load.mcap");
    with_load(&path, &load, "load_force", 140.0);
    let Outcome::Diverged(d, _) = verify(&load, false).unwrap() else {
        panic!("a different load replayed identically");
    };
    assert!(d.step >= 200, "{d}");
    // A joint's state tampered alone is found on joint_states, naming the joint and field.
    let moved = dir.join("moved.mcap");
    rewrite(&path, &moved, |topic, seq, data| {
        if topic == "/left/joint_states" && seq == 300 {
            let mut m: JointStateMsg = body(data);
            m.velocity[0] = f64::from_bits(m.velocity[0].to_bits() ^ 1);
            *data = encode(&m);
        }
    });
    let Outcome::Diverged(d, _) = verify(&moved, false).unwrap() else {
        panic!("a tampered joint state replayed identically");
    };
    assert_eq!((d.step, d.topic.as_str()), (300, "/left/joint_states"));
    assert_eq!(d.field, "joint `cylinder` velocity", "{d}");
}

#[test]
fn an_actuated_muscle_pair_of_a_terminal_replays_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let names = ["wrist", "flexor", "extensor"];
    let (j, mut actuator) = joint("elbow", "muscle_pair", vec![1, 2]);
    let mut info = RunInfo {
        valves: names
            .iter()
            .map(|n| ValveRun {
                name: n.to_string(),
                params: valve_params(1),
                topics: TopicNames::for_valve("/arm", "terminal", n),
            })
            .collect(),
        terminal: Some(TerminalTopicNames::for_node("/arm")),
        joints: Some(Joints {
            topic: "/arm/joint_states".into(),
            joints: vec![j],
        }),
        ..info("lockstep")
    };
    info.node_name = "terminal".into();
    info.namespace = "/arm".into();
    let mut wrist = valve_sim::model::Valve::new(info.valves[0].params.clone()).unwrap();
    let mut params = vec![info.valves[1].params.clone(), info.valves[2].params.clone()];
    let mut system = Actuated::new(&params, actuator).unwrap();
    let (path, live) = record(dir, &info, 800, |rec, step, now| {
        let swap = step >= 400;
        if step == 0 || step == 400 {
            let (f, e) = if swap { (2.0, 8.0) } else { (8.0, 2.0) };
            system.command(0, f);
            system.command(1, e);
            rec.valve_command(1, &topic_command(step, now, f));
            rec.valve_command(2, &topic_command(step, now, e));
            wrist.command(6.0);
            rec.valve_command(0, &topic_command(step, now, 6.0));
        }
        if step == 200 {
            // `elbow.load_torque`, recorded on the joint's first valve's schedule.
            let Actuator::MusclePair(p) = &mut actuator else {
                unreachable!()
            };
            p.load_torque = 2.0;
            system.update(&params, actuator).unwrap();
            rec.valve_parameter(1, step, now, "load_torque", &ParamValue::F64(2.0));
        }
        if step == 300 {
            // `extensor.supply_pressure`: the node updates the whole joint.
            let v = ParamValue::F64(5.0e5);
            params[1].set("supply_pressure", &v).unwrap();
            system.update(&params, actuator).unwrap();
            rec.valve_parameter(2, step, now, "supply_pressure", &v);
        }
        let o = system.step();
        let outs: [Output; 3] = [wrist.step(), o.valves[0], o.valves[1]];
        if step % 10 == 0 {
            for (v, out) in outs.iter().enumerate() {
                rec.valve_tick(v, step, out, now + PERIOD_NS);
            }
        }
        rec.states(step, &outs, now + PERIOD_NS);
        rec.joint_states(step, &[o.joint.unwrap()], now + PERIOD_NS);
        o.joint.unwrap().position
    });
    // The joint swings positive (flexor), then back negative once the commands swap.
    assert!(
        live[399] > 0.05 && live[799] < -0.05,
        "{} {}",
        live[399],
        live[799]
    );
    let r = identical(&path);
    assert_eq!((r.steps, r.parameter_changes), (800, 2));
    assert_eq!(r.commands_applied, 6);
    // states and joint_states every tick, four outputs of three valves every 10th.
    assert_eq!(r.messages_checked, 800 * 2 + 80 * 12);
    let m = RunInfo::from_metadata(&scan(&path).unwrap().metadata("valve_sim").unwrap().clone());
    assert_eq!(m.unwrap().joint_list()[0].valves, [1, 2]);
    // The load torque is what the replay applies: another one diverges from step 200 on.
    let load = dir.join("load.mcap");
    with_load(&path, &load, "load_torque", 1.5);
    let Outcome::Diverged(d, _) = verify(&load, false).unwrap() else {
        panic!("a different load torque replayed identically");
    };
    assert!(d.step >= 200 && d.valve.as_deref() != Some("wrist"), "{d}");
}

#[test]
fn recordings_of_format_1_and_2_keep_replaying() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // Format 1: a single valve on fixed chambers (byte for byte pinned in record_format_pin).
    let (path, _) = record_common::record(dir, Compression::Zstd, 400);
    let meta = scan(&path).unwrap().metadata("valve_sim").unwrap().clone();
    assert_eq!(meta["format_version"], "1");
    assert!(!meta.contains_key("joints"));
    assert_eq!(identical(&path).steps, 400);
    // Format 2: a terminal on fixed chambers.
    let info = RunInfo::simulate_terminal(
        vec![("a".into(), valve_params(2)), ("b".into(), valve_params(1))],
        BTreeMap::new(),
    );
    let dir2 = dir.join("terminal");
    let mut valves: Vec<_> = (info.valves.iter())
        .map(|v| valve_sim::model::Valve::new(v.params.clone()).unwrap())
        .collect();
    let (path, _) = record(&dir2, &info, 300, |rec, step, now| {
        if step == 5 {
            valves[1].command(9.0);
            rec.valve_command(1, &topic_command(step, now, 9.0));
        }
        let outs: Vec<Output> = valves.iter_mut().map(|v| v.step()).collect();
        rec.states(step, &outs, now + PERIOD_NS);
    });
    let meta = scan(&path).unwrap().metadata("valve_sim").unwrap().clone();
    assert_eq!(meta["format_version"], "2");
    assert_eq!(identical(&path).commands_applied, 1);
    // A format 2 recording that names joints only in `extra` (before format 3) is refused,
    // naming them, instead of replayed as if on fixed chambers.
    let old = dir.join("old.mcap");
    with_metadata(&path, &old, "extra.joint.elbow.actuator", "muscle_pair");
    let e = verify(&old, false).unwrap_err();
    assert!(matches!(&e, Error::Actuated(j) if j == "elbow"), "{e}");
}

/// A single DMSP-40 (not the kind's default DMSP-20) lifting its load at 10 V: no float
/// parameter sets its size, so the run records it as `joint.lift.preset` and replay rebuilds
/// that muscle; the same file claiming a DMSP-20 diverges.
#[test]
fn a_single_muscle_of_a_non_default_size_replays_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let actuator = muscle_of("dmsp_40").unwrap();
    let (mut run, _) = joint("lift", "muscle", vec![0]);
    run.params = params_of(&actuator)
        .map(|p| (p.name.to_string(), (p.get)(&actuator).unwrap()))
        .collect();
    run.preset = muscle_preset(&actuator).map(str::to_string);
    assert_eq!(run.preset.as_deref(), Some("dmsp_40"));
    let mut info = info("lockstep");
    info.valves[0].params = valve_params(1);
    info.joints = Some(Joints {
        topic: "/left/joint_states".into(),
        joints: vec![run],
    });
    let params = vec![info.valves[0].params.clone()];
    let mut system = Actuated::new(&params, actuator).unwrap();
    let (path, live) = record(dir, &info, 400, |rec, step, now| {
        if step == 0 {
            system.command(0, 10.0);
            rec.command(&topic_command(step, now, 10.0));
        }
        let o = system.step();
        let joint = o.joint.unwrap();
        rec.tick(step, &o.valves[0], now + PERIOD_NS);
        rec.joint_states(step, &[joint], now + PERIOD_NS);
        joint
    });
    assert!(live[399].position > 1e-3, "it contracts: {:?}", live[399]);
    assert_eq!(identical(&path).steps, 400);
    let other = dir.join("dmsp_20.mcap");
    with_metadata(&path, &other, "joint.lift.preset", "dmsp_20");
    let outcome = verify(&other, false).unwrap();
    assert!(matches!(outcome, Outcome::Diverged(..)), "{outcome:?}");
}
