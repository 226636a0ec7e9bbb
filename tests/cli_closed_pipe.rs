//! Every subcommand with a standard output whose reader is already gone (`| head` that has
//! exited): a clean exit 0, no panic (not "Broken pipe" and exit code 101, as from
//! `valve_sim analyze | (sleep 0.05)`); a closed standard error, the same. Also the first word
//! that is no subcommand.

mod common;

use std::path::Path;
use std::process::{Command, Output, Stdio};

use common::valve_sim;

/// Runs `valve_sim args` with a stdout pipe whose read end is closed before it starts, so its
/// first write fails with EPIPE (deterministic: no reader ever exists).
fn with_closed_stdout(args: &[&str], cwd: &Path) -> Output {
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    valve_sim()
        .args(args)
        .current_dir(cwd)
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .expect("run valve_sim")
}

/// `valve_sim simulate` of a 0.2 s step in `cwd`, to `run.csv` and `run.mcap`.
fn short_simulate(cwd: &Path) -> Command {
    let mut c = valve_sim();
    c.args([
        "simulate",
        "--input",
        "step:to=7.5,at=0.1",
        "--duration",
        "0.2",
        "--out",
        "run.csv",
        "--mcap",
        "run.mcap",
    ])
    .current_dir(cwd);
    c
}

fn assert_clean(args: &[&str], out: &Output) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
}

#[test]
fn closed_stdout_is_a_clean_exit_0_for_every_subcommand() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("run.mcap");
    let made = short_simulate(dir.path()).output().unwrap();
    assert!(made.status.success(), "{made:?}");
    let mcap = mcap.to_str().unwrap();
    for args in [
        &["analyze"][..],
        &["analyze", "--format", "json"],
        &[
            "simulate",
            "--input",
            "step:to=7.5,at=0.1",
            "--no-record",
            "--duration",
            "2",
            "--out",
            "-",
        ],
        &["replay", mcap],
        &["replay", "--info", mcap],
        &["--help"],
        &["help"],
        &["--version"],
        &["run", "--help"],
        &["analyze", "--help"],
    ] {
        assert_clean(args, &with_closed_stdout(args, dir.path()));
    }
}

#[test]
fn simulate_with_a_closed_stdout_still_finishes_its_recording() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "simulate",
        "--input",
        "step:to=7.5,at=0.1",
        "--duration",
        "1",
        "--out",
        "-",
        "--mcap",
        "closed.mcap",
    ];
    assert_clean(&args, &with_closed_stdout(&args, dir.path()));
    let r = valve_sim()
        .args(["replay", "closed.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success() && stdout.contains("1000 steps"), "{r:?}");
}

#[test]
fn a_closed_stderr_does_not_turn_simulate_s_report_into_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    let out = short_simulate(dir.path())
        .stderr(writer)
        .output()
        .expect("run valve_sim");
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let r = valve_sim()
        .args(["replay", "run.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(r.status.success(), "{r:?}");
}

#[test]
fn mistyped_subcommand_is_named_with_the_list_of_subcommands() {
    let out = valve_sim().arg("frobnicate").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("unknown subcommand `frobnicate`"),
        "{stderr}"
    );
    for name in ["run", "simulate", "replay", "analyze", "plot"] {
        assert!(stderr.contains(name), "{name}: {stderr}");
    }
    assert!(!stderr.contains("valve_sim run takes only"), "{stderr}");
    // An unknown option still goes to `run`, which names it.
    let out = valve_sim().arg("--frobnicate").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("unknown argument `--frobnicate`"),
        "{stderr}"
    );
}
