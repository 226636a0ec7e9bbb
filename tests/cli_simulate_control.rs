//! `valve_sim simulate` with the control modes: a joint in `position` control follows its
//! target profile, a valve in `pressure` control holds its chamber at its setpoint profile
//! (the example files of docs/examples/ and one valve by `--set control=...`); the CSV carries
//! the setpoints next to what they set; inputs in the wrong unit or mode exit 2 naming them.

mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use valve_sim::cli::simulate::CSV_PRESSURE_SETPOINT;

use common::{run, stderr};

/// A CSV of `simulate`: its header and each row's fields by column name.
struct Csv {
    header: Vec<String>,
    rows: Vec<HashMap<String, String>>,
}

impl Csv {
    fn read(path: &Path) -> Self {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|l| {
                let fields = l.split(',').map(String::from);
                header.iter().cloned().zip(fields).collect()
            })
            .collect();
        Csv { header, rows }
    }

    /// Column `name` of the rows of valve `valve` (all rows for `None`), as numbers.
    fn column(&self, valve: Option<&str>, name: &str) -> Vec<f64> {
        (self.rows.iter())
            .filter(|r| valve.is_none_or(|v| r["valve"] == v))
            .map(|r| {
                r[name]
                    .parse()
                    .unwrap_or_else(|_| panic!("{name} = `{}`", r[name]))
            })
            .collect()
    }

    fn position(&self, name: &str) -> usize {
        (self.header.iter().position(|h| h == name)).unwrap_or_else(|| panic!("no {name}"))
    }
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("docs/examples")
        .join(name)
}

/// `simulate ARGS --duration D --out CSV --no-record`, which must succeed: its CSV.
fn simulate(args: &[&str], duration: &str) -> Csv {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let files = [
        "--duration",
        duration,
        "--out",
        csv.to_str().unwrap(),
        "--no-record",
    ];
    let o = run(&[&["simulate"][..], args, &files].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    Csv::read(&csv)
}

fn terminal(file: &str, duration: &str) -> Csv {
    let path = example(file);
    simulate(&["--terminal", path.to_str().unwrap()], duration)
}

/// The mean of `xs[from..to]` (ticks).
fn mean(xs: &[f64], from: usize, to: usize) -> f64 {
    xs[from..to].iter().sum::<f64>() / (to - from) as f64
}

#[test]
fn the_elbow_in_position_control_reaches_its_half_radian_target() {
    let csv = terminal("elbow_position.yaml", "1.5");
    // The target stands next to the position, the pressure loops' setpoints after the valve's.
    let at = csv.position("joint_position_rad");
    assert_eq!(csv.header[at + 1], "joint_target_rad");
    assert!(csv.header.iter().any(|h| h == CSV_PRESSURE_SETPOINT));
    let target = csv.column(Some("flexor"), "joint_target_rad");
    let position = csv.column(Some("flexor"), "joint_position_rad");
    assert_eq!(position.len(), 1500);
    // step:to=0.5,at=0.1 from the rest position 0: in force from tick 100's step (row 101)
    assert_eq!((target[99], target[100], target[1499]), (0.0, 0.5, 0.5));
    assert!(position[99].abs() < 1e-6, "{}", position[99]);
    let end = position[1499];
    assert!(
        (end - 0.5).abs() < 0.01,
        "the elbow at {end} rad, target 0.5"
    );
    // The servo moves the two muscles' pressures apart, through their pressure loops.
    let flexor = csv.column(Some("flexor"), CSV_PRESSURE_SETPOINT)[1499];
    let extensor = csv.column(Some("extensor"), CSV_PRESSURE_SETPOINT)[1499];
    assert!(flexor > extensor + 1e5, "{flexor} Pa, {extensor} Pa");
}

#[test]
fn the_cylinder_in_position_control_moves_from_10_to_90_mm() {
    let csv = terminal("cylinder_position.yaml", "1.5");
    let at = csv.position("joint_position_m");
    assert_eq!(csv.header[at + 1], "joint_target_m");
    // A cylinder's servo sets its valve's voltage directly: no pressure setpoint column.
    assert!(!csv.header.iter().any(|h| h == CSV_PRESSURE_SETPOINT));
    let target = csv.column(None, "joint_target_m");
    let position = csv.column(None, "joint_position_m");
    assert_eq!((target[0], target[499], target[500]), (0.01, 0.01, 0.09));
    // Settled within 0.5 mm of each target, 0.3 s after it is given.
    let off = |from: usize, to: usize, want: f64| {
        (position[from..to].iter()).fold(0.0_f64, |m, y| m.max((y - want).abs()))
    };
    assert!(
        off(300, 500, 0.01) < 0.5e-3,
        "{} m off 10 mm",
        off(300, 500, 0.01)
    );
    assert!(
        off(800, 1500, 0.09) < 0.5e-3,
        "{} m off 90 mm",
        off(800, 1500, 0.09)
    );
}

#[test]
fn a_valve_in_pressure_control_holds_its_closed_chamber_at_2_then_5_bar() {
    let csv = terminal("pressure_chamber.yaml", "1");
    let setpoint = csv.column(None, CSV_PRESSURE_SETPOINT);
    let pressure = csv.column(None, "pressure_a_pa");
    // step:from=2e5,to=5e5,at=0.4 (Pa absolute)
    assert_eq!((setpoint[0], setpoint[399], setpoint[400]), (2e5, 2e5, 5e5));
    for (tick, want) in [(399, 2e5), (999, 5e5)] {
        let p = pressure[tick];
        assert!(
            (p - want).abs() < 0.01 * want,
            "tick {tick}: {p} Pa, setpoint {want}"
        );
    }
}

#[test]
fn one_valve_takes_its_input_in_the_unit_of_its_control() {
    // --set control=pressure: the input is chamber A's pressure, Pa absolute.
    let args = "--set control=pressure --set volume_a=50e-6 --input step:to=3e5";
    let csv = simulate(&args.split(' ').collect::<Vec<_>>(), "0.5");
    assert_eq!(csv.header.last().unwrap(), CSV_PRESSURE_SETPOINT);
    let p = *csv.column(None, "pressure_a_pa").last().unwrap();
    assert!((p - 3e5).abs() < 3e3, "{p} Pa");
    // --actuator cylinder --set control=position: the input is the piston's target, m.
    let args = "--actuator cylinder --set chambers=2 --set substeps=10 --set control=position \
                --input step:to=0.05";
    let csv = simulate(&args.split_whitespace().collect::<Vec<_>>(), "1");
    let position = csv.column(None, "joint_position_m");
    assert_eq!(*csv.column(None, "joint_target_m").last().unwrap(), 0.05);
    let y = mean(&position, 500, 1000);
    assert!((y - 0.05).abs() < 0.01, "{y} m");
}

#[test]
fn inputs_in_another_unit_or_mode_exit_2_naming_the_field_the_value_and_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("t.yaml");
    let out = dir.path().join("run.csv");
    let out = out.to_str().unwrap();
    let pair = "{name: elbow, actuator: muscle_pair, valves: [flexor, extensor]";
    let valves = "valves:\n- {name: flexor, params: {substeps: 10}}\n\
                  - {name: extensor, params: {substeps: 10}}\n";
    let cases: [(String, &[&str]); 4] = [
        (
            // volts to a pressure-mode valve: a profile in Pa now, below the exhaust pressure
            "valves:\n- {name: a, params: {control: pressure}, input: 'step:to=7.5'}\n".into(),
            &["`valves[0].input`", "7.5", "101325 to 701325 Pa", "absolute"],
        ),
        (
            format!("{valves}joints:\n- {pair}, control: position, input: 'step:to=3'}}\n"),
            &["`joints[0].input`", "spans 0 to 3 rad", "within its stops"],
        ),
        (
            format!("valves:\n- {{name: flexor, input: 'step:to=7'}}\n- {{name: extensor, input: 'step:to=3'}}\njoints:\n- {pair}, input: 'step:to=0.5'}}\n"),
            &["`joints[0].input` = `step:to=0.5`", "control: position"],
        ),
        (
            format!("{valves}joints:\n- {pair}, control: on, input: 'step:to=0.5'}}\n"),
            &["`joints[0].control` = `on`", "valves, position"],
        ),
    ];
    for (text, needles) in cases {
        std::fs::write(&file, &text).unwrap();
        let o = run(&[
            "simulate",
            "--terminal",
            file.to_str().unwrap(),
            "--duration",
            "0.1",
        ]
        .into_iter()
        .chain(["--out", out, "--no-record"])
        .collect::<Vec<_>>());
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        for n in needles {
            assert!(err.contains(n), "{text}: `{n}` not in {err}");
        }
        assert!(!Path::new(out).exists(), "{text}: a CSV was left");
    }
    // One valve: position control needs a joint with a servo; a recording needs voltage.
    let records = dir.path().join("recordings");
    let records = records.to_str().unwrap();
    let base = [
        "simulate",
        "--duration",
        "0.1",
        "--out",
        out,
        "--record-dir",
        records,
    ];
    for (args, needles) in [
        (
            &["--set", "control=position", "--input", "step:to=0"][..],
            &["--set control=position", "drives no joint"][..],
        ),
        (
            &[
                "--actuator",
                "muscle",
                "--set",
                "control=position",
                "--input",
                "step:to=0",
            ][..],
            &["--set control=position", "single muscle"][..],
        ),
        (
            &["--set", "control=pressure", "--input", "step:to=2e5"][..],
            &["`control` = `pressure`", "--no-record"][..],
        ),
    ] {
        let o = run(&[&base[..], args].concat());
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: `{n}` not in {err}");
        }
    }
}
