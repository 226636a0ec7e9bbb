//! `valve_sim simulate`: headless run of the model on an input profile, as fast as the machine
//! allows, one CSV row per output tick.
//!
//! The per-tick loop ([`run_ticks`]) feeds every tick to a [`TickSink`]; the CSV writer
//! ([`CsvSink`]), the progress bar and any recorder are sinks, combined as tuples, so a second
//! output (the MCAP recorder) plugs in without touching the loop. Sinks see the command events
//! (time, voltage, outcome) as well as the outputs, because a recorder logs the command stream.

use clap::builder::TypedValueParser;
use std::fmt;
use std::fs::File;
use std::io::{self, BufWriter, IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use strum::VariantNames;

use crate::cli::profile::{Profile, ProfileError};
use crate::model::{
    check_stability, CommandOutcome, ConfigError, FlowModel, JointState, Output, Valve,
    ValveParams, DEFAULT_PRESET, PRESETS,
};

pub mod recording;
pub mod single;
pub mod terminal;

/// Upper bound on the number of output ticks of one run (1e9 ticks is a CSV of ~300 GB).
pub const MAX_TICKS: u64 = 1_000_000_000;

/// Valve selection shared by the CLI subcommands: preset, flow model and `--set` overrides.
#[derive(Debug, Clone, clap::Args)]
pub struct ValveArgs {
    /// Parameter preset.
    #[arg(long, default_value = DEFAULT_PRESET, value_name = "P",
          value_parser = clap::builder::PossibleValuesParser::new(PRESETS))]
    pub preset: String,
    /// Override one parameter, validated against its unit and range (repeatable; applied in
    /// order, after `--flow-model`).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Flow model per metering edge (default: the preset's).
    #[arg(long, value_name = "M", value_parser = clap::builder::PossibleValuesParser::new(FlowModel::VARIANTS)
              .try_map(|s| s.parse::<FlowModel>()))]
    pub flow_model: Option<FlowModel>,
}

impl ValveArgs {
    /// The validated parameter set these arguments describe.
    pub fn params(&self) -> Result<ValveParams, Error> {
        let mut params = ValveParams::preset(&self.preset).map_err(Error::Preset)?;
        if let Some(model) = self.flow_model {
            params.flow_model = model;
        }
        for arg in &self.set {
            let (name, value) = arg
                .split_once('=')
                .ok_or_else(|| Error::SetSyntax(arg.clone()))?;
            params
                .set_str(name.trim(), value)
                .map_err(|source| Error::Set {
                    arg: arg.clone(),
                    source,
                })?;
        }
        check_stability(&params)?;
        Ok(params)
    }
}

/// Arguments of `valve_sim simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub valve: ValveArgs,
    /// Setpoint profile: `step:to=V[,from=5][,at=0]`, `ramp:to=V,end=T[,from=5][,start=0]`,
    /// `sine:amplitude=A,freq=F[,offset=5][,phase=0]`, `chirp:amplitude=A,f0=F0,f1=F1,end=T[,offset=5]`,
    /// or `csv:PATH` / `PATH.csv` with (t, voltage) rows held until the next row. With
    /// `--valves`, every valve's.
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
    /// effort; the recording its `joint_states`.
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

/// Errors of `valve_sim simulate` (and of the valve arguments shared with `plot`).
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
    #[error("--duration = {value} s is invalid: allowed a finite time giving 1 to {MAX_TICKS} ticks at rate_hz = {rate_hz} Hz")]
    Duration { value: f64, rate_hz: f64 },
    #[error("--out `{path}`: cannot create: {source}")]
    Create { path: PathBuf, source: io::Error },
    #[error("write failed: {0}")]
    Write(io::Error),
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
            Error::Write(_) => 1,
            _ => 2,
        }
    }
}

/// A setpoint command sent to the valve before a tick's step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileCommand {
    /// The output tick that first shows the command's effect: the command is given at the start
    /// of that tick's step (same meaning as the node's `CommandEvent::effective_tick`).
    pub effective_tick: u64,
    /// Simulated time at which the command was given (start of that tick), s.
    pub time_s: f64,
    /// The setpoint as sent, V (before clamping or rejection).
    pub voltage: f64,
    /// What the model did with it.
    pub outcome: CommandOutcome,
}

/// A consumer of the per-tick stream of a simulation run.
pub trait TickSink {
    /// One output tick: the command event that preceded the step, if any, and the step's output.
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()>;
    /// The run is over (all ticks delivered): flush and finalize.
    fn finish(&mut self) -> io::Result<()>;
    /// An actuated run: the state at the end of the next tick's step of the joint the next
    /// [`Self::tick`]'s valve drives (`None`: it drives none), given just before that tick.
    /// Sinks without joint columns ignore it.
    fn joint(&mut self, _state: Option<&JointState>) {}
}

impl<A: TickSink, B: TickSink> TickSink for (A, B) {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        self.0.tick(command, out)?;
        self.1.tick(command, out)
    }
    fn finish(&mut self) -> io::Result<()> {
        self.0.finish()?;
        self.1.finish()
    }
    fn joint(&mut self, state: Option<&JointState>) {
        self.0.joint(state);
        self.1.joint(state);
    }
}

/// An optional sink (`None` ignores the stream).
impl<S: TickSink> TickSink for Option<S> {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        self.as_mut().map_or(Ok(()), |s| s.tick(command, out))
    }
    fn finish(&mut self) -> io::Result<()> {
        self.as_mut().map_or(Ok(()), |s| s.finish())
    }
    fn joint(&mut self, state: Option<&JointState>) {
        if let Some(s) = self {
            s.joint(state);
        }
    }
}

/// Drives `valve` through `ticks` output ticks of the profile.
///
/// Before each tick's step the profile is sampled at the tick's start time `i / rate_hz`; when
/// the value differs from the last command sent (always at the first tick) it is sent to the
/// valve as a command event, effective for this step. So a step at `at` takes effect in the tick
/// that starts at or after `at`, and the output at the end of that tick shows its first effect.
pub fn run_ticks<S: TickSink + ?Sized>(
    valve: &mut Valve,
    profile: &Profile,
    ticks: u64,
    sink: &mut S,
) -> io::Result<()> {
    let mut driver = ProfileDriver::new(profile);
    for i in 0..ticks {
        let command = driver.before_step(valve, i);
        let out = valve.step();
        sink.tick(command.as_ref(), &out)?;
    }
    sink.finish()
}

/// Feeds a profile to a valve, tick by tick, as [`run_ticks`] describes.
pub struct ProfileDriver<'a> {
    profile: &'a Profile,
    last_sent: Option<u64>,
}

impl<'a> ProfileDriver<'a> {
    pub fn new(profile: &'a Profile) -> Self {
        ProfileDriver {
            profile,
            last_sent: None,
        }
    }

    /// Before the step of tick `i`: sample the profile and send a changed value.
    pub fn before_step(&mut self, valve: &mut Valve, i: u64) -> Option<ProfileCommand> {
        let rate_hz = valve.params().rate_hz;
        self.before_step_with(rate_hz, i, |v| valve.command(v))
    }

    /// As [`Self::before_step`], for a valve at `rate_hz` that `send` hands a setpoint to.
    pub fn before_step_with(
        &mut self,
        rate_hz: f64,
        i: u64,
        send: impl FnOnce(f64) -> CommandOutcome,
    ) -> Option<ProfileCommand> {
        let time_s = i as f64 / rate_hz;
        let voltage = self.profile.voltage_at(time_s);
        (self.last_sent != Some(voltage.to_bits())).then(|| {
            self.last_sent = Some(voltage.to_bits());
            ProfileCommand {
                effective_tick: i + 1,
                time_s,
                voltage,
                outcome: send(voltage),
            }
        })
    }
}

/// CSV column names with units, in the order [`CsvSink`] writes them. Names follow
/// `msg/ValveState.msg`; counts, codes and the normalized opening are dimensionless.
pub const CSV_HEADER: [&str; 23] = [
    "tick",
    "time_s",
    "command_voltage_v",
    "applied_voltage_v",
    "control_force_n",
    "spool_position_m",
    "spool_velocity_m_per_s",
    "normalized_opening",
    "mass_flow_supply_to_a_kg_per_s",
    "mass_flow_a_to_exhaust_kg_per_s",
    "mass_flow_supply_to_b_kg_per_s",
    "mass_flow_b_to_exhaust_kg_per_s",
    "mass_flow_kg_per_s",
    "volume_flow_m3_per_s",
    "standard_volume_flow_m3_per_s",
    "pressure_a_pa",
    "pressure_b_pa",
    "supply_pressure_pa",
    "exhaust_pressure_pa",
    "flow_regime",
    "gas_dynamic_force_n",
    "clamped_commands",
    "rejected_commands",
];

/// The columns an actuated run (`--actuator`) appends: the joint's state (a cylinder's or a
/// muscle's: position m, velocity m/s, effort N; see `sensor_msgs/JointState` in
/// docs/actuators.md).
pub const CSV_JOINT_HEADER: [&str; 3] = [
    "joint_position_m",
    "joint_velocity_m_per_s",
    "joint_effort_n",
];

/// Float columns of a CSV row (without the joint's).
const VALVE_FLOAT_COLUMNS: usize = 18;
/// Float columns of a CSV row with the joint's.
const FLOAT_COLUMNS: usize = VALVE_FLOAT_COLUMNS + CSV_JOINT_HEADER.len();

/// The shortest round-trip text of the last value formatted in each float column: a value with
/// the same bits as the column's last one, or as the column before it in the same row, reuses
/// that text instead of formatting it again (the text is a function of the bits, so the bytes
/// are the same; the supply and exhaust pressures, an idle port's flow and the applied voltage,
/// equal to the command, repeat).
struct FloatColumns {
    floats: ryu::Buffer,
    bits: [u64; FLOAT_COLUMNS],
    len: [u8; FLOAT_COLUMNS],
    text: [[u8; 24]; FLOAT_COLUMNS],
}

impl FloatColumns {
    fn new() -> Self {
        let mut c = FloatColumns {
            floats: ryu::Buffer::new(),
            bits: [0; FLOAT_COLUMNS],
            len: [0; FLOAT_COLUMNS],
            text: [[0; 24]; FLOAT_COLUMNS],
        };
        for col in 0..FLOAT_COLUMNS {
            c.store(col, 0.0);
        }
        c
    }

    /// Formats `v` into column `col`'s text.
    fn store(&mut self, col: usize, v: f64) {
        let t = self.floats.format(v).as_bytes();
        self.text[col][..t.len()].copy_from_slice(t);
        self.len[col] = t.len() as u8;
        self.bits[col] = v.to_bits();
    }

    /// The text of `v` in column `col`.
    fn text(&mut self, col: usize, v: f64) -> &[u8] {
        let bits = v.to_bits();
        if bits != self.bits[col] {
            if col > 0 && bits == self.bits[col - 1] {
                (self.bits[col], self.len[col]) = (bits, self.len[col - 1]);
                self.text[col] = self.text[col - 1];
            } else {
                self.store(col, v);
            }
        }
        &self.text[col][..self.len[col] as usize]
    }
}

/// Writes one CSV row per tick: every [`Output`] field, floats in shortest round-trip form
/// (so the CSV holds the exact `f64` values), with no allocation per row.
pub struct CsvSink<W: Write> {
    w: W,
    floats: FloatColumns,
    ints: itoa::Buffer,
    /// A terminal's valve names (empty: no `valve` column) and the valve of the next row.
    names: Vec<String>,
    next: usize,
    /// An actuated run's joint columns (`None`: no such columns): the state for the next row
    /// (`None`: its valve drives no joint, the fields stay empty).
    joint: Option<Option<JointState>>,
}

impl<W: Write> CsvSink<W> {
    /// Wraps `w` (give it a buffered writer) and writes the header line.
    pub fn new(w: W) -> io::Result<Self> {
        Self::with_valve_column(w, Vec::new(), false)
    }

    /// As [`Self::new`], for a valve terminal: a leading `valve` column; the ticks come valve
    /// by valve, in the order of `names` (ROS name tokens: no quoting needed). `joints`: the
    /// terminal has actuated joints, each row ends with [`CSV_JOINT_HEADER`] (its valve's
    /// joint's state, empty for a valve in no joint).
    pub fn with_valve_column(mut w: W, names: Vec<String>, joints: bool) -> io::Result<Self> {
        if !names.is_empty() {
            w.write_all(b"valve,")?;
        }
        w.write_all(CSV_HEADER.join(",").as_bytes())?;
        if joints {
            w.write_all(b",")?;
            w.write_all(CSV_JOINT_HEADER.join(",").as_bytes())?;
        }
        w.write_all(b"\n")?;
        Ok(CsvSink {
            w,
            floats: FloatColumns::new(),
            ints: itoa::Buffer::new(),
            names,
            next: 0,
            joint: joints.then_some(None),
        })
    }

    /// Writes float column `col` (of [`FLOAT_COLUMNS`]) and a comma.
    fn f(&mut self, col: usize, v: f64) -> io::Result<()> {
        self.w.write_all(self.floats.text(col, v))?;
        self.w.write_all(b",")
    }

    fn u(&mut self, v: u64) -> io::Result<()> {
        self.w.write_all(self.ints.format(v).as_bytes())
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.w
    }
}

impl<W: Write> TickSink for CsvSink<W> {
    fn tick(&mut self, _command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        // Exhaustive destructuring: a new Output field fails to compile here until it has a
        // column (and a CSV_HEADER entry, checked by the column-count test).
        let Output {
            tick,
            time_s,
            command_voltage,
            applied_voltage,
            control_force,
            spool_position,
            spool_velocity,
            opening,
            edge_mass_flow,
            mass_flow,
            volume_flow,
            standard_volume_flow,
            pressure_a,
            pressure_b,
            supply_pressure,
            exhaust_pressure,
            flow_regime,
            gas_dynamic_force,
            clamped_commands,
            rejected_commands,
        } = *out;
        if let Some(name) = self.names.get(self.next) {
            self.w.write_all(name.as_bytes())?;
            self.w.write_all(b",")?;
            self.next = (self.next + 1) % self.names.len();
        }
        self.u(tick)?;
        self.w.write_all(b",")?;
        for (col, v) in [
            time_s,
            command_voltage,
            applied_voltage,
            control_force,
            spool_position,
            spool_velocity,
            opening,
        ]
        .into_iter()
        .chain(edge_mass_flow)
        .chain([
            mass_flow,
            volume_flow,
            standard_volume_flow,
            pressure_a,
            pressure_b,
            supply_pressure,
            exhaust_pressure,
        ])
        .enumerate()
        {
            self.f(col, v)?;
        }
        self.u(flow_regime as u64)?;
        self.w.write_all(b",")?;
        self.f(VALVE_FLOAT_COLUMNS - 1, gas_dynamic_force)?;
        self.u(clamped_commands)?;
        self.w.write_all(b",")?;
        self.u(rejected_commands)?;
        match self.joint {
            Some(Some(j)) => {
                for (col, v) in [j.position, j.velocity, j.effort].into_iter().enumerate() {
                    self.w.write_all(b",")?;
                    self.w
                        .write_all(self.floats.text(VALVE_FLOAT_COLUMNS + col, v))?;
                }
            }
            Some(None) => self.w.write_all(b",,,")?,
            None => {}
        }
        self.w.write_all(b"\n")
    }

    fn finish(&mut self) -> io::Result<()> {
        self.w.flush()
    }

    fn joint(&mut self, state: Option<&JointState>) {
        if let Some(j) = &mut self.joint {
            *j = state.copied();
        }
    }
}

/// A sink whose I/O errors name what failed (e.g. `--out `run.csv``).
pub struct Named<S> {
    pub name: String,
    pub sink: S,
}

/// `e`, prefixed with what failed.
fn named(name: &str, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{name}: {e}"))
}

impl<S: TickSink> TickSink for Named<S> {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        self.sink
            .tick(command, out)
            .map_err(|e| named(&self.name, e))
    }
    fn finish(&mut self) -> io::Result<()> {
        self.sink.finish().map_err(|e| named(&self.name, e))
    }
    fn joint(&mut self, state: Option<&JointState>) {
        self.sink.joint(state);
    }
}

/// A sink that a closed pipe ends quietly: once its reader is gone (`--out - | head`), the
/// reader has what it wanted, so the rest of the run (and its recording) goes on without it and
/// the exit code stays 0. Other errors pass through.
pub struct UntilClosed<S> {
    sink: S,
    closed: bool,
}

impl<S: TickSink> UntilClosed<S> {
    pub fn new(sink: S) -> Self {
        UntilClosed {
            sink,
            closed: false,
        }
    }

    fn unless_closed(&mut self, r: io::Result<()>) -> io::Result<()> {
        match r {
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
                self.closed = true;
                Ok(())
            }
            r => r,
        }
    }
}

impl<S: TickSink> TickSink for UntilClosed<S> {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        if self.closed {
            return Ok(());
        }
        let r = self.sink.tick(command, out);
        self.unless_closed(r)
    }
    fn finish(&mut self) -> io::Result<()> {
        if self.closed {
            return Ok(());
        }
        let r = self.sink.finish();
        self.unless_closed(r)
    }
    fn joint(&mut self, state: Option<&JointState>) {
        self.sink.joint(state);
    }
}

/// Progress bar on stderr, shown only when stderr is a terminal and the run has already taken
/// more than a second of wall time (short runs stay silent).
pub struct ProgressSink {
    total: u64,
    done: u64,
    started: Instant,
    bar: Option<indicatif::ProgressBar>,
    enabled: bool,
}

impl ProgressSink {
    /// Ticks between wall-clock checks (keeps `Instant::now` off the per-tick path).
    const CHECK_EVERY: u64 = 4096;

    pub fn new(total: u64) -> Self {
        ProgressSink {
            total,
            done: 0,
            started: Instant::now(),
            bar: None,
            enabled: io::stderr().is_terminal(),
        }
    }
}

impl TickSink for ProgressSink {
    fn tick(&mut self, _command: Option<&ProfileCommand>, _out: &Output) -> io::Result<()> {
        self.done += 1;
        if !self.enabled || !self.done.is_multiple_of(Self::CHECK_EVERY) {
            return Ok(());
        }
        match &self.bar {
            Some(bar) => bar.set_position(self.done),
            None if self.started.elapsed() > Duration::from_secs(1) => {
                let bar = indicatif::ProgressBar::new(self.total)
                    .with_style(
                        indicatif::ProgressStyle::with_template(
                            "{elapsed_precise} [{bar:40}] {pos}/{len} ticks, eta {eta}",
                        )
                        .expect("static template"),
                    )
                    .with_elapsed(self.started.elapsed());
                bar.set_position(self.done);
                self.bar = Some(bar);
            }
            None => {}
        }
        Ok(())
    }

    fn finish(&mut self) -> io::Result<()> {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
        Ok(())
    }
}

/// The number of output ticks for `duration` seconds at `rate_hz`.
pub fn tick_count(duration: f64, rate_hz: f64) -> Result<u64, Error> {
    let ticks = (duration * rate_hz).round();
    if duration.is_finite() && ticks >= 1.0 && ticks <= MAX_TICKS as f64 {
        Ok(ticks as u64)
    } else {
        Err(Error::Duration {
            value: duration,
            rate_hz,
        })
    }
}

/// The CSV writer of `--out`.
pub type CsvFile = CsvSink<BufWriter<Box<dyn Write>>>;

/// The CSV output of `--out` (`header` writes its header line), and its name for messages.
pub fn open_csv(
    out: &PathBuf,
    header: impl FnOnce(BufWriter<Box<dyn Write>>) -> io::Result<CsvFile>,
) -> Result<(UntilClosed<Named<CsvFile>>, String), Error> {
    let target = if out.as_os_str() == "-" {
        OutPath::Stdout
    } else {
        OutPath::File(out)
    };
    let writer: Box<dyn Write> = match target {
        OutPath::Stdout => Box::new(io::stdout().lock()),
        OutPath::File(path) => Box::new(File::create(path).map_err(|source| Error::Create {
            path: path.clone(),
            source,
        })?),
    };
    let name = format!("--out `{target}`");
    let csv = header(BufWriter::with_capacity(1 << 16, writer))
        .map_err(|e| Error::Write(named(&name, e)))?;
    Ok((
        UntilClosed::new(Named { name, sink: csv }),
        target.to_string(),
    ))
}

/// Where the CSV goes.
enum OutPath<'a> {
    Stdout,
    File(&'a PathBuf),
}

impl fmt::Display for OutPath<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutPath::Stdout => f.write_str("standard output"),
            OutPath::File(p) => write!(f, "{}", p.display()),
        }
    }
}

pub fn run(args: Args) -> Result<ExitCode, Error> {
    if args.valves.is_some() || args.terminal.is_some() {
        return terminal::run(args);
    }
    single::run(args)
}

/// The line a finished run prints: ticks, simulated and wall time, where the CSV went.
pub fn report_run(ticks: u64, rate_hz: f64, started: Instant, target: &impl fmt::Display) {
    eprintln!(
        "valve_sim simulate: {ticks} ticks ({:.6} s simulated) in {:.3} s wall -> {target}",
        ticks as f64 / rate_hz,
        started.elapsed().as_secs_f64()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reused_float_text_is_the_text_of_formatting_each_value() {
        // Rows that repeat a column's value, repeat the previous column's value, and change
        // between values that compare equal with different bits (0 and -0) or are NaN: every
        // text must be what ryu gives for the value itself.
        let values = [
            0.0,
            -0.0,
            -0.0,
            0.0,
            1.5,
            1.5,
            f64::NAN,
            f64::NAN,
            0.1 + 0.2,
            0.3,
            f64::INFINITY,
            -7.25e-9,
        ];
        let mut columns = FloatColumns::new();
        let mut fresh = ryu::Buffer::new();
        let n = values.len();
        for row in 0..2 * n {
            for col in 0..FLOAT_COLUMNS {
                // columns 0-1, 4-5, ... hold the same value (the previous column's); the row
                // after holds the next value of the list (which repeats some)
                let v = if col % 4 < 2 {
                    values[(row + col / 2) % n]
                } else {
                    values[(row + col) % n]
                };
                let text = columns.text(col, v).to_vec();
                assert_eq!(
                    text,
                    fresh.format(v).as_bytes(),
                    "row {row} col {col}: {v:e}"
                );
            }
        }
    }
}
