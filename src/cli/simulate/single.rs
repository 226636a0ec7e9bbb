//! `valve_sim simulate` of one valve, headless: on its fixed chambers, or with
//! `--actuator cylinder|muscle` driving an actuator.
//!
//! The valve, and the mechanism it drives, are stepped by a [`Bank`] of one valve, as the node
//! steps them: with an actuator, valve and mechanism take one RK4 step together
//! ([`crate::model::Actuated`]), so a recording of this run replays bit for bit like a node's
//! (`valve_sim replay`: format 3, the joint's `joint_states`). The actuator is the model's
//! ([`crate::model::actuator::table`], named as the node names it): its kind's preset (a Festo
//! DSNU-25, a DMSP-20 lifting 200 N), `muscle_preset` for another muscle size, then its
//! parameters by their node names through `--set`, the valve taking every other `--set`. Each
//! CSV row gains the joint's position, velocity and effort ([`super::csv::CSV_JOINT_COLUMNS`]).
//!
//! `--input` is the setpoint of the valve's `control` ([`super::inputs`]): volts, or with
//! `--set control=pressure` its chamber A pressure in Pa absolute, or with `--actuator cylinder
//! --set control=position` the piston's target position in m.

use std::fmt;
use std::process::ExitCode;
use std::time::Instant;

use super::csv::{open_csv, CsvSink};
use super::inputs::{row_columns, row_setpoints, Given, Input, Setpoint};
use super::interrupt::Interrupt;
use super::recording::McapSink;
use super::ticks::{tick_count, ProfileDriver, ProgressSink, TickSink};
use super::valve_args::ValveArgs;
use crate::cli::simulate::{self, Args};
use crate::model::actuator::table::{self, BuildError, MUSCLE_PRESET_PARAM};
use crate::model::{Actuator, ActuatorError, Bank, BankSpec, JointDraft, SpecError, ValveSpec};
use crate::record::meta::joint_runs;

/// The `--actuator` values: the actuators one valve drives.
pub const KINDS: &[&str] = &["cylinder", "muscle"];
/// The topic of the recorded `sensor_msgs/msg/JointState`, as a node `valve_sim` in `/` has it.
const JOINT_STATES: &str = "/joint_states";

/// An invalid actuator (exit 2).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("--set `{arg}`: `{name}` takes a number, got `{value}`")]
    NotANumber {
        arg: String,
        name: String,
        value: String,
    },
    #[error("--set `{arg}`: {source}")]
    Set { arg: String, source: BuildError },
    #[error("--actuator {actuator}: {source}")]
    Actuator {
        actuator: String,
        source: ActuatorError,
    },
    #[error("--joint `{0}` is invalid: a joint name is a ROS name token ([A-Za-z_][A-Za-z0-9_]*)")]
    Joint(String),
    #[error(
        "--set control=position: {0}; position control needs a joint with a position servo \
         (--actuator cylinder here, a muscle pair in a terminal)"
    )]
    Control(&'static str),
}

/// `name=value` of a `--set` argument, trimmed (`None`: no `=`, the valve's parser says so).
fn name_value(arg: &str) -> Option<(&str, &str)> {
    arg.split_once('=').map(|(n, v)| (n.trim(), v.trim()))
}

/// The actuator `kind` with the `--set` arguments that name its parameters applied (the
/// muscle's preset first), and the valve's arguments without them.
pub fn actuator(kind: &str, valve: &ValveArgs) -> Result<(Actuator, ValveArgs), Error> {
    let probe = table::actuator_of(kind).expect("a kind of KINDS");
    let is_muscle = matches!(probe, Actuator::Muscle(_));
    let (mine, theirs): (Vec<&String>, Vec<&String>) = valve.set.iter().partition(|a| {
        name_value(a).is_some_and(|(name, _)| {
            (is_muscle && name == MUSCLE_PRESET_PARAM) || table::param(&probe, name).is_some()
        })
    });
    let mut preset = None;
    let mut numbers = Vec::new();
    for arg in &mine {
        let (name, value) = name_value(arg).expect("partitioned by name");
        if name == MUSCLE_PRESET_PARAM {
            preset = Some((*arg, value));
            continue;
        }
        let x = value.parse::<f64>().map_err(|_| Error::NotANumber {
            arg: arg.to_string(),
            name: name.to_string(),
            value: value.to_string(),
        })?;
        numbers.push((name, x));
    }
    let actuator =
        table::build(kind, preset.map(|(_, p)| p), numbers).map_err(|source| Error::Set {
            arg: preset.map_or_else(String::new, |(arg, _)| arg.clone()),
            source,
        })?;
    let valve = ValveArgs {
        set: theirs.into_iter().cloned().collect(),
        ..valve.clone()
    };
    Ok((actuator, valve))
}

/// `simulate` of one valve: on its fixed chambers, or driving `--actuator`. A signal stops it before the next tick ([`Interrupt`]).
pub fn run(args: Args, interrupt: &Interrupt) -> Result<ExitCode, simulate::Error> {
    let (joint, params) = match args.actuator.as_deref() {
        None => (None, args.valve.params()?),
        Some(kind) => {
            let (actuator, valve) = actuator(kind, &args.valve)?;
            let name = args.joint.clone().unwrap_or_else(|| kind.to_string());
            let joint = JointDraft {
                name,
                valves: vec![String::new()],
                actuator,
            };
            (Some(joint), valve.params()?)
        }
    };
    let valve = ValveSpec {
        name: String::new(),
        params: params.clone(),
    };
    let spec = BankSpec::new(vec![valve], joint.into_iter().collect()).map_err(|e| match e {
        SpecError::Actuator { source, .. } => Error::Actuator {
            actuator: args.actuator.clone().unwrap_or_default(),
            source,
        }
        .into(),
        SpecError::JointName { name, .. } | SpecError::JointTaken { name, .. } => {
            Error::Joint(name).into()
        }
        SpecError::Valve { source, .. } => simulate::Error::Config(source),
        SpecError::Control { why, .. } => Error::Control(why).into(),
        e => unreachable!("one valve and its joint break no other rule: {e}"),
    })?;
    let mut bank = Bank::new(&spec);
    let setpoint = (Setpoint::of_valve(&spec, 0))
        .or_else(|| Setpoint::of_joint(&spec, 0))
        .expect("a valve in position control drives a joint");
    let input = Input::parse(&spec, setpoint, args.input.as_deref().unwrap_or_default())?;
    let ticks = tick_count(args.duration, params.rate_hz)?;
    if args.record.record_max_duration != 0.0 {
        return Err(crate::record::Error::Option {
            field: "--record-max-duration",
            value: format!("{:?}", args.record.record_max_duration),
            allowed: "0 for one valve: a split recording is a terminal's (--valves, --terminal)",
        }
        .into());
    }
    // The recording starts first, so a recording that cannot start leaves no CSV behind.
    let mcap = match args.record.options() {
        Some(o) => Some(McapSink::start(
            &o,
            &params,
            &input.text,
            args.duration,
            joint_runs(spec.joints(), JOINT_STATES),
        )?),
        None => None,
    };
    let row = row_columns(&spec, 0);
    let (csv, target) = open_csv(&args.out, |w| {
        CsvSink::with_valve_column(w, Vec::new(), vec![row])
    })?;
    let started = Instant::now();
    let mut sinks = ((csv, ProgressSink::new(ticks)), mcap);
    let mut driver = ProfileDriver::new(&input.profile);
    let write = simulate::Error::Write;
    let mut done = ticks;
    for i in 0..ticks {
        if interrupt.stop() {
            done = i;
            break;
        }
        let command = match setpoint.before_step(&mut driver, &mut bank, params.rate_hz, i) {
            Some(Given::Command { command, .. }) => Some(command),
            Some(Given::Loop(input)) => {
                sinks.loop_input(&input);
                None
            }
            None => None,
        };
        bank.step(&mut ());
        sinks.joint(bank.joint_states().first());
        let pressure = bank.pressure_setpoints().next().expect("one valve");
        let target = bank.targets().next().map(|t| t.position);
        sinks.setpoints(row_setpoints(&row, pressure, target));
        sinks
            .tick(command.as_ref(), &bank.outputs()[0])
            .map_err(write)?;
    }
    sinks.finish().map_err(write)?;
    report_run(done, params.rate_hz, started, &target);
    Ok(interrupt.exit_code(done, ticks))
}

/// The line a finished run prints: ticks, simulated and wall time, where the CSV went.
fn report_run(ticks: u64, rate_hz: f64, started: Instant, target: &impl fmt::Display) {
    crate::console::line(format_args!(
        "valve_sim simulate: {ticks} ticks ({:.6} s simulated) in {:.3} s wall -> {target}",
        ticks as f64 / rate_hz,
        started.elapsed().as_secs_f64()
    ));
}
