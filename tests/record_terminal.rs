//! A valve terminal's recording: per-valve channels and schedules, terminal-wide `states` and
//! `command_voltages`; replay re-simulates every valve bit for bit and names a diverging valve.

mod record_common;

use std::collections::BTreeMap;
use std::path::PathBuf;

use record_common::*;
use tempfile::TempDir;
use valve_sim::model::{Output, ParamValue, Valve, ValveParams};
use valve_sim::msgs::{Float64MultiArray, ValveStateArray};
use valve_sim::record::cdr::encode;
use valve_sim::record::reader::scan;
use valve_sim::record::verify::{verify, Outcome};
use valve_sim::record::{Compression, Recorder, RunInfo, TerminalTopicNames, TopicNames, ValveRun};

const NAMES: [&str; 3] = ["flexor", "extensor", "wrist"];
const PRESETS: [&str; 3] = ["mpye_5_1_8_hf", "mpye_5_1_4", "mpye_5_m5"];

fn terminal_info() -> RunInfo {
    RunInfo {
        source: "test".into(),
        node_name: "terminal".into(),
        namespace: "/arm".into(),
        clock_mode: "lockstep".into(),
        valves: NAMES
            .iter()
            .zip(PRESETS)
            .map(|(n, p)| ValveRun {
                name: n.to_string(),
                params: ValveParams::preset(p).unwrap(),
                topics: TopicNames::for_valve("/arm", "terminal", n),
            })
            .collect(),
        terminal: Some(TerminalTopicNames::for_node("/arm")),
        joints: None,
        extra: BTreeMap::new(),
    }
}

/// Drive three valves the way a terminal node does: commands on two valves' own topics,
/// `command_voltages` (with a NaN and, once, the wrong length), a parameter change on one
/// valve, a reset of all; per-valve plain topics every 10th tick, `states` every tick.
/// Returns each step's outputs.
fn drive(rec: &mut Recorder, steps: u64) -> Vec<Vec<Output>> {
    let info = terminal_info();
    let mut valves: Vec<Valve> = info
        .valves
        .iter()
        .map(|v| Valve::new(v.params.clone()).unwrap())
        .collect();
    let mut all = Vec::new();
    for step in 0..steps {
        let now = (step as i64 + 1000) * PERIOD_NS;
        match step {
            0 => {
                valves[0].command(7.5);
                rec.valve_command(0, &topic_command(step, now, 7.5));
            }
            10 => {
                valves[1].command(3.0);
                rec.valve_command(1, &topic_command(step, now, 3.0));
            }
            50 => {
                let data = [6.0, f64::NAN, 8.0];
                valves[0].command(6.0);
                valves[2].command(8.0);
                rec.command_voltages(&topic_command(step, now, 0.0), &data);
            }
            60 => rec.command_voltages(&topic_command(step, now, 0.0), &[1.0]),
            150 => {
                let v = ParamValue::F64(5.5e5);
                let mut p = info.valves[1].params.clone();
                p.set("supply_pressure", &v).unwrap();
                valves[1].update_params(p).unwrap();
                rec.valve_parameter(1, step, now, "supply_pressure", &v);
            }
            250 => {
                valves.iter_mut().for_each(Valve::reset);
                rec.reset(step, now);
            }
            _ => {}
        }
        let outs: Vec<Output> = valves.iter_mut().map(Valve::step).collect();
        let stamp = now + PERIOD_NS;
        if step % 10 == 0 {
            for (i, o) in outs.iter().enumerate() {
                rec.valve_tick(i, step, o, stamp);
            }
        }
        rec.states(step, &outs, stamp);
        all.push(outs);
    }
    all
}

/// A terminal run of `steps` recorded into `run.mcap` in a new temporary directory (removed
/// when the returned handle drops): the handle, the file and the outputs.
fn record_terminal(steps: u64) -> (TempDir, PathBuf, Vec<Vec<Output>>) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let mut rec = Recorder::create(&options(dir, Compression::Zstd), &terminal_info()).unwrap();
    let outs = drive(&mut rec, steps);
    let stats = rec.finish().unwrap();
    assert_eq!(stats.ticks_written, steps);
    let path = dir.join("run.mcap");
    (tmp, path, outs)
}

#[test]
fn a_terminal_recording_replays_every_valve_bit_for_bit() {
    let (_tmp, path, outs) = record_terminal(400);
    // The parameter change moved only the extensor; the others still match a fresh run.
    assert_ne!(outs[399][1].supply_pressure, outs[100][1].supply_pressure);
    assert_eq!(outs[399][0].supply_pressure, outs[100][0].supply_pressure);
    let s = scan(&path).unwrap();
    let count = |topic: &str| {
        s.channels
            .values()
            .find(|c| c.topic == topic)
            .map_or(0, |c| c.count)
    };
    assert_eq!(count("/arm/states"), 400);
    assert_eq!(count("/arm/command_voltages"), 2);
    assert_eq!(count("/arm/flexor/state"), 40);
    assert_eq!(count("/arm/flexor/command_voltage"), 1);
    assert_eq!(count("/arm/wrist/command_voltage"), 0);
    // flexor: own command, array command, reset; extensor: command, parameter, reset.
    assert_eq!(count("/arm/terminal/flexor/replay_schedule"), 3);
    assert_eq!(count("/arm/terminal/extensor/replay_schedule"), 3);
    assert_eq!(count("/arm/terminal/wrist/replay_schedule"), 2);
    match verify(&path, false).unwrap() {
        Outcome::Identical(r) => {
            assert_eq!(r.steps, 400);
            assert_eq!(r.messages_checked, 400 + 3 * 40 * 4);
            assert_eq!(r.commands, 2 + 2);
            assert_eq!(r.commands_applied, 4);
            assert_eq!(r.parameter_changes, 1);
            assert_eq!(r.resets, 1);
            assert_eq!(r.info.unwrap(), terminal_info());
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_altered_output_is_a_divergence_naming_the_valve() {
    let (_tmp, path, outs) = record_terminal(300);
    let dir = path.parent().unwrap();
    let bad = dir.join("states.mcap");
    rewrite(&path, &bad, |topic, seq, data| {
        if topic == "/arm/states" && seq == 200 {
            let mut m: ValveStateArray = body(data);
            m.states[1].spool_position += 1e-12;
            *data = encode(&m);
        }
    });
    let Outcome::Diverged(d, _) = verify(&bad, false).unwrap() else {
        panic!("tampering not detected");
    };
    assert_eq!(d.valve.as_deref(), Some("extensor"));
    assert_eq!((d.topic.as_str(), d.step), ("/arm/states", 200));
    assert_eq!(d.field, "spool_position");
    assert_eq!(
        d.recomputed,
        serde_json::json!(outs[200][1].spool_position).to_string()
    );
    assert!(d.to_string().contains("valve `extensor`"), "{d}");

    // A per-valve channel names its valve too.
    let bad = dir.join("wrist.mcap");
    rewrite(&path, &bad, |topic, seq, data| {
        if topic == "/arm/wrist/mass_flow" && seq == 120 {
            *data = encode(&valve_sim::msgs::Float64 { data: 1.0 });
        }
    });
    let Outcome::Diverged(d, _) = verify(&bad, false).unwrap() else {
        panic!("tampering not detected");
    };
    assert_eq!(d.valve.as_deref(), Some("wrist"));
    assert_eq!((d.field.as_str(), d.step), ("data", 120));

    // A command altered in one valve's schedule diverges that valve, at the step it took effect.
    let bad = dir.join("schedule.mcap");
    rewrite(&path, &bad, |topic, seq, data| {
        if topic == "/arm/terminal/wrist/replay_schedule" && seq == 0 {
            let mut ev: valve_sim::record::ScheduleEvent = body(data);
            ev.command_voltage = 2.0;
            *data = encode(&ev);
        }
    });
    let Outcome::Diverged(d, _) = verify(&bad, false).unwrap() else {
        panic!("tampering not detected");
    };
    assert_eq!((d.valve.as_deref(), d.step), (Some("wrist"), 50));
}

#[test]
fn command_voltages_are_recorded_as_received() {
    let (_tmp, path, _) = record_terminal(80);
    let mut got = Vec::new();
    rewrite(&path, &path.with_extension("copy"), |topic, _, data| {
        if topic == "/arm/command_voltages" {
            got.push(body::<Float64MultiArray>(data).data);
        }
    });
    assert_eq!(got.len(), 2);
    assert_eq!(
        (got[0][0], got[0][2], got[1].as_slice()),
        (6.0, 8.0, &[1.0][..])
    );
    assert!(got[0][1].is_nan());
}
