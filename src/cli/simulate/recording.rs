//! Recording of `valve_sim simulate`: its command-line flags and a [`TickSink`] that records
//! every tick and every profile command, losslessly (no real time to keep); and
//! [`TerminalRecording`], a valve terminal's, written from the simulation loop itself.

use std::collections::BTreeMap;
use std::io;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::Instant;

use clap::builder::TypedValueParser;
use strum::VariantNames;

use super::ticks::{LoopInput, LoopSetpoint, ProfileCommand, TickSink};
use crate::model::{Bank, BankState, JointState, Output, ValveParams};
use crate::record::split::{Create, SplitPolicy, SplitRun};
use crate::record::{
    with_causes, CommandOrigin, CommandRecord, Compression, Error, Joints, RecordOptions, Recorder,
    RecorderStats, RunInfo, SetpointEvent,
};

/// Recording flags of `simulate` (on by default).
#[derive(Debug, Clone, clap::Args)]
pub struct RecordArgs {
    /// Do not record the run to MCAP.
    #[arg(long)]
    pub no_record: bool,
    /// Directory of the recording (file `valve_sim_<UTC timestamp>.mcap`).
    #[arg(long, value_name = "DIR", default_value = "recordings")]
    pub record_dir: PathBuf,
    /// Record to exactly this file instead (must not exist).
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_record")]
    pub mcap: Option<PathBuf>,
    /// Chunk compression of the recording.
    #[arg(long, value_name = "C", default_value = "zstd",
          value_parser = clap::builder::PossibleValuesParser::new(Compression::VARIANTS)
              .try_map(|s| s.parse::<Compression>()))]
    pub compression: Compression,
    /// Split the recording of a valve terminal (`--valves`, `--terminal`) into numbered files
    /// of at most this much simulated time, s, as the node's `record_max_duration` (0: one
    /// file). The files go to a directory named after the recording, each replayable alone.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.0,
        conflicts_with = "no_record"
    )]
    pub record_max_duration: f64,
}

impl RecordArgs {
    /// The recording options, or `None` with `--no-record`.
    pub fn options(&self) -> Option<RecordOptions> {
        if self.no_record {
            return None;
        }
        let (dir, file_name) = match &self.mcap {
            Some(f) => (
                f.parent()
                    .filter(|p| !p.as_os_str().is_empty())
                    .map_or_else(|| PathBuf::from("."), PathBuf::from),
                f.file_name().map(|n| n.to_string_lossy().into_owned()),
            ),
            None => (self.record_dir.clone(), None),
        };
        Some(RecordOptions {
            dir,
            file_name,
            compression: self.compression,
            // A headless run is not at risk of power loss the way a long node run is; chunks
            // are still closed every flush interval (a crash loses at most that much).
            sync: false,
            ..RecordOptions::default()
        })
    }

    /// The split policy of `--record-max-duration`, checked.
    pub fn split(&self) -> Result<SplitPolicy, Error> {
        SplitPolicy::new(self.record_max_duration, 0)
            .map_err(|e| rename(e, "--record-max-duration"))
    }
}

/// `e` naming the option `flag` for the node's parameter it stands for.
fn rename(e: Error, flag: &'static str) -> Error {
    match e {
        Error::Option { value, allowed, .. } => Error::Option {
            field: flag,
            value,
            allowed,
        },
        e => e,
    }
}

/// Records a `simulate` run: the simulation loop hands the ticks, in batches, through one
/// bounded queue to one writer thread (the model and the recording run on two cores; the
/// queue is lossless, so a slow disk slows the run down instead of losing ticks).
pub struct McapSink {
    batch: Vec<TickRecord>,
    tx: Option<SyncSender<Vec<TickRecord>>>,
    writer: Option<JoinHandle<Result<RecorderStats, Error>>>,
    step: u64,
    /// An actuated run's joint state for the next tick (`None`: no joint).
    joint: Option<JointState>,
    /// The loop input handed to the bank before the next tick's step, if any.
    setpoint: Option<SetpointEvent>,
}

/// One tick as the writer thread records it.
struct TickRecord {
    /// The loop input handed to the bank before the tick's step (one valve has one profile:
    /// at most one a tick), recorded before the tick.
    setpoint: Option<SetpointEvent>,
    command: Option<CommandRecord>,
    step: u64,
    out: Output,
    joint: Option<JointState>,
}

/// Ticks per batch: one queue operation (and at most one wake-up of the writer) per batch.
const BATCH: usize = 256;
/// Batches the queue holds (about 16 000 ticks).
const QUEUE: usize = 64;

fn nanos(t_s: f64) -> i64 {
    (t_s * 1e9).round() as i64
}

impl McapSink {
    /// Create the recording and start its writer thread (errors here come before the run:
    /// exit 2). `joint`: the actuated joint the valve drives (its `joint_states` recorded, the
    /// run metadata's format 3), given to each tick by [`TickSink::joint`].
    pub fn start(
        opts: &RecordOptions,
        params: &ValveParams,
        input: &str,
        duration_s: f64,
        joint: Option<Joints>,
    ) -> Result<Self, Error> {
        let mut info = RunInfo::simulate(
            params.clone(),
            BTreeMap::from([
                ("input".to_string(), input.to_string()),
                ("duration_s".to_string(), format!("{duration_s:?}")),
            ]),
        );
        let joint_state = joint.as_ref().map(|_| JointState::default());
        info.joints = joint;
        let recorder = Recorder::create(opts, &info)?;
        let path = recorder.path().to_path_buf();
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let writer = std::thread::Builder::new()
            .name("valve_sim record".into())
            .spawn(move || write(recorder, rx))
            .map_err(|source| Error::Create {
                path: path.clone(),
                source,
            })?;
        Ok(McapSink {
            batch: Vec::with_capacity(BATCH),
            tx: Some(tx),
            writer: Some(writer),
            step: 0,
            joint: joint_state,
            setpoint: None,
        })
    }

    fn send(&mut self) -> io::Result<()> {
        let batch = std::mem::replace(&mut self.batch, Vec::with_capacity(BATCH));
        match &self.tx {
            Some(tx) if tx.send(batch).is_ok() => Ok(()),
            _ => Err(io::Error::other("the recording thread is gone")),
        }
    }
}

/// The writer thread: record every batch, flush when due, finalize when the run is over.
fn write(mut rec: Recorder, rx: Receiver<Vec<TickRecord>>) -> Result<RecorderStats, Error> {
    for batch in rx {
        for t in batch {
            if let Some(ev) = &t.setpoint {
                rec.setpoint(ev);
            }
            if let Some(c) = &t.command {
                rec.command(c);
            }
            let stamp = nanos(t.out.time_s);
            rec.tick(t.step, &t.out, stamp);
            if let Some(j) = &t.joint {
                rec.joint_states(t.step, std::slice::from_ref(j), stamp);
            }
        }
        rec.poll(Instant::now());
    }
    rec.finish()
}

/// The step and the times (received, sent), ns, of an input given at `time_s` that first
/// shows in tick `effective_tick`'s output: the step before which it takes effect, as the
/// node records its inputs, and the simulated time for both stamps.
fn given_at(effective_tick: u64, time_s: f64) -> (u64, (i64, i64)) {
    let t = nanos(time_s);
    (effective_tick.saturating_sub(1), (t, t))
}

/// The recorded command of a profile command.
fn command_record(c: &ProfileCommand) -> CommandRecord {
    let (step, (receive_time_ns, source_time_ns)) = given_at(c.effective_tick, c.time_s);
    CommandRecord {
        step,
        receive_time_ns,
        source_time_ns,
        voltage: c.voltage,
        origin: CommandOrigin::Profile,
    }
}

/// The recorded setpoint of a loop input.
fn setpoint_record(input: &LoopInput) -> SetpointEvent {
    let (step, times) = given_at(input.effective_tick, input.time_s);
    match input.setpoint {
        LoopSetpoint::Pressure { valve, pa } => {
            SetpointEvent::pressure(step, times, valve as u32, pa)
        }
        LoopSetpoint::Target { joint, target } => {
            SetpointEvent::target(step, times, joint as u32, &target)
        }
    }
}

/// The line a finished recording prints.
fn report(stats: &RecorderStats) {
    let bytes = std::fs::metadata(&stats.path).map_or(0, |m| m.len());
    crate::console::line(format_args!(
        "valve_sim simulate: recorded {} ticks ({} messages, {bytes} bytes) -> {}",
        stats.ticks_written,
        stats.messages_written,
        stats.path.display()
    ));
}

/// Records a valve terminal's `simulate` run: every valve's outputs and `states` every tick,
/// each valve's profile commands in its schedule. Written synchronously from the simulation
/// loop (the recorder allocates nothing per tick).
pub struct TerminalRecording {
    rec: Recorder,
    /// A split run: its files, the options and run of its first file, and the state buffer.
    split: Option<(SplitRun, RecordOptions, RunInfo, BankState)>,
}

impl TerminalRecording {
    /// Ticks between checks whether a flush is due.
    const POLL_EVERY: u64 = 256;

    /// Create the recording (errors here come before the run: exit 2).
    pub fn start(opts: &RecordOptions, info: &RunInfo, split: SplitPolicy) -> Result<Self, Error> {
        if !split.splits() {
            let rec = Recorder::create(opts, info)?;
            return Ok(TerminalRecording { rec, split: None });
        }
        let name = (opts.file_name.clone())
            .unwrap_or_else(|| RecordOptions::default_file_name(info, chrono::Utc::now()));
        let run = SplitRun::new(opts, &name, split);
        let rec = run.create(opts, info, Recorder::create)?;
        let split = Some((run, opts.clone(), info.clone(), BankState::default()));
        Ok(TerminalRecording { rec, split })
    }

    /// After `steps` steps of `bank`: a split run whose file is full goes on in the next.
    pub fn rotate_if_due(&mut self, steps: u64, bank: &Bank) -> io::Result<()> {
        let Some((run, opts, info, state)) = &mut self.split else {
            return Ok(());
        };
        let elapsed_s = (steps - run.first_step()) as f64 / info.valve().params.rate_hz;
        if !run.due(elapsed_s, self.rec.stats().bytes) {
            return Ok(());
        }
        bank.snapshot_into(state);
        let made = (&*opts, &*info, Recorder::create as Create<_>);
        let stats = (run.rotate(&mut self.rec, made, state, steps))
            .map_err(|e| io::Error::other(with_causes(&e)))?;
        report(&stats);
        Ok(())
    }

    /// A profile command to valve `valve`, before the step it takes effect in.
    pub fn command(&mut self, valve: usize, c: &ProfileCommand) {
        self.rec.valve_command(valve, &command_record(c));
    }

    /// A loop input (a run with loops), before the step it takes effect in.
    pub fn loop_input(&mut self, input: &LoopInput) {
        self.rec.setpoint(&setpoint_record(input));
    }

    /// Tick `step`: every valve's output, in order, and every actuated joint's state (none
    /// for a terminal without joints).
    pub fn tick(&mut self, step: u64, outs: &[Output], joints: &[JointState]) {
        let stamp = nanos(outs.first().map_or(0.0, |o| o.time_s));
        for (valve, out) in outs.iter().enumerate() {
            self.rec.valve_tick(valve, step, out, stamp);
        }
        self.rec.states(step, outs, stamp);
        if !joints.is_empty() {
            self.rec.joint_states(step, joints, stamp);
        }
        if step.is_multiple_of(Self::POLL_EVERY) {
            self.rec.poll(Instant::now());
        }
    }

    /// Finalize; a write failure during the run is reported here (exit 1).
    pub fn finish(self) -> io::Result<()> {
        let stats = self
            .rec
            .finish()
            .map_err(|e| io::Error::other(with_causes(&e)))?;
        report(&stats);
        Ok(())
    }
}

impl TickSink for McapSink {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        let command = command.map(command_record);
        self.batch.push(TickRecord {
            setpoint: self.setpoint.take(),
            command,
            step: self.step,
            out: *out,
            joint: self.joint,
        });
        self.step += 1;
        if self.batch.len() == BATCH {
            self.send()?;
        }
        Ok(())
    }

    /// A write failure during the run stopped the recording, not the run: it is reported here
    /// (exit 1).
    fn finish(&mut self) -> io::Result<()> {
        let Some(writer) = self.writer.take() else {
            return Ok(());
        };
        if !self.batch.is_empty() {
            self.send()?;
        }
        self.tx = None;
        let stats = writer
            .join()
            .map_err(|_| io::Error::other("the recording thread panicked"))?
            .map_err(|e| io::Error::other(with_causes(&e)))?;
        report(&stats);
        Ok(())
    }

    fn joint(&mut self, state: Option<&JointState>) {
        if let (Some(j), Some(state)) = (&mut self.joint, state) {
            *j = *state;
        }
    }

    fn loop_input(&mut self, input: &LoopInput) {
        let earlier = self.setpoint.replace(setpoint_record(input));
        debug_assert!(earlier.is_none(), "one valve: one loop input a tick");
    }
}
