//! `simulate --terminal FILE.yaml` with `trajectory: FILE.yaml`: the muscle-pair elbow in
//! position mode follows the trajectory's samples headless; a trajectory the bank cannot run
//! exits 2 naming the field. Its recording: tests/record_simulate_loops.rs.

mod common;

use std::path::Path;

use common::{run, stderr};

/// The elbow terminal (both valves in position mode) with `trajectory` as its trajectory file.
fn elbow(dir: &Path, trajectory: &str) -> String {
    std::fs::write(dir.join("move.yaml"), trajectory).unwrap();
    let file = dir.join("arm.yaml");
    std::fs::write(
        &file,
        "valves:\n\
         - {name: flexor, params: {substeps: 10, chambers: 1, control: position}}\n\
         - {name: extensor, params: {substeps: 10, chambers: 1, control: position}}\n\
         joints:\n\
         - {name: elbow, actuator: muscle_pair, valves: [flexor, extensor]}\n\
         trajectory: move.yaml\n",
    )
    .unwrap();
    file.display().to_string()
}

/// The elbow's position (rad) at each tick of the CSV of `dir`.
fn positions(dir: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("run.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = header
        .iter()
        .position(|h| *h == "joint_position_rad")
        .unwrap();
    lines
        .step_by(2)
        .map(|l| l.split(',').nth(at).unwrap().parse().unwrap())
        .collect()
}

fn simulate(dir: &Path, file: &str, duration: &str) -> std::process::Output {
    let csv = dir.join("run.csv");
    let args = [
        "simulate",
        "--terminal",
        file,
        "--duration",
        duration,
        "--out",
        csv.to_str().unwrap(),
        "--no-record",
    ];
    run(&args)
}

#[test]
fn the_elbow_follows_a_trajectory_file_headless() {
    let dir = tempfile::tempdir().unwrap();
    let file = elbow(
        dir.path(),
        "joint_names: [elbow]\n\
         points:\n\
         - {positions: [0.2], time_from_start: 0.5}\n\
         - {positions: [0.3], velocities: [0.0], accelerations: [0.0], time_from_start: 1.0}\n",
    );
    let o = simulate(dir.path(), &file, "2.0");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let x = positions(dir.path());
    assert_eq!(x.len(), 2000);
    // Moving up through the first point, and at the last one once the trajectory holds it.
    assert!(x[250] > 0.02 && x[250] < 0.2, "{}", x[250]);
    assert!((x[1999] - 0.3).abs() < 0.03, "{}", x[1999]);
}

#[test]
fn a_trajectory_outside_the_joint_or_for_an_unknown_joint_exits_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = elbow(
        dir.path(),
        "joint_names: [elbow]\npoints:\n- {positions: [9.0], time_from_start: 1.0}\n",
    );
    let o = simulate(dir.path(), &file, "0.1");
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("move.yaml") && e.contains("points[0].positions[0] = 9") && e.contains("range"),
        "{e}"
    );
    let file = elbow(
        dir.path(),
        "joint_names: [knee]\npoints:\n- {positions: [0.1], time_from_start: 1.0}\n",
    );
    let e = stderr(&simulate(dir.path(), &file, "0.1"));
    assert!(e.contains("`knee` is not a joint"), "{e}");
}
