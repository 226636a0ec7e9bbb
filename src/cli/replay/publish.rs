//! `valve_sim replay --publish`: republish a recording on ROS at its recorded timing, like
//! `ros2 bag play`, through the node's own publishers (same type names, QoS and message
//! construction: [`crate::node::topic_publishers`], [`crate::node::publish::run`]).
//!
//! Each recorded `state` message is one tick: its values rebuild the tick's model output
//! ([`ValveState::to_output`]), which the node's publishing thread turns into `spool_position`,
//! `mass_flow`, `chamber_pressure`, `state` (with the recorded stamps and frame id) and, for
//! `sim` and lock-step recordings, `/clock`. Ticks are released at their recorded log times
//! divided by `rate`. The recorded commands are not republished (they would drive a live valve
//! node on the same topic).
//!
//! A valve terminal's recording is played from its `states`: each tick republishes `states`
//! as recorded and, through one publishing thread per valve, every valve's own topics
//! (`/clock` once, with the first valve's).
//!
//! A recording with actuated joints republishes `joint_states` too: each recorded message goes
//! out, through the node's joint publisher, right after the tick of the same stamp.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mcap::records::Record;
use ros2_client::qos::{History, Reliability, WhenFull};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile,
};
use serde::de::DeserializeOwned;
use tokio::runtime::Runtime;

use crate::model;
use crate::msgs::{JointState, ValveState, ValveStateArray};
use crate::node::params::ClockMode;
use crate::node::publish::JointPublisher;
use crate::node::sink::{Event, JointEvent, Sink, TickEvent};
use crate::node::Topics;
use crate::record::meta::{RunInfo, RUN_METADATA};
use crate::record::reader::Reader;
use crate::record::{cdr, Error as RecordError};

use super::Error;

/// The recorded ticks: (log time, message) of the channel `topic` gives (a single valve's
/// `state`, a terminal's `states`).
fn read_ticks<T: DeserializeOwned>(
    path: &Path,
    topic: impl Fn(&RunInfo) -> &str,
) -> Result<(RunInfo, Vec<(u64, T)>), Error> {
    let foreign = || Error::NoRunMetadata(path.display().to_string());
    let mut r = Reader::open(path)?;
    let mut info: Option<RunInfo> = None;
    let mut channels = std::collections::BTreeMap::new();
    let mut states = Vec::new();
    loop {
        let rec = match r.next_record() {
            Ok(Some(rec)) => rec,
            Ok(None) | Err(RecordError::Truncated { .. }) => break,
            Err(e) => return Err(e.into()),
        };
        match rec {
            Record::Metadata(m) if m.name == RUN_METADATA => {
                info = Some(RunInfo::from_metadata(&m.metadata)?);
            }
            Record::Channel(c) => {
                channels.insert(c.id, c.topic);
            }
            Record::Message { header, data } => {
                let Some(info) = &info else {
                    return Err(foreign());
                };
                if channels.get(&header.channel_id).map(String::as_str) != Some(topic(info)) {
                    continue;
                }
                if let Ok(s) = cdr::decode::<T>(&data) {
                    states.push((header.log_time, s));
                }
            }
            _ => {}
        }
    }
    let info = info.ok_or_else(foreign)?;
    if states.is_empty() {
        return Err(Error::NoStates(path.display().to_string()));
    }
    Ok((info, states))
}

/// A one-worker runtime whose `stop` flag SIGINT and SIGTERM set.
fn runtime_with_signals() -> Result<(Runtime, Arc<AtomicBool>), Error> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let _guard = runtime.enter();
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = signal(SignalKind::terminate())?;
        let mut int = signal(SignalKind::interrupt())?;
        let stop = stop.clone();
        runtime.spawn(async move {
            tokio::select! {
                _ = term.recv() => {}
                _ = int.recv() => {}
            }
            stop.store(true, Ordering::Release);
        });
    }
    Ok((runtime, stop))
}

/// A node on $ROS_DOMAIN_ID (0 if unset). No ros2-client `Spinner`: it would subscribe `/clock`
/// with a second type (see [`crate::node`]).
fn ros_node() -> Result<Node, Error> {
    let domain = std::env::var("ROS_DOMAIN_ID")
        .ok()
        .and_then(|d| d.parse().ok())
        .unwrap_or(0);
    let context = Context::with_options(ContextOptions::new().domain_id(domain))?;
    let name = NodeName::new("/", &format!("valve_sim_replay_{}", std::process::id()))?;
    Ok(context.new_node(name, NodeOptions::new().enable_rosout(false))?)
}

/// Republish `path` until it ends (or forever with `repeat`), or until SIGINT/SIGTERM.
pub fn publish(path: &Path, rate: f64, repeat: bool) -> Result<(), Error> {
    if !(rate.is_finite() && rate > 0.0) {
        return Err(Error::Rate(rate));
    }
    let scanned = crate::record::reader::scan(path)?;
    let run = scanned.metadata(RUN_METADATA).map(RunInfo::from_metadata);
    if let Some(Ok(info)) = run {
        if info.is_terminal() {
            return publish_terminal(path, rate, repeat);
        }
    }
    let (info, states) = read_ticks::<ValveState>(path, |i| &i.valve().topics.state)?;
    let joints = recorded_joints(path, &info)?;
    let (runtime, stop) = runtime_with_signals()?;
    let mut node = ros_node()?;
    let mode = clock_mode(&info);
    let frame = states[0].1.header.frame_id.clone();
    let joint_pub = joint_publisher(&mut node, &info)?;
    let topics = &info.valve().topics;
    let (tx, publisher) = valve_publisher(&mut node, topics, mode, (frame, joint_pub), &stop)?;
    crate::console::line(format_args!(
        "valve_sim replay: publishing {} ticks of {} on {}, ... at {rate}x{}",
        states.len(),
        path.display(),
        info.valve().topics.state,
        if repeat { ", looping" } else { "" }
    ));
    play(&states, rate, repeat, &stop, |s| {
        deliver(&tx, s);
        deliver_joints(&tx, &joints, s.header.stamp.to_nanos());
    });
    stop.store(true, Ordering::Release);
    drop(tx);
    let _ = publisher.join();
    runtime.shutdown_timeout(Duration::from_millis(200));
    Ok(())
}

/// Publish as the node did: `/clock` unless it ran on the wall clock.
fn clock_mode(info: &RunInfo) -> ClockMode {
    match info.clock_mode.parse() {
        Ok(ClockMode::Wall) => ClockMode::Wall,
        _ => ClockMode::Sim,
    }
}

/// The node's publishers of one valve's topics, and the thread that publishes the ticks
/// handed to the returned sink.
fn valve_publisher(
    node: &mut Node,
    recorded: &crate::record::TopicNames,
    mode: ClockMode,
    (frame, joints): (String, Option<JointPublisher>),
    stop: &Arc<AtomicBool>,
) -> Result<(Sink, std::thread::JoinHandle<()>), Error> {
    let topics = Topics {
        recorded: recorded.clone(),
        diagnostics: "/diagnostics".into(),
        clock: "/clock".into(),
        joint_states: "/joint_states".into(),
    };
    let mut pubs = crate::node::topic_publishers(node, &topics, mode, crate::node::DATA_DEPTH)?;
    pubs.joint_states = joints;
    let (tx, rx) = Sink::bounded(256);
    let failed = Arc::new(AtomicU64::new(0));
    let stop = stop.clone();
    let thread = std::thread::Builder::new()
        .name("valve_sim replay publish".into())
        .spawn(move || crate::node::publish::run(rx, pubs, frame, failed, stop))?;
    Ok((tx, thread))
}

/// Hand one recorded state to a valve's publishing thread.
fn deliver(tx: &Sink, s: &ValveState) {
    tx.deliver(Event::Tick(TickEvent {
        output: s.to_output(),
        stamp: s.header.stamp,
    }));
}

/// The recorded `joint_states` messages by stamp (ns); none without joints.
fn recorded_joints(
    path: &Path,
    info: &RunInfo,
) -> Result<std::collections::BTreeMap<i64, JointState>, Error> {
    if info.joints.is_none() {
        return Ok(Default::default());
    }
    fn topic(i: &RunInfo) -> &str {
        i.joints.as_ref().map_or("", |j| j.topic.as_str())
    }
    let (_, msgs) = read_ticks::<JointState>(path, topic)?;
    Ok(msgs
        .into_iter()
        .map(|(_, m)| (m.header.stamp.to_nanos(), m))
        .collect())
}

/// The node's `joint_states` publisher for `info`'s joints, on the recorded topic.
fn joint_publisher(node: &mut Node, info: &RunInfo) -> Result<Option<JointPublisher>, Error> {
    let Some(j) = &info.joints else {
        return Ok(None);
    };
    let ty = ("sensor_msgs", "JointState");
    let p = data_publisher(node, &j.topic, ty, crate::node::DATA_DEPTH)?;
    let names = info.joint_list().iter().map(|j| j.name.clone()).collect();
    Ok(Some(JointPublisher::new(p, names)))
}

/// Hand the recorded joint states of stamp `stamp_ns` (if any) to a publishing thread, after
/// its tick.
fn deliver_joints(tx: &Sink, joints: &std::collections::BTreeMap<i64, JointState>, stamp_ns: i64) {
    let Some(m) = joints.get(&stamp_ns) else {
        return;
    };
    for joint in 0..m.name.len() {
        let at = |v: &[f64]| v.get(joint).copied().unwrap_or(f64::NAN);
        tx.deliver(Event::Joint(JointEvent {
            joint,
            tick: 0,
            stamp: m.header.stamp,
            state: model::JointState {
                position: at(&m.position),
                velocity: at(&m.velocity),
                effort: at(&m.effort),
            },
        }));
    }
}

/// Republish a valve terminal's recording: `states` as recorded, each valve's topics through
/// its own publishing thread.
fn publish_terminal(path: &Path, rate: f64, repeat: bool) -> Result<(), Error> {
    fn states_topic(i: &RunInfo) -> &str {
        i.terminal.as_ref().map_or("", |t| t.states.as_str())
    }
    let (info, arrays) = read_ticks::<ValveStateArray>(path, states_topic)?;
    let joints = recorded_joints(path, &info)?;
    let (runtime, stop) = runtime_with_signals()?;
    let mut node = ros_node()?;
    let mut valves = Vec::new();
    // `/clock` and `joint_states` with the first valve's topics.
    let mut joint_pub = joint_publisher(&mut node, &info)?;
    for (i, v) in info.valves.iter().enumerate() {
        let mode = if i == 0 {
            clock_mode(&info)
        } else {
            ClockMode::Wall
        };
        let frame = arrays[0].1.header.frame_id.clone();
        let with = (frame, joint_pub.take());
        valves.push(valve_publisher(&mut node, &v.topics, mode, with, &stop)?);
    }
    let ty = ("valve_sim_msgs", "ValveStateArray");
    let depth = crate::node::TERMINAL_DATA_DEPTH;
    let states = data_publisher(&mut node, states_topic(&info), ty, depth)?;
    crate::console::line(format_args!(
        "valve_sim replay: publishing {} ticks of {} ({} valves) on {}, ... at {rate}x{}",
        arrays.len(),
        path.display(),
        info.valves.len(),
        states_topic(&info),
        if repeat { ", looping" } else { "" }
    ));
    play(&arrays, rate, repeat, &stop, |a| {
        let _ = states.publish(a.clone());
        for ((tx, _), s) in valves.iter().zip(&a.states) {
            deliver(tx, s);
        }
        deliver_joints(&valves[0].0, &joints, a.header.stamp.to_nanos());
    });
    stop.store(true, Ordering::Release);
    for (tx, thread) in valves {
        drop(tx);
        let _ = thread.join();
    }
    runtime.shutdown_timeout(Duration::from_millis(200));
    Ok(())
}

/// A publisher of `(package, type)` on `topic` with the QoS of the node's data topics
/// (reliable, keep last `depth`).
fn data_publisher<M: serde::Serialize>(
    node: &mut Node,
    topic: &str,
    (package, ty): (&str, &str),
    depth: usize,
) -> Result<Publisher<M>, Error> {
    let qos = QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Fail,
        })
        .history(History::KeepLast { depth });
    let name = Name::parse(topic)?;
    let t = node.create_topic(&name, MessageTypeName::new(package, ty), &qos)?;
    Ok(node.create_publisher(&t, Some(qos))?)
}

/// Call `emit` with each recorded tick at its recorded time divided by `rate`.
fn play<T>(
    ticks: &[(u64, T)],
    rate: f64,
    repeat: bool,
    stop: &AtomicBool,
    mut emit: impl FnMut(&T),
) {
    let t0 = ticks[0].0;
    loop {
        let start = Instant::now();
        for (log_time, s) in ticks {
            let due = start + Duration::from_secs_f64((log_time - t0) as f64 / 1e9 / rate);
            while let Some(wait) = due.checked_duration_since(Instant::now()) {
                if stop.load(Ordering::Acquire) {
                    return;
                }
                std::thread::sleep(wait.min(Duration::from_millis(50)));
            }
            emit(s);
        }
        if !repeat || stop.load(Ordering::Acquire) {
            return;
        }
    }
}
