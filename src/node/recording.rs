//! Recording of the ROS node: the node's shell around the record layer's [`Recorder`].
//!
//! The real-time loop offers its events to the bounded record [`Sink`] without ever waiting
//! (what does not fit is dropped and counted: [`Sink::dropped`], shown in `/diagnostics` and
//! written to the final metadata record as `dropped_upstream`). That sink is the only queue: one
//! recording thread drains it, maps output ticks (which restart at 1 after a reset) to the
//! recording's monotonic step numbers, writes them, lets the recorder close the chunk and
//! `fdatasync` every 0.5 s ([`Recorder::poll`]), and keeps the status `/diagnostics` shows.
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
use super::sink::{Event, Level, RecorderStatus, Routed, SharedRecorderStatus, Sink, SinkReceiver};

/// Events the node's record sink holds (about 8 s at 1 kHz).
pub const NODE_QUEUE: usize = 8192;

/// How long the recording thread sleeps when the sink is empty: 40 wake-ups a second, while the
/// sink holds 8 s of a 1 kHz run.
pub const POLL: Duration = Duration::from_millis(25);

/// How often the status shown in `/diagnostics` is refreshed.
const STATUS_EVERY: Duration = Duration::from_millis(500);

/// The recording of a node run, created (file open, run metadata written) before the node joins
/// the network, so that an unwritable directory is a start-up error (exit 2).
pub struct Recording {
    /// The sink the real-time loop records through ([`super::sink::Sinks::record`]).
    pub sink: Sink<Routed>,
    /// The recorder's health, for `/diagnostics`.
    pub status: SharedRecorderStatus,
    rx: SinkReceiver<Routed>,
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
        let (sink, rx) = Sink::bounded(NODE_QUEUE);
        let joints = config.actuated().map(|j| (j.name.clone(), j.valves[0]));
        Ok(Recording {
            sink,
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
            sink,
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
                    w.run(&rx, &sink, &stop, &mut |s, m| log.log(s, m))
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
        self.thread.join()
    }
}

/// Where the recording thread logs: `(severity, message)`.
type Log<'a> = dyn FnMut(LogLevel, &str) + 'a;

/// The recording thread's state.
struct Writer<W: Write + Seek> {
    recorder: Recorder<W>,
    status: SharedRecorderStatus,
    /// Steps completed before the last reset (output ticks restart at 1 after a reset).
    base: u64,
    last_stamp_ns: i64,
    /// Whether the write failure has been logged.
    reported: bool,
    /// Terminal mode.
    terminal: Option<TerminalState>,
    /// The actuated joints' names and first valves, and the states of the tick being assembled.
    joints: Vec<(String, usize)>,
    joint_states: Vec<JointState>,
    /// A split run's side of the recording thread.
    split: Option<NodeSplit<W>>,
}

impl<W: Write + Seek> Writer<W> {
    fn new(recorder: Recorder<W>, status: SharedRecorderStatus) -> Self {
        Writer {
            recorder,
            status,
            base: 0,
            last_stamp_ns: 0,
            reported: false,
            terminal: None,
            joints: Vec::new(),
            joint_states: Vec::new(),
            split: None,
        }
    }

    /// Drain, write and flush until `stop` is set and the sink is empty (or every sink is
    /// gone), then finalize.
    fn run(
        mut self,
        rx: &SinkReceiver<Routed>,
        sink: &Sink<Routed>,
        stop: &AtomicBool,
        log: &mut Log,
    ) {
        let mut next_status = Instant::now();
        loop {
            // Read before draining: whatever the loop queued before it stopped is taken.
            let stopping = stop.load(Ordering::Acquire);
            let now = Instant::now();
            let (got, gone) = self.pass(rx, now, log);
            if stopping || gone {
                break;
            }
            if now >= next_status {
                self.refresh_status();
                next_status = now + STATUS_EVERY;
            }
            if got == 0 {
                // No wake-up per event, and the loop's `offer` never has to wake this thread.
                std::thread::sleep(POLL);
            }
        }
        self.recorder.set_dropped_upstream(sink.dropped());
        self.finish(log);
    }

    /// Write everything queued, flush if due and log a new write failure. Returns the number
    /// of events taken and whether every sink is gone.
    fn pass(&mut self, rx: &SinkReceiver<Routed>, now: Instant, log: &mut Log) -> (usize, bool) {
        let mut got = 0;
        let gone = loop {
            match rx.try_recv() {
                Ok(r) => {
                    self.event(r.valve.unwrap_or(0), r.event);
                    got += 1;
                }
                Err(TryRecvError::Empty) => break false,
                Err(TryRecvError::Disconnected) => break true,
            }
        };
        self.recorder.poll(now);
        self.rotate_if_due(log);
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
        (got, gone)
    }

    fn step(&self, tick: u64) -> u64 {
        self.base + tick.saturating_sub(1)
    }

    /// Records `e` of valve `valve` (0 for the bank's events).
    fn event(&mut self, valve: usize, e: Event) {
        match e {
            Event::Tick(t) => self.tick(valve, t.output, t.stamp.to_nanos()),
            Event::Joint(j) => {
                let Some(slot) = self.joint_states.get_mut(j.joint) else {
                    return;
                };
                *slot = j.state;
                if j.joint + 1 == self.joint_states.len() {
                    let step = self.step(j.tick);
                    (self.recorder).joint_states(step, &self.joint_states, j.stamp.to_nanos());
                }
            }
            Event::Command(c) if c.array => {} // Recorded as its array.
            Event::Command(c) => self.recorder.valve_command(
                valve,
                &CommandRecord {
                    step: self.step(c.effective_tick),
                    receive_time_ns: c.receive_time.to_nanos(),
                    source_time_ns: c.source_time.map_or(0, |t| t.to_nanos()),
                    voltage: c.value,
                    origin: CommandOrigin::Topic,
                },
            ),
            Event::CommandArray {
                receive_time,
                source_time,
                effective_tick,
                values,
            } => self.recorder.command_voltages(
                &CommandRecord {
                    step: self.step(effective_tick),
                    receive_time_ns: receive_time.to_nanos(),
                    source_time_ns: source_time.map_or(0, |t| t.to_nanos()),
                    voltage: f64::NAN,
                    origin: CommandOrigin::Topic,
                },
                &values,
            ),
            Event::ParamChange(p) => self.parameter(p),
            Event::WatchdogTrip {
                effective_tick,
                failsafe_voltage,
            } => self.recorder.valve_command(
                valve,
                &CommandRecord {
                    step: self.step(effective_tick),
                    receive_time_ns: self.last_stamp_ns,
                    source_time_ns: 0,
                    voltage: failsafe_voltage,
                    origin: CommandOrigin::Watchdog,
                },
            ),
            Event::Reset { after_tick } => {
                let step = self.base + after_tick;
                self.recorder.reset(step, self.last_stamp_ns);
                self.base = step;
            }
            Event::Seam { after_tick } => {
                if let Some(s) = self.split.as_mut() {
                    s.at_seam(
                        &mut self.recorder,
                        self.base + after_tick,
                        self.last_stamp_ns,
                    );
                }
            }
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

    /// One valve's output tick; a terminal's `states` once its last valve is in.
    fn tick(&mut self, valve: usize, out: Output, stamp_ns: i64) {
        self.last_stamp_ns = stamp_ns;
        let step = self.step(out.tick);
        let Some(t) = self.terminal.as_mut() else {
            return self.recorder.tick(step, &out, stamp_ns);
        };
        if super::publish::per_valve_due(t.every, out.tick) {
            self.recorder.valve_tick(valve, step, &out, stamp_ns);
        }
        if let Some(slot) = t.outs.get_mut(valve) {
            *slot = out;
        }
        if valve + 1 == t.outs.len() {
            self.recorder.states(step, &t.outs, stamp_ns);
        }
    }

    /// A parameter change: a terminal's `valve.name` goes to that valve's schedule as `name`,
    /// a joint's `joint.name` to its first valve's; a terminal's node-wide parameters
    /// (`real_time_factor`) leave the model alone and are not scheduled.
    fn parameter(&mut self, p: super::sink::ParamChangeEvent) {
        let v = p.value;
        let step = self.step(p.effective_tick);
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

    /// What is written so far (a write failure's status stays until the end).
    fn refresh_status(&self) {
        if self.reported {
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

    /// Finalize the file; a failure not logged yet is logged now.
    fn finish(self, log: &mut Log) {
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
    use crate::node::sink::TickEvent;
    use crate::record::recorder::testing::on_full_disk;

    /// Offer output ticks `first..first + n`, 1 ms apart.
    fn offer_ticks(sink: &Sink<Routed>, first: u64, n: u64) {
        for tick in first..first + n {
            let output = Output {
                tick,
                ..Output::default()
            };
            let stamp = Time::from_nanos(tick as i64 * 1_000_000);
            sink.offer(Routed {
                valve: Some(0),
                event: Event::Tick(TickEvent { output, stamp }),
            });
        }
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
        let (sink, rx) = Sink::bounded(1024);
        let mut logged = Vec::new();
        let mut log = |s: LogLevel, m: &str| logged.push((s, m.to_string()));
        let t0 = Instant::now();
        for pass in 0..4u64 {
            offer_ticks(&sink, pass * 1000 + 1, 1000);
            w.pass(&rx, t0 + Duration::from_secs(pass), &mut log);
        }
        assert_eq!(sink.dropped(), 0);
        w.finish(&mut log);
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
        let (sink, rx) = Sink::bounded(64);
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
            sink.offer(Routed { valve, event });
        }
        w.run(&rx, &sink, &AtomicBool::new(true), &mut |_, m| {
            panic!("{m}")
        });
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
        let (sink, rx) = Sink::bounded(1024);
        offer_ticks(&sink, 1, 500);
        let mut logged = Vec::new();
        w.run(&rx, &sink, &AtomicBool::new(true), &mut |s, m| {
            logged.push((s, m.to_string()))
        });
        assert!(logged.is_empty(), "{logged:?}");
        let s = status.lock().unwrap().clone();
        assert_eq!((s.level, s.message), (Level::Ok, "finalized x.mcap".into()));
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
        let (sink, rx) = Sink::bounded(1024);
        let mut log = |_: LogLevel, _: &str| {};
        offer_ticks(&sink, 1, 1);
        w.pass(&rx, Instant::now(), &mut log);
        offer_ticks(&sink, 2, 14);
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
        offer_ticks(&sink, 16, 1);
        assert!(seam.offer(&bank), "asked for");
        let event = Event::Seam { after_tick: 16 };
        sink.offer(Routed { valve: None, event });
        offer_ticks(&sink, 17, 4);
        w.run(&rx, &sink, &AtomicBool::new(true), &mut log);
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
}
