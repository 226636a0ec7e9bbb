//! `valve_sim replay` as a user runs it: exit codes and messages.

mod common;
mod record_common;

use std::path::Path;
use std::process::Output;

use common::{text, valve_sim};
use record_common::*;
use valve_sim::msgs::Float64;
use valve_sim::record::cdr::encode;
use valve_sim::record::Compression;

fn replay(args: &[&str]) -> Output {
    common::run(&[&["replay"][..], args].concat())
}

#[test]
fn replay_cli_reports_identity_divergence_and_bad_files() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (path, outs) = record(dir, Compression::Zstd, 500);
    let p = path.to_str().unwrap();

    let o = replay(&[p]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(
        out.contains("identical") && out.contains("500 steps"),
        "{out}"
    );
    assert!(out.contains("2000 output messages"), "{out}");

    let o = replay(&["--info", p]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    let supply = format!(
        "supply_pressure = {:?} Pa",
        valve_sim::model::ValveParams::preset("mpye_5_1_8_hf")
            .unwrap()
            .supply_pressure
    );
    for needle in [
        supply.as_str(),
        "complete",
        "/left/state",
        "valve_sim_msgs/msg/ValveState",
        "/left/command_voltage",
        "preset mpye_5_1_8_hf",
        "150 supply_pressure=550000.0",
        "duration:",
    ] {
        assert!(out.contains(needle), "missing {needle:?} in\n{out}");
    }

    let bad = dir.join("tampered.mcap");
    rewrite(&path, &bad, |topic, seq, data| {
        if topic == "/left/mass_flow" && seq == 321 {
            *data = encode(&Float64 {
                data: outs[321].mass_flow * 2.0 + 1e-9,
            });
        }
    });
    let o = replay(&[bad.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}{err}");
    assert!(
        err.contains("first divergence on `/left/mass_flow`"),
        "{err}"
    );
    assert!(
        err.contains("step 321") && err.contains("field `data`"),
        "{err}"
    );

    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let o = replay(&[cut.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("truncated") && err.lines().count() == 1,
        "{err}"
    );
    let o = replay(&["--allow-truncated", cut.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let o = replay(&["--info", cut.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        out.contains("INCOMPLETE") && out.contains("/left/state"),
        "{out}"
    );
    assert!(err.contains("not finalized"), "{err}");

    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"definitely not an mcap file").unwrap();
    for args in [
        vec![junk.to_str().unwrap()],
        vec!["--info", junk.to_str().unwrap()],
    ] {
        let o = replay(&args);
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("is not an MCAP file"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// `valve_sim simulate --input INPUT --duration D --out CSV EXTRA...`.
fn simulate(csv: &Path, input: &str, duration: &str, extra: &[&str]) -> Output {
    valve_sim()
        .args([
            "simulate",
            "--input",
            input,
            "--duration",
            duration,
            "--out",
        ])
        .arg(csv)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn simulate_records_by_default_and_replays_bit_exact() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let csv = dir.join("out.csv");
    let rec_dir = dir.join("recordings");
    let chirp = "chirp:amplitude=4.5,f0=1,f1=80,end=1.5";
    let o = simulate(
        &csv,
        chirp,
        "1.5",
        &["--record-dir", rec_dir.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let files: Vec<_> = std::fs::read_dir(&rec_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1);
    let name = files[0].file_name().unwrap().to_str().unwrap().to_string();
    assert!(
        name.starts_with("valve_sim_") && name.ends_with("Z.mcap"),
        "{name}"
    );
    let o = replay(&[files[0].to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(
        out.contains("1500 steps") && out.contains("6000 output messages"),
        "{out}"
    );
    assert!(out.contains("1500 commands"), "{out}");

    // An explicit file and another compression; --no-record writes nothing.
    let mcap = dir.join("explicit.mcap");
    let step = "step:to=8,at=0.1";
    let o = simulate(
        &csv,
        step,
        "0.5",
        &["--mcap", mcap.to_str().unwrap(), "--compression", "lz4"],
    );
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    assert_eq!(replay(&[mcap.to_str().unwrap()]).status.code(), Some(0));
    let none = dir.join("none");
    let o = simulate(
        &csv,
        step,
        "0.5",
        &["--no-record", "--record-dir", none.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    assert!(!none.exists());
}

#[test]
fn simulate_with_an_unwritable_record_dir_exits_2_before_writing_anything() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let blocker = dir.join("file");
    std::fs::write(&blocker, b"").unwrap();
    let csv = dir.join("out.csv");
    let sub = blocker.join("sub");
    let o = simulate(
        &csv,
        "step:to=8",
        "0.5",
        &["--record-dir", sub.to_str().unwrap()],
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("cannot record to"), "{err}");
    assert!(
        !csv.exists(),
        "the CSV must not be created when recording cannot start"
    );
}

#[test]
fn simulate_valves_3_replays_bit_exact_and_info_lists_the_valves() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let csv = dir.join("out.csv");
    let mcap = dir.join("terminal.mcap");
    let o = simulate(
        &csv,
        "step:to=8,at=0.01",
        "0.2",
        &["--valves", "3", "--mcap", mcap.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    // One row per valve and tick, valve first.
    let rows = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = rows.lines().collect();
    assert_eq!(lines.len(), 1 + 3 * 200);
    assert!(lines[0].starts_with("valve,tick,"), "{}", lines[0]);
    assert!(lines[1].starts_with("v0,1,") && lines[3].starts_with("v2,1,"));
    assert!(lines[600].starts_with("v2,200,"), "{}", lines[600]);

    let o = replay(&[mcap.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    // 200 `states` + 3 valves x 200 ticks x 4 plain messages; 2 profile commands per valve.
    assert!(
        out.contains("200 steps") && out.contains("2600 output messages"),
        "{out}"
    );
    assert!(
        out.contains("terminal of 3 valves") && out.contains("6 commands"),
        "{out}"
    );

    let o = replay(&["--info", mcap.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(out.contains("terminal:  3 valves"), "{out}");
    for v in ["v0", "v1", "v2"] {
        assert!(
            out.contains(&format!("  {v}  preset mpye_5_1_8_hf, flow model ")),
            "{out}"
        );
        assert!(
            out.contains(&format!("/valve_sim/{v}/replay_schedule")),
            "{out}"
        );
    }
    assert!(
        out.contains("/states") && out.contains("ValveStateArray"),
        "{out}"
    );

    // A divergence names the valve.
    let bad = dir.join("bad.mcap");
    rewrite(&mcap, &bad, |topic, seq, data| {
        if topic == "/v1/spool_position" && seq == 50 {
            *data = encode(&Float64 { data: 1.0 });
        }
    });
    let o = replay(&[bad.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}{err}");
    assert!(
        err.contains("valve `v1`") && err.contains("/v1/spool_position"),
        "{out}{err}"
    );
}

#[test]
fn a_terminal_file_gives_each_valve_its_profile_and_errors_name_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let file = dir.join("terminal.yaml");
    std::fs::write(
        &file,
        "valves:\n\
         - {name: flexor, input: 'step:to=8,at=0.01'}\n\
         - {name: extensor, preset: mpye_5_1_4, input: 'step:to=2', params: {supply_pressure: 5.5e5}}\n",
    )
    .unwrap();
    let csv = dir.join("out.csv");
    let mcap = dir.join("t.mcap");
    let run = |extra: &[&str]| {
        valve_sim()
            .args(["simulate", "--duration", "0.05", "--terminal"])
            .arg(&file)
            .arg("--out")
            .arg(&csv)
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&["--mcap", mcap.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let rows = std::fs::read_to_string(&csv).unwrap();
    let last = |name: &str| {
        let row = rows.lines().rfind(|l| l.starts_with(name)).unwrap();
        row.split(',').map(str::to_string).collect::<Vec<_>>()
    };
    // command_voltage_v is the 4th column (after valve, tick, time_s); supply_pressure_pa 19th.
    assert_eq!(
        (last("flexor")[3].as_str(), last("extensor")[3].as_str()),
        ("8.0", "2.0")
    );
    assert_eq!(last("extensor")[18], "550000.0");
    let o = replay(&[mcap.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let (out, _) = text(&replay(&["--info", mcap.to_str().unwrap()]));
    assert!(out.contains("supply_pressure = 550000.0 Pa"), "{out}");

    std::fs::write(
        &file,
        "valves:\n- {name: a, input: 'step:to=8', params: {supply_pressure: 1.0e9}}\n",
    )
    .unwrap();
    let o = run(&["--no-record"]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("valves[0].params.supply_pressure") && err.contains("allowed"),
        "{err}"
    );
}

/// A run of 500 steps whose outputs of steps 200..260 are missing and declared so, as a node
/// that fell behind writes it; with `lose`, the input of step 400 is lost (applied live, not
/// recorded) and declared.
fn thinned_run(dir: &Path, lose: bool) -> std::path::PathBuf {
    use valve_sim::model::{Valve, ValveParams};
    let opts = options(dir, Compression::Zstd);
    let mut rec = valve_sim::record::Recorder::create(&opts, &info("wall")).unwrap();
    let mut valve = Valve::new(ValveParams::preset("mpye_5_1_8_hf").unwrap()).unwrap();
    drive_with(&mut rec, 500, |h, step, now| {
        if step % 100 == 0 {
            let v = 2.0 + step as f64 / 100.0;
            valve.command(v);
            match (step, lose) {
                (400, true) => h.inputs_lost(step, now),
                _ => h.command(&topic_command(step, now, v)),
            }
        }
        let out = valve.step();
        if step == 260 {
            h.gap(200, 60, now);
        }
        if !(200..260).contains(&step) {
            h.tick(step, &out, now + PERIOD_NS);
        }
    });
    rec.finish().unwrap();
    dir.join("run.mcap")
}

/// The bug: replay called a recording the node had thinned under overload corrupt ("a
/// message claims model step 38999, but the file holds at most 37816 ticks"), and a loss of
/// inputs had no outcome of its own.
#[test]
fn replay_checks_a_thinned_recording_and_exits_3_after_a_loss_of_inputs() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let thinned = thinned_run(&a, false);
    let o = replay(&[thinned.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(out.contains("500 steps re-simulated"), "{out}");
    assert!(out.contains("1760 output messages"), "{out}");
    assert!(out.contains("60 ticks were not recorded"), "{out}");

    let lost = thinned_run(&b, true);
    let p = lost.to_str().unwrap();
    let o = replay(&[p]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(3), "{out}{err}");
    assert!(out.contains("identical up to step 400"), "{out}");
    assert!(out.contains("inputs were lost from step 400 on"), "{out}");
    assert!(
        out.contains("400 later output messages not checked"),
        "{out}"
    );
    let o = replay(&["--info", p]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(out.contains("60 ticks not recorded"), "{out}");
    assert!(out.contains("inputs lost from step 400"), "{out}");
}
