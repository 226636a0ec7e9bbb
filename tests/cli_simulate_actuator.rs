//! `valve_sim simulate --actuator`: the valve moving a cylinder or a muscle headless. The CSV's
//! joint columns are the node's model stepped alone, bit for bit; the pressures' force balance
//! holds on every row; the recording replays; bad input exits 2 naming the field.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use valve_sim::cli::simulate::{joint_columns as columns_of, CSV_HEADER};
use valve_sim::model::actuator::cylinder::Cylinder;
use valve_sim::model::actuator::muscle::MuscleLoad;
use valve_sim::model::{Actuated, Actuator, Motion, ParamValue, ValveParams, DEFAULT_PRESET};

use common::{run, stderr};

/// The CSV's header and rows (every field as f64, exact: the text is the shortest round trip;
/// a terminal's valve names and empty fields read as NaN).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|f| f.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

/// `simulate` with `args` (split at spaces) for `duration`, recorded: the CSV's header and
/// rows, and the recording's path (in `dir`).
fn simulate_recorded(
    dir: &Path,
    args: &str,
    duration: &str,
) -> (Vec<String>, Vec<Vec<f64>>, String) {
    let (csv, mcap) = (dir.join("run.csv"), dir.join("run.mcap"));
    let (csv_arg, mcap_arg) = (csv.to_str().unwrap(), mcap.to_str().unwrap());
    let files = ["--duration", duration, "--out", csv_arg, "--mcap", mcap_arg];
    let args: Vec<&str> = args.split(' ').collect();
    let o = run(&[&["simulate"][..], &args, &files].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (header, rows) = read_csv(&csv);
    (header, rows, mcap_arg.to_string())
}

/// `valve_sim replay` of `mcap`: identical, `steps` steps re-simulated; then what
/// `replay --info` prints of it.
fn replays_identically(mcap: &str, steps: u64) -> String {
    let o = run(&["replay", mcap]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{out}{}", stderr(&o));
    let expected = format!("{steps} steps");
    assert!(
        out.contains("identical") && out.contains(&expected),
        "{out}"
    );
    let o = run(&["replay", "--info", mcap]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap()
}

/// The default valve with `chambers` and 10 substeps (what the actuators need at 1 kHz).
fn valve_params(chambers: i64) -> ValveParams {
    let mut p = ValveParams::preset(DEFAULT_PRESET).unwrap();
    p.set("chambers", &ParamValue::I64(chambers)).unwrap();
    p.set("substeps", &ParamValue::I64(10)).unwrap();
    p
}

/// `system` driven as `simulate` drives it with `step:to=8,at=0.01` (5 V from tick 0, 8 V
/// from tick 10): the joint's (position, velocity, effort) per tick.
fn reference(mut system: Actuated, ticks: usize) -> Vec<[f64; 3]> {
    (0..ticks)
        .map(|i| {
            match i {
                0 => system.command(0, 5.0),
                10 => system.command(0, 8.0),
                _ => None,
            };
            let j = system.step().joint.unwrap();
            [j.position, j.velocity, j.effort]
        })
        .collect()
}

/// The linear joint columns of `rows`, as the bits of (position, velocity, effort).
fn joint_columns(header: &[String], rows: &[Vec<f64>]) -> Vec<[u64; 3]> {
    let at = columns_of(Motion::Linear).map(|name| col(header, name));
    rows.iter().map(|r| at.map(|c| r[c].to_bits())).collect()
}

fn bits(states: &[[f64; 3]]) -> Vec<[u64; 3]> {
    states.iter().map(|s| s.map(f64::to_bits)).collect()
}

#[test]
fn a_cylinder_run_writes_the_joint_balances_its_forces_and_replays_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let args = "--actuator cylinder --set chambers=2 --set substeps=10 --set load_force=100 \
                --input step:to=8,at=0.01";
    let (header, rows, mcap) = simulate_recorded(dir.path(), args, "0.4");
    let mut expected: Vec<&str> = CSV_HEADER.to_vec();
    expected.extend(columns_of(Motion::Linear));
    assert_eq!(header, expected);
    assert_eq!(rows.len(), 400);

    // The node's model, stepped alone: the same bits.
    let cylinder = Cylinder {
        load_force: 100.0,
        ..Cylinder::dsnu_25()
    };
    let system = Actuated::new(&[valve_params(2)], Actuator::Cylinder(cylinder)).unwrap();
    assert_eq!(joint_columns(&header, &rows), bits(&reference(system, 400)));

    // Every row: the effort is the pressures' net force on the piston, from the CSV's own
    // pressures and the DSNU-25's areas (bore 25 mm, rod 10 mm), ambient on the rod's face.
    let (pa, pb, eff) = (
        col(&header, "pressure_a_pa"),
        col(&header, "pressure_b_pa"),
        col(&header, "joint_effort_n"),
    );
    let (bore, rod) = (0.025_f64, 0.010_f64);
    let (area_a, area_rod) = (PI / 4.0 * bore * bore, PI / 4.0 * rod * rod);
    for r in &rows {
        let force = r[pa] * area_a - r[pb] * (area_a - area_rod) - 101_325.0 * area_rod;
        assert!(
            (r[eff] - force).abs() <= 1e-9 * force.abs().max(1.0),
            "{r:?}"
        );
    }
    // It extends onto its stop at the 100 mm stroke and, at 6 bar against 100 N, stays there.
    // The stops are stiff contacts: the load presses the piston 17 um into the one at 0, the
    // impact at full speed 0.24 mm into the one at the stroke.
    let y = col(&header, "joint_position_m");
    assert!(rows[0][y].abs() < 1e-4, "{}", rows[0][y]);
    assert!(rows.iter().all(|r| (-1e-4..=0.1 + 1e-3).contains(&r[y])));
    let last = rows.last().unwrap();
    assert!((last[y] - 0.1).abs() < 1e-4, "{}", last[y]);
    assert!((last[eff] - 294.5).abs() < 0.5, "{}", last[eff]);

    let out = replays_identically(&mcap, 400);
    for needle in [
        "/joint_states",
        "sensor_msgs/msg/JointState",
        "load_force = 100.0",
    ] {
        assert!(out.contains(needle), "{needle}: {out}");
    }
}

#[test]
fn a_muscle_of_another_size_lifts_its_load_and_replays_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let args = "--actuator muscle --joint lift --set load_force=800 --set muscle_preset=dmsp_40 \
                --set substeps=10 --input step:to=8,at=0.01";
    let (header, rows, mcap) = simulate_recorded(dir.path(), args, "2.5");
    // The preset was applied before the load (the order on the command line does not matter).
    let muscle = MuscleLoad {
        load_force: 800.0,
        ..MuscleLoad::dmsp(40).unwrap()
    };
    let system = Actuated::new(&[valve_params(1)], Actuator::Muscle(muscle)).unwrap();
    assert_eq!(
        joint_columns(&header, &rows),
        bits(&reference(system, 2500))
    );
    // Filled, it has contracted off both stops and, its oscillation damped out (5 kg on
    // 50 N s/m), comes to rest where its tension carries the load.
    let last = rows.last().unwrap();
    let [z, v, f] = columns_of(Motion::Linear).map(|name| last[col(&header, name)]);
    assert!(z > 0.01 && z < 0.25 * muscle.muscle.length - 1e-3, "{z}");
    assert!(v.abs() < 1e-4, "{v}");
    assert!((f - 800.0).abs() < 1.0, "{f}");

    let out = replays_identically(&mcap, 2500);
    assert!(out.contains("  lift  muscle dmsp_40 on the valve"), "{out}");
}

#[test]
fn bad_actuator_input_exits_2_naming_the_field() {
    let base = [
        "simulate",
        "--no-record",
        "--input",
        "step:to=8",
        "--duration",
        "0.1",
        "--out",
        "/dev/null",
    ];
    for (args, needles) in [
        (
            &["--actuator", "cylinder"][..],
            &["--actuator cylinder", "`chambers` = 2"][..],
        ),
        (
            &["--actuator", "cylinder", "--set", "chambers=2"],
            &["--actuator cylinder", "substeps >= 9"],
        ),
        (
            &[
                "--actuator",
                "cylinder",
                "--set",
                "chambers=2",
                "--set",
                "substeps=10",
                "--set",
                "rod_diameter=5",
            ],
            &["actuator parameter `rod_diameter` = 5", "allowed ["],
        ),
        (
            &["--actuator", "cylinder", "--set", "bore=wide"],
            &["`bore=wide`", "takes a number"],
        ),
        (
            &["--actuator", "muscle", "--set", "muscle_preset=dmsp_30"],
            &["`dmsp_30`", "dmsp_10, dmsp_20, dmsp_40"],
        ),
        (
            &["--actuator", "cylinder", "--set", "muscle_preset=dmsp_10"],
            &["unknown parameter `muscle_preset`"],
        ),
        (
            &["--actuator", "muscle", "--joint", "9a"],
            &["--joint `9a`"],
        ),
        (
            &["--actuator", "valve"],
            &["--actuator", "cylinder, muscle"],
        ),
        (&["--joint", "lift"], &["--actuator"]),
    ] {
        let o = run(&[&base[..], args].concat());
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: `{n}` not in {err}");
        }
    }
}

#[test]
fn a_terminal_with_a_muscle_pair_steps_it_as_the_node_does_and_replays_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("arm.yaml");
    // The pair's valves stand in the bank after a spare valve, the extensor before the flexor.
    std::fs::write(
        &file,
        "valves:\n\
         - {name: spare, input: 'step:to=7,at=0.01'}\n\
         - {name: extensor, input: 'step:to=2,at=0.01', params: {substeps: 10}}\n\
         - {name: flexor, input: 'step:to=8,at=0.01', params: {substeps: 10}}\n\
         joints:\n\
         - {name: elbow, actuator: muscle_pair, valves: [flexor, extensor]}\n",
    )
    .unwrap();
    let args = format!("--terminal {}", file.display());
    let (header, rows, mcap) = simulate_recorded(dir.path(), &args, "0.5");
    assert_eq!(header[0], "valve");
    // A revolute joint: its columns in rad, rad/s and N m, and no linear ones.
    assert_eq!(&header[header.len() - 3..], columns_of(Motion::Revolute));
    assert!(
        !header.iter().any(|h| h == "joint_position_m"),
        "{header:?}"
    );
    assert_eq!(rows.len(), 3 * 500);
    // The spare valve's rows have empty joint fields (read as NaN here); the pair's two valves
    // carry the joint, the node's model stepped alone.
    let text = std::fs::read_to_string(dir.path().join("run.csv")).unwrap();
    let spare: Vec<&str> = text.lines().skip(1).step_by(3).collect();
    assert!(spare
        .iter()
        .all(|l| l.starts_with("spare,") && l.ends_with(",,,")));
    let pair = valve_sim::model::actuator::joint::MusclePair::dmsp_20();
    let params = [valve_params(1), valve_params(1)];
    let mut system = Actuated::new(&params, Actuator::MusclePair(pair)).unwrap();
    let at = columns_of(Motion::Revolute).map(|name| col(&header, name));
    for (i, tick) in rows.chunks(3).enumerate() {
        // The profiles' commands: 5 V at tick 0, the steps at tick 10 (flexor, extensor).
        let setpoints = match i {
            0 => Some((5.0, 5.0)),
            10 => Some((8.0, 2.0)),
            _ => None,
        };
        if let Some((flexor, extensor)) = setpoints {
            system.command(0, flexor);
            system.command(1, extensor);
        }
        let j = system.step().joint.unwrap();
        let expected = [j.position, j.velocity, j.effort].map(f64::to_bits);
        for valve in [1, 2] {
            assert_eq!(at.map(|c| tick[valve][c].to_bits()), expected, "tick {i}");
        }
    }
    // Flexor filled, extensor vented: the joint turns positive.
    let last = &rows[rows.len() - 1];
    assert!(last[at[0]] > 0.05, "{}", last[at[0]]);

    let out = replays_identically(&mcap, 500);
    assert!(
        out.contains("elbow  muscle_pair on flexor, extensor"),
        "{out}"
    );
}

#[test]
fn a_terminal_with_a_cylinder_and_a_muscle_pair_writes_m_and_rad_in_their_own_columns() {
    // Both kinds of joint in one terminal: each row fills its joint's unit group and leaves
    // the other empty (one `joint_position_m` column once held metres and radians).
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("mixed.yaml");
    std::fs::write(
        &file,
        "valves:\n\
         - {name: lift, input: 'step:to=8,at=0.01', params: {chambers: 2, substeps: 10}}\n\
         - {name: flexor, input: 'step:to=8,at=0.01', params: {chambers: 1, substeps: 10}}\n\
         - {name: extensor, input: 'step:to=2,at=0.01', params: {chambers: 1, substeps: 10}}\n\
         joints:\n\
         - {name: z, actuator: cylinder, valves: [lift]}\n\
         - {name: elbow, actuator: muscle_pair, valves: [flexor, extensor]}\n",
    )
    .unwrap();
    let args = format!("--terminal {}", file.display());
    let (header, rows, mcap) = simulate_recorded(dir.path(), &args, "0.2");
    let linear = columns_of(Motion::Linear);
    let revolute = columns_of(Motion::Revolute);
    let tail: Vec<&str> = header[header.len() - 6..]
        .iter()
        .map(String::as_str)
        .collect();
    assert_eq!(tail, [&linear[..], &revolute[..]].concat());
    let (m, rad) = (
        linear.map(|c| col(&header, c)),
        revolute.map(|c| col(&header, c)),
    );
    for tick in rows.chunks(3) {
        let (lift, pair) = (&tick[0], &tick[1..]);
        assert!(m.iter().all(|&c| lift[c].is_finite()) && rad.iter().all(|&c| lift[c].is_nan()));
        for r in pair {
            assert!(rad.iter().all(|&c| r[c].is_finite()) && m.iter().all(|&c| r[c].is_nan()));
        }
    }
    let last = &rows[rows.len() - 3..];
    assert!(
        last[0][m[0]] > 0.0 && last[0][m[0]] <= 0.101,
        "piston at {} m",
        last[0][m[0]]
    );
    assert!(
        last[1][rad[0]] > 0.0 && last[1][rad[0]] < 2.5,
        "elbow at {} rad",
        last[1][rad[0]]
    );
    let out = replays_identically(&mcap, 200);
    for needle in [
        "z  cylinder on lift (position m, velocity m/s, effort N)",
        "elbow  muscle_pair on flexor, extensor (position rad, velocity rad/s, effort N m)",
    ] {
        assert!(out.contains(needle), "{needle}: {out}");
    }
}

/// The docs once said a muscle needs 9-10 substeps while 4 were accepted. What holds: only the
/// cylinder (its chambers small at its end stops) needs 9 at 1 kHz with the default valve; a
/// muscle runs on the presets' 4, within 5 um (a pair: 3e-5 rad) of a 40-substep run after a
/// step.
#[test]
fn a_muscle_runs_on_the_presets_4_substeps_and_only_the_cylinder_needs_9() {
    let with_substeps = |chambers: i64, substeps: i64| {
        let mut p = ValveParams::preset(DEFAULT_PRESET).unwrap();
        p.set("chambers", &ParamValue::I64(chambers)).unwrap();
        p.set("substeps", &ParamValue::I64(substeps)).unwrap();
        p
    };
    assert_eq!(ValveParams::preset(DEFAULT_PRESET).unwrap().substeps, 4);
    let muscle = |substeps| {
        let system = Actuated::new(
            &[with_substeps(1, substeps)],
            Actuator::Muscle(MuscleLoad::dmsp_20()),
        )
        .unwrap();
        reference(system, 1000)
    };
    let (coarse, fine) = (muscle(4), muscle(40));
    let worst = (coarse.iter().zip(&fine))
        .map(|(a, b)| (a[0] - b[0]).abs())
        .fold(0.0, f64::max);
    assert!(worst < 5e-6, "{worst} m");
    assert!(
        fine.last().unwrap()[0] > 0.02,
        "it contracted: {:?}",
        fine.last()
    );
    // A muscle pair, flexor to 8 V and extensor to 2 V: within 3e-5 rad.
    let pair = |substeps| {
        let params = [with_substeps(1, substeps), with_substeps(1, substeps)];
        let pair = valve_sim::model::actuator::joint::MusclePair::dmsp_20();
        let mut system = Actuated::new(&params, Actuator::MusclePair(pair)).unwrap();
        (0..1000)
            .map(|i| {
                if i == 10 {
                    system.command(0, 8.0);
                    system.command(1, 2.0);
                }
                system.step().joint.unwrap().position
            })
            .collect::<Vec<f64>>()
    };
    let (coarse, fine) = (pair(4), pair(40));
    let worst = (coarse.iter().zip(&fine))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 3e-5 && fine[999] > 0.5,
        "{worst} rad, at {} rad",
        fine[999]
    );
    let cylinder = |substeps| {
        Actuated::new(
            &[with_substeps(2, substeps)],
            Actuator::Cylinder(Cylinder::dsnu_25()),
        )
    };
    let e = cylinder(8).unwrap_err().to_string();
    assert!(e.contains("use substeps >= 9"), "{e}");
    assert!(cylinder(9).is_ok());
}
