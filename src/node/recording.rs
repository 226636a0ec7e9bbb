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
    TopicNames, ValveRun,
};

use ros2_client::ros2::LogLevel;

use super::log::Logger;
use super::params::Config;
use super::seam::{NodeSplit, Seam};
use super::sink::{
    Event, Level, RecordReceivers, RecordSinks, RecorderStatus, Routed, SharedRecorderStatus,
    SinkReceiver,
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
mod tests {
    use super::*;
    use crate::model::Output;
    use crate::msgs::Time;
    use crate::node::sink::{Sinks, TickEvent};
    use crate::record::recorder::testing::on_full_disk;

    /// Offer output ticks `first..first + n`, 1 ms apart.
    fn offer_ticks(sinks: &mut Sinks, first: u64, n: u64) {
        for tick in first..first + n {
            let output = Output {
                tick,
                ..Output::default()
            };
            let stamp = Time::from_nanos(tick as i64 * 1_000_000);
            sinks.emit(Some(0), Event::Tick(TickEvent { output, stamp }), false);
        }
    }

    /// Record queues of these sizes, and the loop's end of them.
    fn queues(inputs: usize, outputs: usize) -> (Sinks, RecordReceivers) {
        let (sinks, rx) = RecordSinks::bounded(inputs, outputs);
        (Sinks::new(None, Some(sinks)), rx)
    }

    fn status() -> SharedRecorderStatus {
        Arc::new(Mutex::new(RecorderStatus {
            level: Level::Ok,
            message: String::new(),
        }))
    }

    /// The bug: with a full disk the node said nothing on the console; only `/diagnostics`
    /// showed the failure.
    #[test]
    fn a_full_disk_is_logged_once_at_error_not_only_shown_in_diagnostics() {
        let status = status();
        let mut w = Writer::new(on_full_disk(20_000).unwrap(), status.clone());
        let (mut sinks, rx) = queues(16, 1024);
        let mut logged = Vec::new();
        let mut log = |s: LogLevel, m: &str| logged.push((s, m.to_string()));
        let t0 = Instant::now();
        for pass in 0..4u64 {
            offer_ticks(&mut sinks, pass * 1000 + 1, 1000);
            w.pass(&rx, t0 + Duration::from_secs(pass), &mut log);
        }
        assert_eq!(rx.dropped(), (0, 0));
        w.finish(&rx, &mut log);
        assert_eq!(logged.len(), 1, "{logged:?}");
        let (severity, message) = &logged[0];
        assert_eq!(*severity, LogLevel::Error);
        assert!(
            message.contains("write failed") && message.contains("disk full"),
            "{message}"
        );
        let s = status.lock().unwrap().clone();
        assert_eq!(s.level, Level::Error, "{}", s.message);
    }

    /// A terminal's joint: `elbow.load_torque` goes to the schedule of the joint's first valve
    /// (`flexor`, not `wrist` before it) as `load_torque`; the joint's tick is one
    /// `joint_states` message.
    #[test]
    fn a_terminal_joint_parameter_goes_to_its_first_valve_and_its_ticks_to_joint_states() {
        use crate::model::{ParamValue, ValveParams};
        use crate::node::sink::{JointEvent, ParamChangeEvent};
        use crate::record::reader::Reader;
        use crate::record::ScheduleEvent;
        use mcap::records::Record;

        let dir = std::env::temp_dir().join(format!("valve_sim_writer_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
        let names = ["wrist", "flexor", "extensor"];
        let mut info = RunInfo::simulate_terminal(
            names.iter().map(|n| (n.to_string(), p.clone())).collect(),
            BTreeMap::new(),
        );
        info.joints = Some(Joints {
            topic: "/joint_states".into(),
            joints: vec![crate::record::JointRun {
                name: "elbow".into(),
                actuator: "muscle_pair".into(),
                preset: None,
                valves: vec![1, 2],
                params: Vec::new(),
            }],
        });
        let opts = RecordOptions {
            dir: dir.clone(),
            file_name: Some("j.mcap".into()),
            sync: false,
            ..RecordOptions::default()
        };
        let mut w = Writer::new(Recorder::create(&opts, &info).unwrap(), status());
        w.terminal = Some(TerminalState {
            names: names.map(String::from).to_vec(),
            every: 0,
            outs: vec![Output::default(); 3],
        });
        (w.joints, w.joint_states) = (vec![("elbow".into(), 1)], vec![JointState::default()]);
        let (mut sinks, rx) = queues(64, 64);
        let stamp = Time::from_nanos(1_000_000);
        let change = ParamChangeEvent {
            effective_tick: 1,
            name: "elbow.load_torque".into(),
            value: ParamValue::F64(1.5),
        };
        let mut events = vec![(None, Event::ParamChange(change))];
        for valve in 0..3 {
            let output = Output {
                tick: 1,
                ..Output::default()
            };
            let tick = Event::Tick(crate::node::sink::TickEvent { output, stamp });
            events.push((Some(valve), tick));
        }
        let state = JointState {
            position: 0.25,
            ..JointState::default()
        };
        let joint = JointEvent {
            joint: 0,
            tick: 1,
            stamp,
            state,
        };
        events.push((None, Event::Joint(joint)));
        for (valve, event) in events {
            sinks.emit(valve, event, false);
        }
        w.run(&rx, &AtomicBool::new(true), &mut |_, m| panic!("{m}"));
        let mut r = Reader::open(&dir.join("j.mcap")).unwrap();
        let (mut topics, mut got) = (BTreeMap::new(), Vec::new());
        while let Some(rec) = r.next_record().unwrap() {
            match rec {
                Record::Channel(c) => {
                    topics.insert(c.id, c.topic);
                }
                Record::Message { header, data } => {
                    got.push((topics[&header.channel_id].clone(), data.into_owned()))
                }
                _ => {}
            }
        }
        let of = |t: &str| {
            got.iter()
                .filter(|(topic, _)| topic == t)
                .collect::<Vec<_>>()
        };
        let (schedule, wrist) = (
            of("/valve_sim/flexor/replay_schedule"),
            of("/valve_sim/wrist/replay_schedule"),
        );
        assert_eq!((schedule.len(), wrist.len()), (1, 0), "{got:?}");
        let ev: ScheduleEvent = crate::record::cdr::decode(&schedule[0].1).unwrap();
        assert_eq!(ev.parameter_name, "load_torque");
        assert_eq!(
            (ev.step, ev.parameter_value()),
            (0, Some(ParamValue::F64(1.5)))
        );
        let js = of("/joint_states");
        assert_eq!(js.len(), 1);
        let m: crate::msgs::JointState = crate::record::cdr::decode(&js[0].1).unwrap();
        assert_eq!(
            (m.name, m.position),
            (vec!["elbow".to_string()], vec![0.25])
        );
        assert_eq!(m.header.stamp, stamp);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_healthy_recording_logs_nothing_and_ends_finalized() {
        let status = status();
        let w = Writer::new(on_full_disk(u64::MAX).unwrap(), status.clone());
        let (mut sinks, rx) = queues(16, 1024);
        offer_ticks(&mut sinks, 1, 500);
        let mut logged = Vec::new();
        w.run(&rx, &AtomicBool::new(true), &mut |s, m| {
            logged.push((s, m.to_string()))
        });
        assert!(logged.is_empty(), "{logged:?}");
        let s = status.lock().unwrap().clone();
        assert_eq!((s.level, s.message), (Level::Ok, "finalized x.mcap".into()));
    }

    /// A lock-step loop on one valve recording through queues of `inputs` and `outputs`
    /// events that drop what does not fit, as a timed loop's do; the writer takes nothing until
    /// the test calls [`Writer::pass`]: a stalled recording thread, deterministically.
    struct Starved {
        control: std::sync::mpsc::SyncSender<crate::node::rt::Control>,
        stop: Arc<AtomicBool>,
        thread: JoinHandle<()>,
        rx: RecordReceivers,
        writer: Writer<crate::record::recorder::SyncedFile>,
        path: std::path::PathBuf,
        /// A split run's seam (the run splits only when the test asks for it).
        seam: Option<Arc<Seam>>,
    }

    impl Starved {
        /// One unnamed valve (`valves` `[""]`) or a terminal of `valves`.
        fn new(name: &str, valves: &[&str], inputs: usize, outputs: usize) -> Self {
            Self::with(name, valves, (inputs, outputs), false)
        }

        /// As [`Starved::new`]; `split`: a split run, which splits at [`Starved::split`].
        fn with(
            name: &str,
            valves: &[&str],
            (inputs, outputs): (usize, usize),
            split: bool,
        ) -> Self {
            use crate::node::rt::core::tests::{bank, core_of};
            use crate::node::rt::{ClockMode, Loop, OsRequests, Wiring};
            let spec = bank(valves, |_, _| {}, Vec::new());
            let settings = core_of(&spec, ClockMode::Lockstep, |_| {})
                .settings()
                .clone();
            let (sinks, rx) = RecordSinks::bounded(inputs, outputs);
            let (control, control_rx) = std::sync::mpsc::sync_channel(16);
            let (notices, _) = crate::node::sink::Sink::bounded(16);
            let stop = Arc::new(AtomicBool::new(false));
            let wiring = Wiring {
                sinks: Sinks::new(None, Some(sinks)),
                stats: Arc::default(),
                control: control_rx,
                notices,
                stop: stop.clone(),
                seam: None,
            };
            let dir = std::env::temp_dir().join(format!("valve_sim_{name}_{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            let opts = RecordOptions {
                dir: dir.clone(),
                file_name: Some("run.mcap".into()),
                sync: false,
                ..RecordOptions::default()
            };
            let mut info = crate::record::recorder::testing::info();
            let names: Vec<String> = valves.iter().map(|v| v.to_string()).collect();
            if valves != [""] {
                let params = info.valves[0].params.clone();
                let valves = names.iter().map(|n| (n.clone(), params.clone()));
                info = RunInfo::simulate_terminal(valves.collect(), BTreeMap::new());
            }
            let (recorder, split) = match split {
                false => (Recorder::create(&opts, &info).unwrap(), None),
                true => {
                    let never = crate::record::split::SplitPolicy::new(1e5, 0).unwrap();
                    let name = ("run.mcap", never);
                    let (s, r) = NodeSplit::start(&opts, &info, name, Recorder::create).unwrap();
                    (r, Some(s))
                }
            };
            let seam = split.as_ref().map(NodeSplit::seam);
            let wiring = Wiring {
                seam: seam.clone(),
                ..wiring
            };
            let l = Loop::new(&spec, settings, OsRequests::default(), wiring).dropping();
            let thread = std::thread::spawn(move || l.run());
            let mut writer = Writer::new(recorder, status());
            writer.split = split;
            if valves != [""] {
                writer.terminal = Some(TerminalState {
                    outs: vec![Output::default(); names.len()],
                    names,
                    every: 0,
                });
            }
            Starved {
                control,
                stop,
                thread,
                rx,
                writer,
                path: dir.join("run.mcap"),
                seam,
            }
        }

        /// A split run: the file in progress ends after the loop's next step.
        fn split(&self) {
            self.seam.as_ref().expect("a split run").request();
        }

        /// `~/step`: `ticks` ticks at `command` (NaN keeps the setpoint).
        fn step(&self, command: f64, ticks: u32) {
            let (reply, done) = tokio::sync::oneshot::channel();
            let step = crate::node::rt::Control::Step {
                command,
                ticks,
                reply,
            };
            self.control.send(step).unwrap();
            done.blocking_recv().unwrap().unwrap();
        }

        fn reset(&self) {
            let (reply, done) = tokio::sync::oneshot::channel();
            let reset = crate::node::rt::Control::Reset(reply);
            self.control.send(reset).unwrap();
            done.blocking_recv().unwrap();
        }

        /// One pass of the recording thread at `at`, logging into `log`.
        fn pass(&mut self, at: Instant, log: &mut Vec<(LogLevel, String)>) {
            let mut log = |s: LogLevel, m: &str| log.push((s, m.to_string()));
            while self.writer.pass(&self.rx, at, &mut log).0 > 0 {}
        }

        /// Stops the loop, writes the rest, finalizes the file and replays it.
        fn replay(self, log: &mut Vec<(LogLevel, String)>) -> crate::record::verify::Outcome {
            let path = self.finish(log);
            let outcome = crate::record::verify::verify(&path, false).unwrap();
            std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
            outcome
        }

        /// [`Starved::replay`] of a split run: its directory, every seam checked.
        fn replay_run(
            self,
            log: &mut Vec<(LogLevel, String)>,
        ) -> crate::record::verify::run_set::RunOutcome {
            use crate::record::verify::run_set::{files_of, verify_run};
            let dir = self.finish(log).with_extension("");
            let outcome = verify_run(&files_of(&dir).unwrap(), true, false).unwrap();
            std::fs::remove_dir_all(dir.parent().unwrap()).unwrap();
            outcome
        }

        /// Stops the loop, writes the rest and finalizes the file: its path.
        fn finish(self, log: &mut Vec<(LogLevel, String)>) -> std::path::PathBuf {
            self.stop.store(true, Ordering::Release);
            drop(self.control);
            self.thread.join().unwrap();
            let mut log = |s: LogLevel, m: &str| log.push((s, m.to_string()));
            self.writer.run(&self.rx, &AtomicBool::new(true), &mut log);
            self.path
        }
    }

    /// The bug: a CPU-starved node dropped ticks and commands from one record queue alike;
    /// replay called the file corrupt ("a message claims model step 38999, but the file
    /// holds at most 37816 ticks") and nothing said so while it happened.
    #[test]
    fn a_starved_recording_thread_thins_ticks_declares_them_and_the_run_replays() {
        let mut run = Starved::new("thinned", &[""], INPUT_QUEUE, 64);
        let (t0, mut log) = (Instant::now(), Vec::new());
        run.step(7.5, 50);
        run.pass(t0, &mut log);
        // Stalled: 300 ticks and three commands for a queue of 64 outputs.
        run.step(2.0, 100);
        run.step(8.0, 100);
        run.step(f64::NAN, 100);
        run.pass(t0 + Duration::from_millis(100), &mut log);
        run.reset();
        run.step(6.0, 300);
        run.pass(t0 + Duration::from_millis(200), &mut log);
        run.step(3.0, 80);
        run.pass(t0 + Duration::from_secs(2), &mut log);
        let (outputs_dropped, inputs_lost) = run.rx.dropped();
        assert_eq!(inputs_lost, 0);
        assert!(outputs_dropped > 400, "{outputs_dropped} dropped");
        let warnings: Vec<_> = log.iter().filter(|(s, _)| *s == LogLevel::Warn).collect();
        assert_eq!(warnings.len(), 2, "once a second while it happens: {log:?}");
        assert!(
            warnings[0].1.contains("tick outputs not recorded"),
            "{log:?}"
        );
        let crate::record::verify::Outcome::Identical(r) = run.replay(&mut log) else {
            panic!("not identical: {log:?}");
        };
        // Every step not in the file is declared, the last 16 of the 730 too (the final 80
        // ticks met a queue of 64): replay re-simulates through them to the end.
        assert_eq!(r.ticks_not_recorded, outputs_dropped);
        assert_eq!(r.steps, 730);
        assert_eq!(r.commands_applied, 5);
        assert_eq!(r.resets, 1);
        assert!(r.messages_checked > 0);
    }

    /// Inputs lost after all: the file says from which step, and replay verifies up to there.
    #[test]
    fn lost_inputs_are_declared_from_their_first_step_and_replay_stops_there() {
        let mut run = Starved::new("lost", &[""], 4, 4096);
        let (t0, mut log) = (Instant::now(), Vec::new());
        run.step(7.5, 10);
        run.pass(t0, &mut log);
        // Stalled: ten commands, a step each, for a queue of four inputs.
        for i in 0..10 {
            run.step(1.0 + f64::from(i) * 0.5, 1);
        }
        run.pass(t0, &mut log);
        run.step(9.0, 20);
        let errors: Vec<_> = log.iter().filter(|(s, _)| *s == LogLevel::Error).collect();
        assert_eq!(errors.len(), 1, "{log:?}");
        assert!(errors[0].1.contains("inputs lost from step 14"), "{log:?}");
        // `/diagnostics` keeps showing it.
        run.writer.refresh_status();
        assert_eq!(run.writer.status.lock().unwrap().level, Level::Error);
        let crate::record::verify::Outcome::InputsLost(r) = run.replay(&mut log) else {
            panic!("inputs were lost: {log:?}");
        };
        // The fifth command of the stall, taking effect before step 10 + 4, was the first lost.
        assert_eq!(r.inputs_lost_from, Some(14));
        assert_eq!(r.steps, 14);
        assert_eq!(r.commands_applied, 5);
        assert!(r.outputs_unchecked > 0);
    }

    /// A terminal's `states` holds every valve of one step: a step the queue cut in the middle
    /// is not written with the last step's outputs of the valves that did not fit.
    #[test]
    fn a_thinned_terminal_writes_states_only_for_whole_steps() {
        let mut run = Starved::new("terminal", &["a", "b", "c"], INPUT_QUEUE, 64);
        let (t0, mut log) = (Instant::now(), Vec::new());
        for (i, v) in [7.5, 2.5, 9.0, 4.0].into_iter().enumerate() {
            run.step(v, 40);
            run.pass(t0 + Duration::from_secs(i as u64), &mut log);
        }
        let (outputs_dropped, _) = run.rx.dropped();
        assert!(outputs_dropped > 0);
        let crate::record::verify::Outcome::Identical(r) = run.replay(&mut log) else {
            panic!("not identical: {log:?}");
        };
        // 64 events a stall: 21 whole steps of three valves, and one valve of the next.
        assert_eq!((r.steps, r.ticks_not_recorded), (160, 4 * 19));
    }

    /// A split run: at the loop's seam event the file in progress is finalized (saying which
    /// file follows) and the next starts at the seam's step, with the state the loop handed
    /// over; the ticks before the seam are in the first file, the ones after in the second.
    #[test]
    fn at_the_seam_event_the_next_file_starts_at_the_seams_step_with_the_loops_state() {
        use crate::model::{Bank, BankSpec, ValveParams, ValveSpec};
        use crate::record::meta::FINAL_METADATA;
        use crate::record::reader::scan;
        use crate::record::split::SplitPolicy;
        use crate::record::start::{Start, CONTINUES, START_STATE};

        let dir = std::env::temp_dir().join(format!("valve_sim_split_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let params = ValveParams::preset("mpye_5_1_8_hf").unwrap();
        let info = RunInfo::simulate(params.clone(), BTreeMap::new());
        let opts = RecordOptions {
            dir: dir.clone(),
            sync: false,
            ..RecordOptions::default()
        };
        let policy = SplitPolicy::new(0.01, 0).unwrap();
        let (split, recorder) =
            NodeSplit::start(&opts, &info, ("r.mcap", policy), Recorder::create).unwrap();
        let seam = split.seam();
        let mut w = Writer::new(recorder, status());
        w.split = Some(split);
        let (mut sinks, rx) = queues(1024, 1024);
        let mut log = |_: LogLevel, _: &str| {};
        offer_ticks(&mut sinks, 1, 1);
        w.pass(&rx, Instant::now(), &mut log);
        offer_ticks(&mut sinks, 2, 14);
        w.pass(&rx, Instant::now(), &mut log);
        // 14 ms of ticks since the first: the file is full, the thread asks for the state.
        let spec = BankSpec::new(
            vec![ValveSpec {
                name: String::new(),
                params,
            }],
            Vec::new(),
        );
        let mut bank = Bank::new(&spec.unwrap());
        (0..16).for_each(|_| bank.step(&mut ()));
        offer_ticks(&mut sinks, 16, 1);
        assert!(seam.offer(&bank), "asked for");
        sinks.emit(None, Event::Seam { after_tick: 16 }, false);
        offer_ticks(&mut sinks, 17, 4);
        w.run(&rx, &AtomicBool::new(true), &mut log);
        let run = dir.join("r");
        let (a, b) = (
            scan(&run.join("r_0.mcap")).unwrap(),
            scan(&run.join("r_1.mcap")).unwrap(),
        );
        let ticks = |s: &crate::record::reader::Scan| s.channels.values().map(|c| c.count).max();
        assert_eq!((ticks(&a), ticks(&b)), (Some(16), Some(4)));
        let next = a.metadata(FINAL_METADATA).unwrap().get(CONTINUES).cloned();
        assert_eq!(next.as_deref(), Some("r_1.mcap"));
        let start = Start::from_metadata(b.metadata(START_STATE).unwrap()).unwrap();
        assert_eq!((start.index, start.first_step), (1, 16));
        let words = |s: &crate::model::BankState| s.valves[0].words();
        assert_eq!(start.state.as_ref().map(words), Some(words(&bank.state())));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The bug: ticks thinned just before a split run's seam were declared in the next file,
    /// from a step before that file's first, and the next file did not replay.
    #[test]
    fn ticks_thinned_before_a_seam_are_declared_in_the_file_they_belong_to() {
        let mut run = Starved::with("seam_gap", &[""], (INPUT_QUEUE, 64), true);
        let (t0, mut log) = (Instant::now(), Vec::new());
        run.step(7.5, 50);
        run.pass(t0, &mut log);
        // Stalled: outputs 114 to 249 do not fit; the seam comes after step 250, and the 30
        // ticks after it do not fit either.
        run.step(2.0, 200);
        run.split();
        run.step(2.0, 30);
        run.pass(t0, &mut log);
        run.step(3.0, 40);
        run.pass(t0, &mut log);
        let crate::record::verify::run_set::RunOutcome::Identical(r) = run.replay_run(&mut log)
        else {
            panic!("not identical: {log:?}");
        };
        let files: Vec<_> = (r.files.iter())
            .map(|(_, f)| (f.ticks_not_recorded, f.steps))
            .collect();
        // File 0: steps 0..251, 114..251 not recorded; file 1: 251..320, 251..280 not.
        assert_eq!(files, vec![(251 - 114, 251), (280 - 251, 320)], "{log:?}");
    }

    /// The bug: a terminal step whose first valves' ticks were dropped got a `states` message
    /// anyway, once its last valve was in, with those valves' outputs of the step before.
    #[test]
    fn a_step_missing_its_first_valve_writes_no_states_and_is_declared() {
        use crate::model::ValveParams;
        use crate::record::reader::Reader;
        use crate::record::ScheduleEvent;
        use mcap::records::Record;

        let dir = std::env::temp_dir().join(format!("valve_sim_cut_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
        let names = ["a", "b", "c"];
        let info = RunInfo::simulate_terminal(
            names.iter().map(|n| (n.to_string(), p.clone())).collect(),
            BTreeMap::new(),
        );
        let opts = RecordOptions {
            dir: dir.clone(),
            file_name: Some("cut.mcap".into()),
            sync: false,
            ..RecordOptions::default()
        };
        let mut w = Writer::new(Recorder::create(&opts, &info).unwrap(), status());
        w.terminal = Some(TerminalState {
            names: names.map(String::from).to_vec(),
            every: 0,
            outs: vec![Output::default(); 3],
        });
        let (mut sinks, rx) = queues(16, 64);
        // Ticks 1 to 3 of valves a, b, c; valve a's tick 2 is the one the queue dropped.
        for tick in 1..=3u64 {
            for valve in 0..3 {
                if (tick, valve) == (2, 0) {
                    continue;
                }
                let output = Output {
                    tick,
                    spool_position: (tick * 10 + valve as u64) as f64,
                    ..Output::default()
                };
                let stamp = Time::from_nanos(tick as i64 * 1_000_000);
                sinks.emit(Some(valve), Event::Tick(TickEvent { output, stamp }), false);
            }
        }
        w.run(&rx, &AtomicBool::new(true), &mut |_, m| panic!("{m}"));
        let mut r = Reader::open(&dir.join("cut.mcap")).unwrap();
        let (mut topics, mut states, mut gaps) = (BTreeMap::new(), Vec::new(), Vec::new());
        while let Some(rec) = r.next_record().unwrap() {
            match rec {
                Record::Channel(c) => {
                    topics.insert(c.id, c.topic);
                }
                Record::Message { header, data } => match topics[&header.channel_id].as_str() {
                    "/states" => {
                        let m: crate::msgs::ValveStateArray =
                            crate::record::cdr::decode(&data).unwrap();
                        let spools: Vec<f64> = m.states.iter().map(|s| s.spool_position).collect();
                        states.push((header.sequence, spools));
                    }
                    t if t.ends_with("/a/replay_schedule") => {
                        let ev: ScheduleEvent = crate::record::cdr::decode(&data).unwrap();
                        gaps.push((ev.kind, ev.step, ev.integer_value));
                    }
                    _ => {}
                },
                _ => {}
            }
        }
        let got: Vec<_> = states.iter().map(|(seq, _)| *seq).collect();
        assert_eq!(got, vec![0, 2], "no states for step 1: {states:?}");
        assert_eq!(states[1].1, vec![30.0, 31.0, 32.0]);
        assert_eq!(gaps, vec![(ScheduleEvent::KIND_GAP, 1, 1)]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
