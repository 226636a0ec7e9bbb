//! The recording thread against real recorders: write failures, terminals and joints, overload
//! (a stalled recording thread, deterministically) and split runs.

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

/// A fresh directory for test `name`'s recording, and options that write `file` there (no
/// fsync).
fn scratch(name: &str, file: &str) -> (std::path::PathBuf, RecordOptions) {
    let dir = std::env::temp_dir().join(format!("valve_sim_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let opts = RecordOptions {
        dir: dir.clone(),
        file_name: Some(file.into()),
        sync: false,
        ..RecordOptions::default()
    };
    (dir, opts)
}

/// A terminal of valves `names` at the default preset: its run metadata, and what the
/// recording thread keeps of it (no per-valve topics).
fn terminal(names: &[&str]) -> (RunInfo, TerminalState) {
    let params = crate::record::recorder::testing::info().valves[0]
        .params
        .clone();
    let valves = names.iter().map(|n| (n.to_string(), params.clone()));
    let info = RunInfo::simulate_terminal(valves.collect(), BTreeMap::new());
    let state = TerminalState {
        names: names.iter().map(|n| n.to_string()).collect(),
        every: 0,
        outs: vec![Output::default(); names.len()],
    };
    (info, state)
}

/// Every message of the recording at `path`, in file order: (topic, MCAP sequence, data).
fn messages(path: &std::path::Path) -> Vec<(String, u32, Vec<u8>)> {
    use crate::record::reader::Reader;
    use mcap::records::Record;
    let mut r = Reader::open(path).unwrap();
    let (mut topics, mut got) = (BTreeMap::new(), Vec::new());
    while let Some(rec) = r.next_record().unwrap() {
        match rec {
            Record::Channel(c) => {
                topics.insert(c.id, c.topic);
            }
            Record::Message { header, data } => {
                let topic = topics[&header.channel_id].clone();
                got.push((topic, header.sequence, data.into_owned()));
            }
            _ => {}
        }
    }
    got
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
    use crate::model::ParamValue;
    use crate::node::sink::{JointEvent, ParamChangeEvent};
    use crate::record::ScheduleEvent;

    let (dir, opts) = scratch("writer", "j.mcap");
    let (mut info, terminal) = terminal(&["wrist", "flexor", "extensor"]);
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
    let mut w = Writer::new(Recorder::create(&opts, &info).unwrap(), status());
    w.terminal = Some(terminal);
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
    let got = messages(&dir.join("j.mcap"));
    let of = |t: &str| {
        (got.iter())
            .filter(|(topic, ..)| topic == t)
            .map(|(_, _, data)| data)
            .collect::<Vec<_>>()
    };
    let (schedule, wrist) = (
        of("/valve_sim/flexor/replay_schedule"),
        of("/valve_sim/wrist/replay_schedule"),
    );
    assert_eq!((schedule.len(), wrist.len()), (1, 0), "{got:?}");
    let ev: ScheduleEvent = crate::record::cdr::decode(schedule[0]).unwrap();
    assert_eq!(ev.parameter_name, "load_torque");
    assert_eq!(
        (ev.step, ev.parameter_value()),
        (0, Some(ParamValue::F64(1.5)))
    );
    let js = of("/joint_states");
    assert_eq!(js.len(), 1);
    let m: crate::msgs::JointState = crate::record::cdr::decode(js[0]).unwrap();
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
    fn with(name: &str, valves: &[&str], (inputs, outputs): (usize, usize), split: bool) -> Self {
        use crate::node::rt::core::tests::{bank, core_of};
        use crate::node::rt::{ClockMode, Loop, OsRequests, Wiring};
        let spec = bank(valves, |_, _| {}, Vec::new());
        let settings = core_of(&spec, ClockMode::Lockstep, |_| {})
            .settings()
            .clone();
        let (dir, opts) = scratch(name, "run.mcap");
        let (info, terminal) = match valves {
            [""] => (crate::record::recorder::testing::info(), None),
            names => {
                let (info, terminal) = terminal(names);
                (info, Some(terminal))
            }
        };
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
            seam: seam.clone(),
        };
        let l = Loop::new(&spec, settings, OsRequests::default(), wiring).dropping();
        let thread = std::thread::spawn(move || l.run());
        let mut writer = Writer::new(recorder, status());
        (writer.split, writer.terminal) = (split, terminal);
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
            request: Box::new(crate::node::rt::core::tests::voltage_step(command, ticks)),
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
    let crate::record::verify::run_set::RunOutcome::Identical(r) = run.replay_run(&mut log) else {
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
    use crate::record::ScheduleEvent;

    let (dir, opts) = scratch("cut", "cut.mcap");
    let (info, terminal) = terminal(&["a", "b", "c"]);
    let mut w = Writer::new(Recorder::create(&opts, &info).unwrap(), status());
    w.terminal = Some(terminal);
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
    let (mut states, mut gaps) = (Vec::new(), Vec::new());
    for (topic, sequence, data) in messages(&dir.join("cut.mcap")) {
        match topic.as_str() {
            "/states" => {
                let m: crate::msgs::ValveStateArray = crate::record::cdr::decode(&data).unwrap();
                let spools: Vec<f64> = m.states.iter().map(|s| s.spool_position).collect();
                states.push((sequence, spools));
            }
            t if t.ends_with("/a/replay_schedule") => {
                let ev: ScheduleEvent = crate::record::cdr::decode(&data).unwrap();
                gaps.push((ev.kind, ev.step, ev.integer_value));
            }
            _ => {}
        }
    }
    let got: Vec<_> = states.iter().map(|(seq, _)| *seq).collect();
    assert_eq!(got, vec![0, 2], "no states for step 1: {states:?}");
    assert_eq!(states[1].1, vec![30.0, 31.0, 32.0]);
    assert_eq!(gaps, vec![(ScheduleEvent::KIND_GAP, 1, 1)]);
    std::fs::remove_dir_all(&dir).unwrap();
}
