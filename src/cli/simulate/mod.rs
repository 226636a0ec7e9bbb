//! `valve_sim simulate`: headless run of the model on an input profile, as fast as the machine
//! allows, one CSV row per output tick, recorded to MCAP.
//!
//! This module is the command ([`Args`], [`Error`], [`run`]); [`run`] dispatches to its runs:
//! [`single`] (one valve, on its chambers or driving an actuator) and [`terminal`] (a valve
//! terminal). What they share are leaves that import neither: [`ticks`] (the per-tick stream,
//! its sinks and the profile driver), [`inputs`] (what a profile drives: a voltage, a pressure
//! setpoint or a joint's target), [`csv`] (the `--out` writer), [`valve_args`] (the valve
//! flags, `analyze`'s and `plot`'s too), [`recording`] (the recording flags and writers) and
//! [`interrupt`] (SIGINT and SIGTERM: a run stops at a whole tick, its files finished).

use std::io;
use std::path::PathBuf;
use std::process::ExitCode;

use crate::cli::profile::ProfileError;
use crate::model::ConfigError;

pub mod csv;
pub mod inputs;
pub mod interrupt;
pub mod recording;
pub mod single;
pub mod terminal;
pub mod ticks;
pub mod valve_args;

pub use self::csv::{
    joint_columns, target_column, CsvSink, RowColumns, CSV_HEADER, CSV_JOINT_COLUMNS,
    CSV_PRESSURE_SETPOINT,
};
pub use ticks::{run_ticks, tick_count, ProfileCommand, Setpoints, TickSink};
pub use valve_args::ValveArgs;

use ticks::MAX_TICKS;

/// Arguments of `valve_sim simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub valve: ValveArgs,
    /// Setpoint profile: `step:to=V[,from=5][,at=0]`, `ramp:to=V,end=T[,from=5][,start=0]`,
    /// `sine:amplitude=A,freq=F[,offset=5][,phase=0]`, `chirp:amplitude=A,f0=F0,f1=F1,end=T[,offset=5]`,
    /// or `csv:PATH` / `PATH.csv` with (t, setpoint) rows held until the next row. It is the
    /// setpoint of the valve's `control` (`--set control=...`): the command in V (`voltage`,
    /// the default; from and offset default to 5 V), the chamber A pressure in Pa absolute
    /// (`pressure`; within exhaust_pressure..supply_pressure, default from the exhaust
    /// pressure) or, with `--actuator cylinder`, the piston's target position in m
    /// (`position`; within 0..stroke, default from 0). With `--valves`, every valve follows
    /// this profile.
    #[arg(long, value_name = "PROFILE", required_unless_present = "terminal")]
    pub input: Option<String>,
    /// Simulate a valve terminal: `N` valves `v0`..`v{N-1}`, or the names `a,b,c`; each with
    /// the valve options and `--input` above. CSV rows get a leading `valve` column; the
    /// recording has per-valve channels and `states`.
    #[arg(long, value_name = "N|NAMES", conflicts_with = "terminal")]
    pub valves: Option<String>,
    /// Simulate the valve terminal this YAML file describes (each valve's name, preset,
    /// flow_model, params and input; actuated joints on them; see README.md, "A valve
    /// terminal headless").
    #[arg(long, value_name = "FILE.yaml",
          conflicts_with_all = ["input", "preset", "set", "flow_model"])]
    pub terminal: Option<PathBuf>,
    /// The valve drives an actuator, as the node's `actuator` parameter: `cylinder` (a Festo
    /// DSNU-25 on ports A and B, needs `--set chambers=2`) or `muscle` (a DMSP-20 on port A,
    /// `chambers=1`). Its parameters go through `--set` by their node names (`bore`,
    /// `load_force`, `muscle_preset`, ...). The CSV gains the joint's position, velocity and
    /// effort (`joint_position_m`, `joint_velocity_m_per_s`, `joint_effort_n`); the recording
    /// its `joint_states`.
    #[arg(long, value_name = "KIND", conflicts_with_all = ["valves", "terminal"],
          value_parser = clap::builder::PossibleValuesParser::new(single::KINDS))]
    pub actuator: Option<String>,
    /// The joint's name on `joint_states` (default: the actuator's, `cylinder` or `muscle`).
    #[arg(long, value_name = "NAME", requires = "actuator")]
    pub joint: Option<String>,
    /// Simulated time, s (rounded to the nearest output tick).
    #[arg(long, value_name = "T")]
    pub duration: f64,
    /// CSV output file (`-` for standard output).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    #[command(flatten)]
    pub record: recording::RecordArgs,
}

/// Errors of `valve_sim simulate` (and of the valve arguments shared with `analyze` and `plot`).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("--preset/--flow-model: {0}")]
    Preset(ConfigError),
    #[error("--set `{0}`: expected NAME=VALUE")]
    SetSyntax(String),
    #[error("--set `{arg}`: {source}")]
    Set { arg: String, source: ConfigError },
    #[error("{0}")]
    Config(#[from] ConfigError),
    #[error("--input: {0}")]
    Profile(#[from] ProfileError),
    #[error("--input: {0}")]
    Input(#[from] inputs::InputError),
    #[error("--duration = {value} s is invalid: allowed a finite time giving 1 to {MAX_TICKS} ticks at rate_hz = {rate_hz} Hz")]
    Duration { value: f64, rate_hz: f64 },
    #[error("--out `{path}`: cannot create: {source}")]
    Create { path: PathBuf, source: io::Error },
    #[error("write failed: {0}")]
    Write(io::Error),
    #[error("catching SIGINT and SIGTERM: {0}")]
    Signals(io::Error),
    #[error(transparent)]
    Record(#[from] crate::record::Error),
    #[error(transparent)]
    Terminal(#[from] terminal::Error),
    #[error(transparent)]
    Actuator(#[from] single::Error),
}

impl crate::ExitStatus for Error {
    fn exit_code(&self) -> u8 {
        match self {
            Error::Write(_) | Error::Signals(_) => 1,
            _ => 2,
        }
    }
}

/// Runs `simulate`: a valve terminal with `--valves` or `--terminal`, else one valve. From
/// here on SIGINT and SIGTERM stop the run at a whole tick ([`interrupt`]).
pub fn run(args: Args) -> Result<ExitCode, Error> {
    let interrupt = interrupt::Interrupt::catch().map_err(Error::Signals)?;
    if args.valves.is_some() || args.terminal.is_some() {
        return terminal::run(args, &interrupt);
    }
    single::run(args, &interrupt)
}
