//! `valve_sim replay` as a user runs it: exit codes and messages.

mod record_common;

use std::path::Path;
use std::process::{Command, Output};

use record_common::*;
use valve_sim::msgs::Float64;
use valve_sim::record::cdr::encode;
use valve_sim::record::Compression;

fn replay(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_valve_sim"))
        .arg("replay")
        .args(args)
        .output()
        .unwrap()
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn replay_cli_reports_identity_divergence_and_bad_files() {
    let dir = tmpdir("cli");
    let (path, outs) = record(&dir, Compression::Zstd, 500);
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
    std::fs::remove_dir_all(dir).unwrap();
}

/// `valve_sim simulate --input INPUT --duration D --out CSV EXTRA...`.
fn simulate(csv: &Path, input: &str, duration: &str, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_valve_sim"))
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
    let dir = tmpdir("sim");
    std::fs::create_dir_all(&dir).unwrap();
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
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn simulate_with_an_unwritable_record_dir_exits_2_before_writing_anything() {
    let dir = tmpdir("sim_unwritable");
    std::fs::create_dir_all(&dir).unwrap();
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
    std::fs::remove_dir_all(dir).unwrap();
}
