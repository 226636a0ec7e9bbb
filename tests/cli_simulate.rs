//! `valve_sim simulate`: CSV shape and exactness, command events seen by sinks, exit codes and
//! messages of bad input, and the default substeps' accuracy against a 10x finer step.

mod common;

use std::io;

use valve_sim::cli::profile::Profile;
use valve_sim::cli::simulate::{run_ticks, CsvSink, ProfileCommand, TickSink, CSV_HEADER};
use valve_sim::model::{CommandOutcome, FlowModel, Output, ParamValue, Valve, ValveParams};

use valve_sim::model::DEFAULT_PRESET;

/// Runs `valve_sim simulate` without its default MCAP recording (tested with the recorder).
fn simulate(args: &[&str]) -> std::process::Output {
    common::run(&[&["simulate", "--no-record"][..], args].concat())
}

/// Records the stream as the sinks see it.
#[derive(Default)]
struct Record {
    commands: Vec<ProfileCommand>,
    outputs: Vec<Output>,
    finished: usize,
}

impl TickSink for Record {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        self.commands.extend(command);
        self.outputs.push(*out);
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        self.finished += 1;
        Ok(())
    }
}

fn valve(flow_model: FlowModel, substeps: Option<i64>) -> Valve {
    let mut p = ValveParams::preset(DEFAULT_PRESET).unwrap();
    p.set("flow_model", &ParamValue::Str(flow_model.to_string()))
        .unwrap();
    if let Some(n) = substeps {
        p.set("substeps", &ParamValue::I64(n)).unwrap();
    }
    Valve::new(p).unwrap()
}

#[test]
fn writes_one_row_per_tick_with_unit_header_and_finite_values() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.csv");
    let r = simulate(&[
        "--input",
        "sine:amplitude=4,freq=20",
        "--duration",
        "0.25",
        "--set",
        "rate_hz=2000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header, CSV_HEADER);
    for with_unit in [
        "time_s",
        "command_voltage_v",
        "spool_position_m",
        "spool_velocity_m_per_s",
        "mass_flow_kg_per_s",
        "volume_flow_m3_per_s",
        "pressure_a_pa",
        "control_force_n",
    ] {
        assert!(header.contains(&with_unit), "missing {with_unit}");
    }
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|f| f.parse::<f64>().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 500, "0.25 s at 2000 Hz");
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), header.len(), "row {i}");
        assert!(row.iter().all(|v| v.is_finite()), "row {i}: {row:?}");
        assert_eq!(row[0], (i + 1) as f64, "tick column");
        assert!(
            (row[1] - (i + 1) as f64 / 2000.0).abs() < 1e-12,
            "time column"
        );
    }
    // the setpoint column follows the sine sampled at each tick's start
    let sine = Profile::Sine {
        offset: 5.0,
        amplitude: 4.0,
        freq: 20.0,
        phase: 0.0,
    };
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row[2], sine.voltage_at(i as f64 / 2000.0), "row {i}");
    }
}

#[test]
fn csv_holds_every_output_field_exactly() {
    let mut v = valve(FlowModel::Simple, None);
    let profile: Profile = "ramp:from=0,to=12,end=0.05".parse().unwrap();
    let mut rec = Record::default();
    run_ticks(&mut v, &profile, 60, &mut rec).unwrap();

    let mut v = valve(FlowModel::Simple, None);
    let mut csv = CsvSink::new(Vec::new()).unwrap();
    run_ticks(&mut v, &profile, 60, &mut csv).unwrap();
    let text = String::from_utf8(csv.into_inner()).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 60);
    for (o, row) in rec.outputs.iter().zip(&rows) {
        let f = |i: usize| row[i].parse::<f64>().unwrap().to_bits();
        let u = |i: usize| row[i].parse::<u64>().unwrap();
        assert_eq!(u(0), o.tick);
        let floats = [
            o.time_s,
            o.command_voltage,
            o.applied_voltage,
            o.control_force,
            o.spool_position,
            o.spool_velocity,
            o.opening,
            o.edge_mass_flow[0],
            o.edge_mass_flow[1],
            o.edge_mass_flow[2],
            o.edge_mass_flow[3],
            o.mass_flow,
            o.volume_flow,
            o.standard_volume_flow,
            o.pressure_a,
            o.pressure_b,
            o.supply_pressure,
            o.exhaust_pressure,
        ];
        for (k, x) in floats.iter().enumerate() {
            assert_eq!(f(k + 1), x.to_bits(), "column {}", CSV_HEADER[k + 1]);
        }
        assert_eq!(u(19), o.flow_regime as u64);
        assert_eq!(f(20), o.gas_dynamic_force.to_bits());
        assert_eq!(u(21), o.clamped_commands);
        assert_eq!(u(22), o.rejected_commands);
    }
    // the ramp goes past 10 V: the model clamps and counts, and the CSV shows it
    assert!(rec.outputs.last().unwrap().clamped_commands > 0);
}

#[test]
fn sinks_see_command_events_when_the_setpoint_changes() {
    let mut v = valve(FlowModel::Simple, None);
    let profile: Profile = "step:from=5,to=11,at=0.01".parse().unwrap();
    let mut pair = (Record::default(), Some(Record::default()));
    run_ticks(&mut v, &profile, 30, &mut pair).unwrap();
    let (a, b) = (&pair.0, pair.1.as_ref().unwrap());
    assert_eq!(a.commands, b.commands);
    assert_eq!(a.outputs, b.outputs);
    assert_eq!((a.finished, b.finished), (1, 1));
    assert_eq!(a.outputs.len(), 30);
    // one event at the first tick (5 V), one at the step (11 V, clamped)
    assert_eq!(a.commands.len(), 2);
    assert_eq!(
        (
            a.commands[0].effective_tick,
            a.commands[0].time_s,
            a.commands[0].voltage
        ),
        (1, 0.0, 5.0)
    );
    assert_eq!(a.commands[0].outcome, CommandOutcome::Accepted);
    assert_eq!(
        (
            a.commands[1].effective_tick,
            a.commands[1].time_s,
            a.commands[1].voltage
        ),
        (11, 0.01, 11.0)
    );
    assert_eq!(a.commands[1].outcome, CommandOutcome::Clamped);
    // the command takes effect in the step right after it
    assert_eq!(a.outputs[10].tick, 11);
    assert_eq!(a.outputs[9].command_voltage, 5.0);
    assert_eq!(a.outputs[10].command_voltage, 11.0);
    assert_eq!(a.outputs[10].applied_voltage, 10.0);
    assert_eq!(a.outputs[29].clamped_commands, 1);
}

#[test]
fn csv_profile_drives_the_valve_with_zero_order_hold() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.csv");
    std::fs::write(&input, "t,voltage\n0.0025,8\n0.0055,2\n").unwrap();
    let out = dir.path().join("out.csv");
    let r = simulate(&[
        "--input",
        input.to_str().unwrap(),
        "--duration",
        "0.01",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let cmd: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    // ticks start at 0, 1, ... ms: 5 V until 2.5 ms, 8 V from the tick at 3 ms, 2 V from 6 ms
    assert_eq!(cmd, [5.0, 5.0, 5.0, 8.0, 8.0, 8.0, 2.0, 2.0, 2.0, 2.0]);
}

fn expect_exit_2(args: &[&str], needles: &[&str]) {
    let r = simulate(args);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{args:?}: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{args:?}: `{n}` not in: {stderr}");
    }
}

#[test]
fn bad_input_exits_2_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never.csv");
    let out = out.to_str().unwrap();
    let base = |input: &'static str| ["--input", input, "--duration", "0.1", "--out"];
    let with = |extra: &[&'static str], input: &'static str| -> Vec<String> {
        base(input)
            .iter()
            .copied()
            .chain([out])
            .chain(extra.iter().copied())
            .map(String::from)
            .collect()
    };
    let run = |extra: &[&'static str], input: &'static str, needles: &[&str]| {
        let args = with(extra, input);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        expect_exit_2(&args, needles);
    };
    run(&[], "step:to=abc", &["--input", "`to` = `abc`", "finite"]);
    run(&[], "sine:amplitude=1", &["missing required key `freq`"]);
    run(&[], "square:to=1", &["unknown profile"]);
    run(
        &["--set", "mu=99"],
        "step:to=6",
        &["--set `mu=99`", "mu", "99", "allowed"],
    );
    run(
        &["--set", "mu=soft"],
        "step:to=6",
        &["mu", "soft", "number"],
    );
    run(
        &["--set", "no_such_param=1"],
        "step:to=6",
        &["no_such_param"],
    );
    run(
        &["--set", "damping"],
        "step:to=6",
        &["--set `damping`", "NAME=VALUE"],
    );
    run(
        &["--preset", "nope"],
        "step:to=6",
        &["nope", DEFAULT_PRESET],
    );
    // clap rejects an unknown flow model with its allowed values
    run(
        &["--flow-model", "laminar"],
        "step:to=6",
        &["laminar", "iso6358"],
    );
    assert!(
        !std::path::Path::new(out).exists(),
        "nothing is written on bad input"
    );
    for d in ["0", "-1", "NaN", "inf", "0.0001"] {
        let r = simulate(&["--input", "step:to=6", "--duration", d, "--out", out]);
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "--duration {d}: {stderr}");
        assert!(stderr.contains("--duration"), "{stderr}");
    }
    let bad_csv = dir.path().join("bad.csv");
    std::fs::write(&bad_csv, "0,5\n0.1,6\n0.1,7\n").unwrap();
    let r = simulate(&[
        "--input",
        bad_csv.to_str().unwrap(),
        "--duration",
        "1",
        "--out",
        out,
    ]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("line 3") && stderr.contains("`t`"),
        "{stderr}"
    );
}

#[test]
fn unwritable_output_exits_2() {
    let r = simulate(&[
        "--input",
        "step:to=6",
        "--duration",
        "0.1",
        "--out",
        "/nonexistent-dir/x.csv",
    ]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("/nonexistent-dir/x.csv"), "{stderr}");
}

#[test]
fn a_write_failure_while_running_exits_1_naming_the_output() {
    let r = simulate(&[
        "--input",
        "step:to=6",
        "--duration",
        "1",
        "--out",
        "/dev/full",
    ]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("write failed") && stderr.contains("--out `/dev/full`"),
        "{stderr}"
    );
}

/// One output quantity.
type Quantity = fn(&Output) -> f64;

/// Largest deviation of `fine` from `coarse` over the run, relative to the range of `fine`.
fn relative_deviation(coarse: &[Output], fine: &[Output], f: Quantity) -> f64 {
    let (lo, hi) = fine
        .iter()
        .map(f)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        });
    let dev = coarse
        .iter()
        .zip(fine)
        .map(|(c, x)| (f(c) - f(x)).abs())
        .fold(0.0, f64::max);
    dev / (hi - lo)
}

#[test]
fn default_substeps_are_within_0_1_percent_of_a_10x_finer_step() {
    let default = ValveParams::preset(DEFAULT_PRESET).unwrap().substeps;
    // a step open, then to the other side, then back to centre: fills and vents the chamber
    let profile = Profile::Table(vec![(0.005, 8.0), (0.06, 1.5), (0.12, 5.0)]);
    for model in [FlowModel::Simple, FlowModel::Series, FlowModel::Iso6358] {
        let run = |substeps| {
            let mut rec = Record::default();
            run_ticks(&mut valve(model, Some(substeps)), &profile, 150, &mut rec).unwrap();
            rec.outputs
        };
        let (coarse, fine) = (run(default), run(default * 10));
        let quantities: [(&str, Quantity); 3] = [
            ("spool_position", |o| o.spool_position),
            ("mass_flow", |o| o.mass_flow),
            ("pressure_a", |o| o.pressure_a),
        ];
        for (name, f) in quantities {
            let d = relative_deviation(&coarse, &fine, f);
            eprintln!("{}: {name} deviates {:.2e} of its range", model, d);
            assert!(
                d < 1e-3,
                "{}: {name} deviates {:.3} % of its range with {default} substeps",
                model,
                d * 100.0
            );
        }
    }
}

/// The `--input` help once ended mid-sentence ("With `--valves`, every valve's").
#[test]
fn simulate_help_says_every_valve_follows_the_input_profile() {
    let o = common::run(&["simulate", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(
        help.contains("With `--valves`, every valve follows this profile"),
        "{help}"
    );
}
