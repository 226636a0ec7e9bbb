//! SIGINT (Ctrl-C) and SIGTERM during a long `simulate` run: the run stops at a whole tick, its
//! recording is finalized and replays (the run so far), its CSV ends at a whole row, and the
//! exit code is the shell's for the signal (130, 143), not a truncated file.

mod common;

use std::path::Path;
use std::process::{Child, ExitStatus, Stdio};
use std::time::Duration;

use common::{valve_sim, wait_for};

/// What the signal tests wait for at most (a loaded machine included).
const LIMIT: Duration = Duration::from_secs(60);

/// `valve_sim simulate` of a 7 Hz sine for 3000 s (far longer than the test) in `dir`, with
/// `extra` arguments.
fn long_simulate(dir: &Path, extra: &[&str]) -> Child {
    valve_sim()
        .args([
            "simulate",
            "--input",
            "sine:amplitude=4,freq=7",
            "--duration",
            "3000",
            "--out",
            "long.csv",
            "--mcap",
            "long.mcap",
        ])
        .args(extra)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start valve_sim simulate")
}

/// The size of `path` once it is larger than `than` bytes.
fn grown(path: &Path, than: u64) -> u64 {
    wait_for(
        &format!("{} larger than {than} bytes", path.display()),
        LIMIT,
        || {
            std::fs::metadata(path)
                .ok()
                .map(|m| m.len())
                .filter(|&n| n > than)
        },
    )
}

/// Sends `signal` to `child` and waits for it to exit.
fn signal_and_wait(child: &mut Child, signal: libc::c_int) -> ExitStatus {
    let pid = libc::pid_t::try_from(child.id()).expect("a pid");
    // SAFETY: kill(2) on a child that has not been reaped yet (its pid is still ours).
    assert_eq!(unsafe { libc::kill(pid, signal) }, 0, "kill");
    wait_for("simulate to exit after the signal", LIMIT, || {
        child.try_wait().expect("wait for simulate")
    })
}

/// A long run of `valves` valves (1: no `--valves`) stopped by `signal` (`name`) exits with
/// `code`, and what it wrote is whole.
fn stopped_by(signal: libc::c_int, name: &str, code: i32, valves: usize) {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("long.mcap");
    let n = valves.to_string();
    let extra: &[&str] = match valves {
        1 => &[],
        _ => &["--valves", &n],
    };
    let mut child = long_simulate(dir.path(), extra);
    // Running and recording: rows past the CSV's header line, and the recording growing.
    grown(&dir.path().join("long.csv"), 1024);
    let size = grown(&mcap, 0);
    grown(&mcap, size);
    let status = signal_and_wait(&mut child, signal);
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(status.code(), Some(code), "{name}: {status:?}\n{stderr}");
    assert!(
        stderr.contains(&format!("{name}: stopped after")),
        "{stderr}"
    );

    let r = valve_sim()
        .args(["replay", "long.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let replayed = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success() && replayed.starts_with("replay: identical"),
        "{name}: replay of the stopped run: {r:?}"
    );
    let steps: usize = replayed
        .split(" steps re-simulated")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no step count in {replayed}"));
    assert!(steps > 0, "{name} came before the first tick");
    // The CSV ends at a whole row, one per recorded tick (and valve).
    let csv = std::fs::read_to_string(dir.path().join("long.csv")).unwrap();
    assert!(csv.ends_with('\n'), "the CSV ends mid-row");
    assert_eq!(
        csv.lines().count(),
        1 + steps * valves,
        "CSV rows (after the header) and recorded ticks"
    );
}

#[test]
fn sigint_on_simulate_finalizes_the_recording_and_exits_130() {
    stopped_by(libc::SIGINT, "SIGINT", 130, 1);
}

#[test]
fn sigterm_on_a_terminal_s_simulate_finalizes_the_recording_and_exits_143() {
    stopped_by(libc::SIGTERM, "SIGTERM", 143, 2);
}
