//! Recording of the ROS node: the node's shell around the record layer's [`Recorder`].
//!
//! The real-time loop offers its events to the recording's two bounded queues
//! ([`RecordSinks`]) without ever waiting, each event numbered with its recording step. One
//! recording thread drains them, writes through the record layer's [`Recorder`], lets it close
//! the chunk and `fdatasync` every 0.5 s ([`Recorder::poll`]), and keeps the status
//! `/diagnostics` shows.
//!
//! **Overload.** Replay needs every input and recomputes every output, so the two are queued
//! apart. The input queue ([`INPUT_QUEUE`]) holds most of a second of a command flood while
//! this thread takes nothing; each pass takes the outputs queued, then every input queued by
//! then, and writes the inputs first: an input is queued before the outputs it affects, so each step's
//! inputs come before its outputs in the file. When this thread falls behind (a CPU-starved
//! machine), outputs that do not fit are dropped: the steps whose outputs are missing or
//! incomplete are declared in the file where they are missing (a `KIND_GAP` schedule entry),
//! a terminal's `states` is written only for a step whose every valve is in, and replay
//! re-simulates through the gaps. If inputs were lost after all, the file says from which step
//! (`KIND_INPUTS_LOST`); replay verifies up to there. Drops are logged at WARN (console and
//! `/rosout`) once a second while they happen, shown in `/diagnostics`, and counted in the
//! final metadata record.
//!
//! A split run (`record_max_duration`, `record_max_size`) goes on in numbered files, each
//! starting from the bank's state that the loop hands over at a tick boundary
//! ([`super::seam`]).
//!
//! A write failure (a full disk) stops the recording, not the node: it is logged once at ERROR
//! (stderr and `/rosout`), and `/diagnostics` reports it until the node stops.

use std::collections::BTreeMap;
use std::io::{self, Seek, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::TryRecvError;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::model::{JointState, Output};
use crate::record::meta::joint_runs;
use crate::record::recorder::SyncedFile;
use crate::record::schema::Qos;
use crate::record::split::SplitPolicy;
use crate::record::{
    with_causes, CommandOrigin, CommandRecord, Error, Joints, RecordOptions, Recorder, RunInfo,
    SetpointEvent, TopicNames, ValveRun,
};

use ros2_client::ros2::LogLevel;

use super::log::Logger;
use super::params::Config;
use super::seam::{NodeSplit, Seam};
use super::sink::{
    Event, Level, RecordReceivers, RecordSinks, RecorderStatus, Routed, Setpoint,
    SharedRecorderStatus, SinkReceiver,
};

/// Input events the record input queue holds: 0.78 s of a flood of 21 000 commands a second
/// while the recording thread takes nothing (it takes the inputs first at every pass, every
/// [`POLL`] at the latest). 3.5 MiB (an event takes 216 bytes).
pub const INPUT_QUEUE: usize = 16_384;

/// Output events the record output queue holds (8 s of one valve at 1 kHz, 0.2 s of a
/// 40-valve terminal; this thread takes them every [`POLL`]).
pub const OUTPUT_QUEUE: usize = 8192;

/// How often drops are logged while they happen.
const WARN_EVERY: Duration = Duration::from_secs(1);

/// Outputs taken per pass before the inputs queued by then.
const BATCH: usize = 4096;

/// How long the recording thread sleeps when both queues are empty: 40 wake-ups a second,
/// while the output queue holds 8 s of one valve at 1 kHz.
pub const POLL: Duration = Duration::from_millis(25);

/// How often the status shown in `/diagnostics` is refreshed.
const STATUS_EVERY: Duration = Duration::from_millis(500);

/// The recording of a node run, created (file open, run metadata written) before the node joins
/// the network, so that an unwritable directory is a start-up error (exit 2).
pub struct Recording {
    /// The queues the real-time loop records through ([`super::sink::Sinks::record`]).
    pub sinks: RecordSinks,
    /// The recorder's health, for `/diagnostics`.
    pub status: SharedRecorderStatus,
    rx: RecordReceivers,
    recorder: Recorder,
    layout: Option<Layout>,
    /// Each actuated joint's name and its first valve (whose schedule takes the joint's
    /// parameter changes).
    joints: Vec<(String, usize)>,
    /// A split run (`record_max_duration`, `record_max_size`).
    split: Option<NodeSplit<SyncedFile>>,
}

/// A terminal's recording: its valves' names and topics, and which ticks get the per-valve
/// topics (`every`-th, 0: none), as published.
#[derive(Debug, Clone)]
pub struct Layout {
    pub names: Vec<String>,
    pub valves: Vec<TopicNames>,
    pub states: String,
    pub command_voltages: String,
    pub every: u64,
}

/// What the recording thread keeps of a terminal.
struct TerminalState {
    names: Vec<String>,
    every: u64,
    /// The outputs of the tick being assembled, in bank order.
    outs: Vec<Output>,
}

/// The actuated joints of `config` for the run metadata, on topic `topic`.
fn joints(config: &Config, topic: &str) -> Option<Joints> {
    joint_runs(config.actuated(), topic)
}

/// The running recording thread.
pub struct RecordingThread {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<()>,
}

impl Recording {
    /// Create the recording of node `fqn` in `config.node.record_dir`.
    pub fn open(
        fqn: &str,
        topics: &TopicNames,
        joint_states: &str,
        layout: Option<Layout>,
        config: &Config,
    ) -> Result<Self, Error> {
        let (namespace, node_name) = match fqn.rsplit_once('/') {
            Some(("", n)) => ("/".to_string(), n.to_string()),
            Some((ns, n)) => (ns.to_string(), n.to_string()),
            None => ("/".to_string(), fqn.to_string()),
        };
        let node = &config.node;
        let mut extra = BTreeMap::from([(
            "real_time_factor".to_string(),
            format!("{:?}", node.real_time_factor),
        )]);
        for v in &config.valves {
            let key = |k: &str| match v.name.is_empty() {
                true => k.to_string(),
                false => format!("{}.{k}", v.name),
            };
            let s = &v.settings;
            extra.insert(key("command_timeout"), format!("{:?}", s.command_timeout));
            extra.insert(key("failsafe_voltage"), format!("{:?}", s.failsafe_voltage));
        }
        let valves = match &layout {
            None => vec![ValveRun {
                name: String::new(),
                params: config.valves[0].params.clone(),
                topics: topics.clone(),
            }],
            Some(l) => config
                .valves
                .iter()
                .zip(&l.valves)
                .map(|(v, topics)| ValveRun {
                    name: v.name.clone(),
                    params: v.params.clone(),
                    topics: topics.clone(),
                })
                .collect(),
        };
        let run = RunInfo {
            source: "node".into(),
            node_name,
            namespace,
            clock_mode: node.clock_mode.to_string(),
            valves,
            terminal: layout.as_ref().map(|l| crate::record::TerminalTopicNames {
                states: l.states.clone(),
                command_voltages: l.command_voltages.clone(),
            }),
            joints: joints(config, joint_states),
            extra,
        };
        let opts = RecordOptions {
            dir: node.record_dir.clone().into(),
            output_qos: Qos {
                depth: super::data_depth(layout.is_some()) as u32,
                ..Qos::DEFAULT
            },
            ..RecordOptions::default()
        };
        let policy = SplitPolicy::new(node.record_max_duration, node.record_max_size as u64)?;
        let (recorder, split) = super::seam::open(&opts, &run, policy)?;
        let status = Arc::new(Mutex::new(RecorderStatus {
            level: Level::Ok,
            message: format!("recording to {}", recorder.path().display()),
        }));
        let (sinks, rx) = RecordSinks::bounded(INPUT_QUEUE, OUTPUT_QUEUE);
        let joints = config.actuated().map(|j| (j.name.clone(), j.valves[0]));
        Ok(Recording {
            sinks,
            status,
            rx,
            recorder,
            layout,
            joints: joints.collect(),
            split,
        })
    }

    /// What the loop hands a split run's states through (`None`: one file).
    pub fn seam(&self) -> Option<Arc<Seam>> {
        self.split.as_ref().map(NodeSplit::seam)
    }

    /// Start the recording thread; it logs through `log`.
    pub fn start(self, log: Arc<Logger>) -> io::Result<RecordingThread> {
        let Recording {
            sinks: _,
            status,
            rx,
            recorder,
            layout,
            joints,
            split,
        } = self;
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("valve_sim record".into())
                .spawn(move || {
                    let mut w = Writer::new(recorder, status);
                    w.joint_states = vec![JointState::default(); joints.len()];
                    (w.joints, w.split) = (joints, split);
                    w.terminal = layout.map(|l| TerminalState {
                        outs: vec![Output::default(); l.names.len()],
                        names: l.names,
                        every: l.every,
                    });
                    w.run(&rx, &stop, &mut |s, m| log.log(s, m))
                })?
        };
        Ok(RecordingThread { stop, thread })
    }
}

impl RecordingThread {
    /// Write what the loop queued, then finalize the file. Call it after the real-time loop has
    /// stopped. `Err` if the thread panicked.
    pub fn finish(self) -> std::thread::Result<()> {
        self.stop.store(true, Ordering::Release);
        // Now, not at the end of its poll's sleep (nothing else unparks it).
        self.thread.thread().unpark();
        self.thread.join()
    }
}

/// Moves up to `max` events queued in `rx` to `into`; whether every sink of `rx` is gone.
fn take(rx: &SinkReceiver<Routed>, max: usize, into: &mut Vec<Routed>) -> bool {
    while into.len() < max {
        match rx.try_recv() {
            Ok(r) => into.push(r),
            Err(TryRecvError::Empty) => return false,
            Err(TryRecvError::Disconnected) => return true,
        }
    }
    false
}

/// Where the recording thread logs: `(severity, message)`.
type Log<'a> = dyn FnMut(LogLevel, &str) + 'a;

/// The recording thread's state.
struct Writer<W: Write + Seek> {
    recorder: Recorder<W>,
    status: SharedRecorderStatus,
    last_stamp_ns: i64,
    /// Whether the write failure has been logged.
    reported: bool,
    /// Terminal mode.
    terminal: Option<TerminalState>,
    /// The actuated joints' names and first valves, and the states of the tick being assembled.
    joints: Vec<(String, usize)>,
    joint_states: Vec<JointState>,
    /// The outputs of the step being written.
    fill: Fill,
    /// The outputs of this pass, taken before its inputs.
    batch: Vec<Routed>,
    /// Whether the loss of inputs is declared in the file.
    loss_declared: bool,
    /// Drops (outputs, inputs) at the last warning, and when the next one may come.
    warned: (u64, u64),
    next_warn: Option<Instant>,
    /// The steps the loop ran, once it said it stopped.
    steps_run: Option<u64>,
    /// A split run's side of the recording thread.
    split: Option<NodeSplit<W>>,
    /// A split run's seam reached in the inputs (its step), and the inputs after it, held
    /// until every output before it is written.
    seam_at: Option<u64>,
    held: Vec<Routed>,
}

/// Which outputs of one step are written.
#[derive(Debug, Clone, Copy, Default)]
struct Fill {
    /// The first step of the file (0, or where a split run's file starts).
    from: u64,
    /// The step (`None` before the file's first output).
    step: Option<u64>,
    /// Valve ticks and joint states of that step written.
    valves: usize,
    joints: usize,
}

impl<W: Write + Seek> Writer<W> {
    fn new(recorder: Recorder<W>, status: SharedRecorderStatus) -> Self {
        Writer {
            recorder,
            status,
            last_stamp_ns: 0,
            reported: false,
            terminal: None,
            joints: Vec::new(),
            joint_states: Vec::new(),
            fill: Fill::default(),
            batch: Vec::with_capacity(BATCH),
            loss_declared: false,
            warned: (0, 0),
            next_warn: None,
            steps_run: None,
            split: None,
            seam_at: None,
            held: Vec::new(),
        }
    }

    /// Drain, write and flush until `stop` is set and the queues are empty (or every sink is
    /// gone), then finalize.
    fn run(mut self, rx: &RecordReceivers, stop: &AtomicBool, log: &mut Log) {
        let mut next_status = Instant::now();
        loop {
            // Read before draining: whatever the loop queued before it stopped is taken.
            let stopping = stop.load(Ordering::Acquire);
            let now = Instant::now();
            let (got, gone) = self.pass(rx, now, log);
            if (stopping && got == 0) || gone {
                break;
            }
            if now >= next_status {
                self.refresh_status();
                next_status = now + STATUS_EVERY;
            }
            if got == 0 {
                // No wake-up per event, and the loop's `offer` never has to wake this thread;
                // `finish` does, at the shutdown.
                std::thread::park_timeout(POLL);
            }
        }
        self.finish(rx, log);
    }

    /// Write what is queued (up to [`BATCH`] outputs and every input queued by then), flush
    /// if due, log drops and a new write failure. Returns the number of events taken and
    /// whether every sink is gone.
    fn pass(&mut self, rx: &RecordReceivers, now: Instant, log: &mut Log) -> (usize, bool) {
        let mut batch = std::mem::take(&mut self.batch);
        let outputs_gone = take(&rx.outputs, BATCH, &mut batch);
        let lost_from = rx.inputs_lost_from();
        let mut got = batch.len();
        let inputs_gone = loop {
            match rx.inputs.try_recv() {
                Ok(r) => {
                    self.input(r);
                    got += 1;
                }
                Err(TryRecvError::Empty) => break false,
                Err(TryRecvError::Disconnected) => break true,
            }
        };
        if let (Some(step), false) = (lost_from, self.loss_declared) {
            self.recorder.inputs_lost(step, self.last_stamp_ns);
            self.loss_declared = true;
            let message = format!(
                "the record input queue overflowed: inputs lost from step {step}; {} replays up \
                 to there",
                self.recorder.path().display()
            );
            log(LogLevel::Error, &format!("recording: {message}"));
            self.set_status(Level::Error, message);
        }
        for r in batch.drain(..) {
            self.output(r);
        }
        self.batch = batch;
        self.recorder.poll(now);
        self.rotate_if_due(log);
        self.warn_drops(rx, now, log);
        if let (false, Some(e)) = (self.reported, self.recorder.error()) {
            let message = format!(
                "write failed, recording stopped (the simulation goes on): {}; {} is readable \
                 up to the failure",
                with_causes(e),
                self.recorder.path().display()
            );
            log(LogLevel::Error, &format!("recording: {message}"));
            self.set_status(Level::Error, message);
            self.reported = true;
        }
        (got, outputs_gone && inputs_gone)
    }

    /// Logs the outputs dropped since the last warning, at most once per [`WARN_EVERY`].
    fn warn_drops(&mut self, rx: &RecordReceivers, now: Instant, log: &mut Log) {
        if self.next_warn.is_some_and(|t| now < t) {
            return;
        }
        let (outputs, inputs) = rx.dropped();
        let new = outputs - self.warned.0;
        if new == 0 {
            return;
        }
        log(
            LogLevel::Warn,
            &format!(
                "recording: the recording thread fell behind: {new} tick outputs not recorded \
                 since the last report ({outputs} in all, {inputs} inputs lost); replay \
                 re-simulates through them"
            ),
        );
        self.warned = (outputs, inputs);
        self.next_warn = Some(now + WARN_EVERY);
    }

    /// An input: written at once.
    fn input(&mut self, r: Routed) {
        if r.event.is_output() {
            return self.output(r);
        }
        if self.seam_at.is_some() {
            return self.held.push(r);
        }
        let (valve, step) = (r.valve.unwrap_or(0), r.step);
        match r.event {
            Event::Tick(_) | Event::Joint(_) => {}
            Event::Command(c) if c.array => {} // Recorded as its array.
            Event::Setpoint(s) => {
                let times = (
                    s.receive_time.to_nanos(),
                    s.source_time.map_or(0, |t| t.to_nanos()),
                );
                let ev = match s.setpoint {
                    Setpoint::Pressure { valve, pa } => {
                        SetpointEvent::pressure(step, times, valve as u32, pa)
                    }
                    Setpoint::Target { joint, target } => {
                        SetpointEvent::target(step, times, joint as u32, &target)
                    }
                };
                self.recorder.setpoint(&ev);
            }
            Event::Command(c) => self.recorder.valve_command(
                valve,
                &CommandRecord {
                    step,
                    receive_time_ns: c.receive_time.to_nanos(),
                    source_time_ns: c.source_time.map_or(0, |t| t.to_nanos()),
                    voltage: c.value,
                    origin: CommandOrigin::Topic,
                },
            ),
            Event::CommandArray {
                receive_time,
                source_time,
                values,
                ..
            } => self.recorder.command_voltages(
                &CommandRecord {
                    step,
                    receive_time_ns: receive_time.to_nanos(),
                    source_time_ns: source_time.map_or(0, |t| t.to_nanos()),
                    voltage: f64::NAN,
                    origin: CommandOrigin::Topic,
                },
                &values,
            ),
            Event::ParamChange(p) => self.parameter(step, p),
            Event::WatchdogTrip {
                failsafe_voltage, ..
            } => self.recorder.valve_command(
                valve,
                &CommandRecord {
                    step,
                    receive_time_ns: self.last_stamp_ns,
                    source_time_ns: 0,
                    voltage: failsafe_voltage,
                    origin: CommandOrigin::Watchdog,
                },
            ),
            Event::Reset { .. } => self.recorder.reset(step, self.last_stamp_ns),
            Event::Stopped { .. } => self.steps_run = Some(step),
            Event::Seam { .. } if self.split.is_some() => self.seam_at = Some(step),
            Event::Seam { .. } => {}
        }
    }

    /// A split run: every output before the seam is written, the next file takes over from
    /// the state the loop handed over, the inputs held since the seam go to it.
    fn rotate_at_seam(&mut self) {
        let Some(step) = self.seam_at.take() else {
            return;
        };
        // What the file lacks up to the seam is declared in it.
        self.declare_gap(step);
        if let Some(s) = self.split.as_mut() {
            s.at_seam(&mut self.recorder, step, self.last_stamp_ns);
        }
        self.fill = Fill {
            from: step,
            ..Fill::default()
        };
        for r in std::mem::take(&mut self.held) {
            self.input(r);
        }
    }

    /// A split run: asks the loop for its state when the file is full; logs what the split
    /// did (`super::seam`).
    fn rotate_if_due(&mut self, log: &mut Log) {
        let Some(s) = self.split.as_mut() else {
            return;
        };
        s.request_if_due(self.last_stamp_ns, self.recorder.stats().bytes);
        for (level, message) in s.take_notes() {
            log(level, &format!("recording: {message}"));
        }
    }

    /// An output: its step's first output declares the steps before it whose outputs are
    /// missing or incomplete.
    fn output(&mut self, r: Routed) {
        if !r.event.is_output() {
            return self.input(r);
        }
        if self.seam_at.is_some_and(|seam| r.step >= seam) {
            self.rotate_at_seam();
        }
        let (valve, step) = (r.valve.unwrap_or(0), r.step);
        if self.fill.step != Some(step) {
            self.declare_gap(step);
            self.fill = Fill {
                from: self.fill.from,
                step: Some(step),
                valves: 0,
                joints: 0,
            };
        }
        match r.event {
            Event::Tick(t) => self.tick(valve, step, t.output, t.stamp.to_nanos()),
            Event::Joint(j) => {
                let Some(slot) = self.joint_states.get_mut(j.joint) else {
                    return;
                };
                *slot = j.state;
                self.fill.joints += 1;
                if self.fill.joints == self.joint_states.len() {
                    (self.recorder).joint_states(step, &self.joint_states, j.stamp.to_nanos());
                }
            }
            _ => {}
        }
    }

    /// Declares the steps from the last complete one up to `next` (exclusive) as not (fully)
    /// recorded.
    fn declare_gap(&mut self, next: u64) {
        let valves = self.terminal.as_ref().map_or(1, |t| t.outs.len());
        let start = match self.fill.step {
            None => self.fill.from,
            Some(s) if self.fill.valves < valves || self.fill.joints < self.joint_states.len() => s,
            Some(s) => s + 1,
        };
        if start < next {
            self.recorder.gap(start, next - start, self.last_stamp_ns);
        }
    }

    /// One valve's output tick of `step`; a terminal's `states` once every valve of the step
    /// is in.
    fn tick(&mut self, valve: usize, step: u64, out: Output, stamp_ns: i64) {
        self.last_stamp_ns = stamp_ns;
        self.fill.valves += 1;
        let Some(t) = self.terminal.as_mut() else {
            return self.recorder.tick(step, &out, stamp_ns);
        };
        if super::publish::per_valve_due(t.every, out.tick) {
            self.recorder.valve_tick(valve, step, &out, stamp_ns);
        }
        if let Some(slot) = t.outs.get_mut(valve) {
            *slot = out;
        }
        if self.fill.valves == t.outs.len() {
            self.recorder.states(step, &t.outs, stamp_ns);
        }
    }

    /// A parameter change: a terminal's `valve.name` goes to that valve's schedule as `name`,
    /// a joint's `joint.name` to its first valve's; a terminal's node-wide parameters
    /// (`real_time_factor`) leave the model alone and are not scheduled.
    fn parameter(&mut self, step: u64, p: super::sink::ParamChangeEvent) {
        let v = p.value;
        let Some(t) = &self.terminal else {
            return self
                .recorder
                .parameter(step, self.last_stamp_ns, &p.name, &v);
        };
        let Some((valve, name)) = p.name.split_once('.') else {
            return;
        };
        let joint = self.joints.iter().find(|(j, _)| j == valve);
        let at = t.names.iter().position(|n| n == valve);
        if let Some(i) = at.or(joint.map(|j| j.1)) {
            self.recorder
                .valve_parameter(i, step, self.last_stamp_ns, name, &v);
        }
    }

    fn set_status(&self, level: Level, message: String) {
        if let Ok(mut s) = self.status.lock() {
            *s = RecorderStatus { level, message };
        }
    }

    /// What is written so far (a write failure's or a loss of inputs' status stays until the
    /// end).
    fn refresh_status(&self) {
        if self.reported || self.loss_declared {
            return;
        }
        let s = self.recorder.stats();
        self.set_status(
            Level::Ok,
            format!(
                "recording to {}: {} ticks, {} messages, {} bytes",
                s.path.display(),
                s.ticks_written,
                s.messages_written,
                s.bytes
            ),
        );
    }

    /// Declare the steps the loop ran past the last complete one, count the drops, finalize
    /// the file; a failure not logged yet is logged now.
    fn finish(mut self, rx: &RecordReceivers, log: &mut Log) {
        // A seam with nothing after it but the stop ends no file.
        if let Some(seam) = self.seam_at {
            let only_stop = (self.held.iter())
                .all(|r| matches!(r.event, Event::Stopped { .. }) && r.step <= seam);
            if only_stop {
                self.seam_at = None;
                std::mem::take(&mut self.held)
                    .into_iter()
                    .for_each(|r| self.input(r));
            }
            self.rotate_at_seam();
        }
        if let Some(n) = self.steps_run {
            self.declare_gap(n);
        }
        let (outputs, inputs) = rx.dropped();
        self.recorder.set_dropped_upstream(outputs + inputs, inputs);
        let path = self.recorder.path().display().to_string();
        let (status, reported) = (self.status.clone(), self.reported);
        let (level, message) = match self.recorder.finish() {
            Ok(_) => (Level::Ok, format!("finalized {path}")),
            Err(e) => {
                let message = format!("{path}: {}", with_causes(&e));
                if !reported {
                    log(LogLevel::Error, &format!("recording: {message}"));
                }
                (Level::Error, message)
            }
        };
        if let Ok(mut s) = status.lock() {
            *s = RecorderStatus { level, message };
        };
    }
}

#[cfg(test)]
mod tests;
