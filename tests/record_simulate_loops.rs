//! `valve_sim simulate` records the runs that use the control loops: every pressure setpoint
//! and joint target it hands the bank (a profile's changes, a trajectory's samples) is on the
//! setpoint schedule at the step before which it takes effect, the step a voltage command of
//! the same profile gets, so `valve_sim replay` re-simulates the run bit for bit (a split one
//! file by file and as a run); a tampered setpoint is a divergence.

mod common;
mod record_common;

use std::path::{Path, PathBuf};

use common::{run, text};
use record_common::*;
use valve_sim::record::cdr::encode;
use valve_sim::record::verify::{verify, Divergence, Outcome};
use valve_sim::record::SetpointEvent;

fn example(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/examples");
    path.join(name).display().to_string()
}

/// `simulate ARGS --duration D` recorded to `dir/run.mcap`, which must succeed: the file.
fn record(dir: &Path, args: &[&str], duration: &str) -> PathBuf {
    let (csv, mcap) = (dir.join("run.csv"), dir.join("run.mcap"));
    let files = [
        "--duration",
        duration,
        "--out",
        csv.to_str().unwrap(),
        "--mcap",
        mcap.to_str().unwrap(),
    ];
    let o = run(&[&["simulate"][..], args, &files].concat());
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    mcap
}

/// `valve_sim replay FILE` exits 0 and `verify` finds the file identical, `steps` steps with
/// `applied` setpoints.
fn replays(path: &Path, steps: u64, applied: u64) {
    let o = run(&["replay", path.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(out.contains("identical"), "{out}");
    match verify(path, false).unwrap() {
        Outcome::Identical(r) => assert_eq!((r.steps, r.setpoints_applied), (steps, applied)),
        other => panic!("{other:?}"),
    }
}

/// The file's setpoint schedule, in file order.
fn setpoints(path: &Path) -> Vec<SetpointEvent> {
    let mut events = Vec::new();
    let copy = path.with_extension("copy.mcap");
    rewrite(path, &copy, |topic, _, data| {
        if topic == "/valve_sim/setpoint_schedule" {
            events.push(body(data));
        }
    });
    events
}

/// `path` with `edit` applied to its setpoint of step `at`, replayed: its divergence, within
/// 50 steps of `at` (`valve_sim replay` exits 1 naming it).
fn tampered(path: &Path, at: u64, edit: impl Fn(&mut SetpointEvent)) -> Divergence {
    let dst = path.with_extension("tampered.mcap");
    rewrite(path, &dst, |topic, _, data| {
        if topic == "/valve_sim/setpoint_schedule" {
            let mut ev: SetpointEvent = body(data);
            if ev.step == at {
                edit(&mut ev);
            }
            *data = encode(&ev);
        }
    });
    let o = run(&["replay", dst.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}{err}");
    assert!(err.contains("first divergence"), "{err}");
    let d = match verify(&dst, false).unwrap() {
        Outcome::Diverged(d, _) => *d,
        other => panic!("a tampered setpoint replayed: {other:?}"),
    };
    assert!((at..at + 50).contains(&d.step), "{d}");
    d
}

/// (kind, step, index, value) of each event.
fn steps(events: &[SetpointEvent]) -> Vec<(u8, u64, u32, f64)> {
    (events.iter())
        .map(|e| (e.kind, e.step, e.index, e.value))
        .collect()
}

#[test]
fn a_recorded_pressure_mode_terminal_run_replays_and_a_tampered_setpoint_diverges() {
    let tmp = tempfile::tempdir().unwrap();
    let terminal = example("pressure_chamber.yaml");
    let path = record(tmp.path(), &["--terminal", &terminal], "0.6");
    let p = SetpointEvent::KIND_PRESSURE;
    // 2 bar from the start, 5 bar from 0.4 s: before steps 0 and 400, as a voltage command.
    assert_eq!(
        steps(&setpoints(&path)),
        [(p, 0, 0, 2.0e5), (p, 400, 0, 5.0e5)]
    );
    replays(&path, 600, 2);
    let d = tampered(&path, 400, |ev| ev.value = 4.5e5);
    assert_eq!(d.valve.as_deref(), Some("chamber"), "{d}");
}

#[test]
fn a_recorded_position_mode_elbow_step_replays_and_a_tampered_target_diverges() {
    let tmp = tempfile::tempdir().unwrap();
    let terminal = example("elbow_position.yaml");
    let path = record(tmp.path(), &["--terminal", &terminal], "0.3");
    let t = SetpointEvent::KIND_TARGET;
    assert_eq!(steps(&setpoints(&path)), [(t, 0, 0, 0.0), (t, 100, 0, 0.5)]);
    replays(&path, 300, 2);
    tampered(&path, 100, |ev| ev.value = 0.4);
}

#[test]
fn a_recorded_single_cylinder_in_position_mode_replays_and_a_tampered_target_diverges() {
    let tmp = tempfile::tempdir().unwrap();
    let args = [
        "--actuator",
        "cylinder",
        "--set",
        "chambers=2",
        "--set",
        "substeps=10",
        "--set",
        "control=position",
        "--input",
        "step:to=0.05,at=0.1",
    ];
    let path = record(tmp.path(), &args, "0.3");
    let t = SetpointEvent::KIND_TARGET;
    assert_eq!(
        steps(&setpoints(&path)),
        [(t, 0, 0, 0.0), (t, 100, 0, 0.05)]
    );
    replays(&path, 300, 2);
    let d = tampered(&path, 100, |ev| ev.value = 0.06);
    assert_eq!(d.valve, None, "{d}");
}

#[test]
fn a_recorded_trajectory_run_replays_every_sample_and_a_tampered_sample_diverges() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(
        dir.join("move.yaml"),
        "joint_names: [elbow]\n\
         points:\n\
         - {positions: [0.2], time_from_start: 0.1}\n\
         - {positions: [0.3], velocities: [0.0], accelerations: [0.0], time_from_start: 0.2}\n",
    )
    .unwrap();
    let file = dir.join("arm.yaml");
    std::fs::write(
        &file,
        "valves:\n\
         - {name: flexor, params: {substeps: 10, chambers: 1}}\n\
         - {name: extensor, params: {substeps: 10, chambers: 1}}\n\
         joints:\n\
         - {name: elbow, actuator: muscle_pair, valves: [flexor, extensor], control: position}\n\
         trajectory: move.yaml\n",
    )
    .unwrap();
    let path = record(dir, &["--terminal", file.to_str().unwrap()], "0.3");
    // One target a tick, before its step, with the sample's velocity feed-forward.
    let events = setpoints(&path);
    assert_eq!(events.len(), 300);
    assert!((events.iter().enumerate())
        .all(|(i, e)| e.step == i as u64 && e.kind == SetpointEvent::KIND_TARGET && e.index == 0));
    assert!(
        events[50].value > 0.0 && events[50].velocity > 0.0,
        "{:?}",
        events[50]
    );
    assert_eq!((events[299].value, events[299].velocity), (0.3, 0.0));
    replays(&path, 300, 300);
    tampered(&path, 150, |ev| ev.value += 0.01);
}

#[test]
fn a_split_recording_with_loops_replays_file_by_file_and_as_a_run() {
    let tmp = tempfile::tempdir().unwrap();
    let terminal = example("pressure_chamber.yaml");
    // Files of 0.25 s: the 5 bar step (0.4 s) in the second, which holds 2 bar from its start
    // state until then (steps count from the run's start).
    let args = ["--terminal", &terminal, "--record-max-duration", "0.25"];
    let path = record(tmp.path(), &args, "0.6");
    let dir = path.with_extension("");
    let file = |i: usize| dir.join(format!("run_{i}.mcap"));
    for (i, (steps, applied)) in [(250, 1), (500, 1), (600, 0)].into_iter().enumerate() {
        replays(&file(i), steps, applied);
    }
    let o = run(&["replay", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    tampered(&file(1), 400, |ev| ev.value = 4.5e5);
}
