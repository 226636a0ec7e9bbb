//! Split recordings (`record::split`): a terminal run with `--record-max-duration` writes
//! numbered files of one run in a directory named after it; each file replays alone from its
//! start state; the directory and any consecutive files replay as a set with every seam
//! checked; a set with a file missing, or with a file of another run in it, is refused naming
//! the seam. A run that is not split keeps its one file.

mod common;

use std::path::{Path, PathBuf};

use common::{text, valve_sim};

/// A terminal with a muscle pair and a free valve, each valve on its own sine: joints,
/// clamped setpoints and commands at every tick cross every seam.
const TERMINAL: &str = "valves:\n\
     - {name: spare, input: 'sine:amplitude=6,freq=3'}\n\
     - {name: flexor, input: 'sine:amplitude=4,freq=5', params: {substeps: 10}}\n\
     - {name: extensor, input: 'step:to=2,at=0.05', params: {substeps: 10}}\n\
     joints:\n\
     - {name: elbow, actuator: muscle_pair, valves: [flexor, extensor]}\n";

/// Runs `simulate --terminal` for `duration` s into `dir/arm.mcap` with `extra` flags.
fn simulate(dir: &Path, duration: &str, input: &str, extra: &[&str]) -> std::process::Output {
    let yaml = dir.join("arm.yaml");
    std::fs::write(&yaml, input).unwrap();
    let o = valve_sim()
        .current_dir(dir)
        .args(["simulate", "--terminal", "arm.yaml", "--duration", duration])
        .args(["--out", "/dev/null", "--mcap", "arm.mcap"])
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{:?}", text(&o));
    o
}

fn replay(dir: &Path, args: &[&Path]) -> std::process::Output {
    valve_sim()
        .current_dir(dir)
        .arg("replay")
        .args(args)
        .output()
        .unwrap()
}

/// A run of 0.35 s split every 0.1 s: its directory, `arm/` in a fresh directory.
fn split_run() -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    simulate(
        tmp.path(),
        "0.35",
        TERMINAL,
        &["--record-max-duration", "0.1"],
    );
    let run = tmp.path().join("arm");
    (tmp, run)
}

/// The stderr of a replay of `args` that is refused (exit 2).
fn refused(dir: &Path, args: &[&Path]) -> String {
    let o = replay(dir, args);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    err
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut f: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    f.sort();
    f
}

#[test]
fn a_split_run_is_numbered_files_each_replaying_alone_and_the_directory_with_its_seams() {
    let (tmp, run) = split_run();
    let names: Vec<String> = (files(&run).iter())
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        ["arm_0.mcap", "arm_1.mcap", "arm_2.mcap", "arm_3.mcap"]
    );
    assert!(!tmp.path().join("arm.mcap").exists());
    for (k, f) in files(&run).iter().enumerate() {
        let o = replay(tmp.path(), &[f]);
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(0), "{f:?}: {out} {err}");
        let from = format!("file {k} of split run `arm`, from step {}", k * 100);
        assert!(out.contains(&from), "{out}");
    }
    let o = replay(tmp.path(), &[&run]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out} {err}");
    assert!(
        out.contains("split run `arm`, 4 files, 3 seams join bit for bit, 350 steps"),
        "{out}"
    );
    let f = files(&run);
    let o = replay(tmp.path(), &[&f[2], &f[1]]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let o = valve_sim()
        .args(["replay", "--info"])
        .arg(&f[1])
        .output()
        .unwrap();
    let (out, _) = text(&o);
    assert!(
        out.contains("split:     file 1 of run `arm`, from step 100, continues in arm_2.mcap"),
        "{out}"
    );
}

#[test]
fn a_file_missing_from_a_split_run_is_found_at_its_seam() {
    let (tmp, run) = split_run();
    let f = files(&run);
    let err = refused(tmp.path(), &[&f[0], &f[2]]);
    assert!(
        err.contains("file 2 follows file 0: file 1 is missing"),
        "{err}"
    );
    // In a directory, a missing last file is found too: the one before says it continues.
    std::fs::remove_file(&f[3]).unwrap();
    let err = refused(tmp.path(), &[&run]);
    assert!(
        err.contains("continues in `arm_3.mcap`, which is missing"),
        "{err}"
    );
    std::fs::remove_file(&f[0]).unwrap();
    let err = refused(tmp.path(), &[&run]);
    assert!(err.contains("file 0 is missing"), "{err}");
}

#[test]
fn a_file_of_another_run_with_the_same_name_does_not_join_at_the_seam() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    simulate(
        a.path(),
        "0.25",
        TERMINAL,
        &["--record-max-duration", "0.1"],
    );
    let other = TERMINAL.replace("freq=5", "freq=6");
    simulate(b.path(), "0.25", &other, &["--record-max-duration", "0.1"]);
    let (fa, fb) = (files(&a.path().join("arm")), files(&b.path().join("arm")));
    // Each file is fine on its own, and so is its own run.
    let o = replay(a.path(), &[&fb[1]]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let err = refused(a.path(), &[&fa[0], &fb[1]]);
    let seam = "the second's start state is not the state the first ends in: valve 1's state";
    assert!(err.contains(seam), "{err}");
}

#[test]
fn a_run_that_is_not_split_is_one_file_without_a_start_record() {
    let tmp = tempfile::tempdir().unwrap();
    simulate(tmp.path(), "0.05", TERMINAL, &[]);
    let f = tmp.path().join("arm.mcap");
    let o = valve_sim()
        .args(["replay", "--info"])
        .arg(&f)
        .output()
        .unwrap();
    let (out, _) = text(&o);
    assert!(o.status.success() && !out.contains("split:"), "{out}");
    let o = replay(tmp.path(), &[&f, &f]);
    let (_, err) = text(&o);
    assert!(err.contains("is not a file of a split run"), "{err}");
}

#[test]
fn a_duration_out_of_range_is_refused_naming_the_flag_and_the_range() {
    let tmp = tempfile::tempdir().unwrap();
    let o = valve_sim()
        .current_dir(tmp.path())
        .args(["simulate", "--valves", "2", "--input", "step:to=6"])
        .args([
            "--duration",
            "0.1",
            "--out",
            "/dev/null",
            "--record-max-duration=-1",
        ])
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--record-max-duration") && err.contains("[0, 604800] s"),
        "{err}"
    );
}
