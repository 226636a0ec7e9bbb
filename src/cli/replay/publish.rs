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

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mcap::records::Record;
use ros2_client::{Context, ContextOptions, Node, NodeName, NodeOptions};
use tokio::runtime::Runtime;

use crate::msgs::ValveState;
use crate::node::params::ClockMode;
use crate::node::sink::{Event, Sink, TickEvent};
use crate::node::Topics;
use crate::record::meta::{RunInfo, RUN_METADATA};
use crate::record::reader::Reader;
use crate::record::{cdr, Error as RecordError};

use super::Error;

/// The recorded ticks: (log time, state).
fn read_states(path: &Path) -> Result<(RunInfo, Vec<(u64, ValveState)>), Error> {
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
                if channels.get(&header.channel_id) != Some(&info.valve().topics.state) {
                    continue;
                }
                if let Ok(s) = cdr::decode::<ValveState>(&data) {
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
    let (info, states) = read_states(path)?;
    let (runtime, stop) = runtime_with_signals()?;
    let mut node = ros_node()?;
    // Publish as the node did: `/clock` unless it ran on the wall clock.
    let mode = match info.clock_mode.parse() {
        Ok(ClockMode::Wall) => ClockMode::Wall,
        _ => ClockMode::Sim,
    };
    let topics = Topics {
        recorded: info.valve().topics.clone(),
        diagnostics: "/diagnostics".into(),
        clock: "/clock".into(),
    };
    let pubs = crate::node::topic_publishers(&mut node, &topics, mode)?;
    let (tx, rx) = Sink::bounded(256);
    let failed = Arc::new(AtomicU64::new(0));
    let publisher = {
        let (failed, stop) = (failed.clone(), stop.clone());
        let frame = states[0].1.header.frame_id.clone();
        std::thread::Builder::new()
            .name("valve_sim replay publish".into())
            .spawn(move || crate::node::publish::run(rx, pubs, frame, failed, stop))?
    };
    eprintln!(
        "valve_sim replay: publishing {} ticks of {} on {}, ... at {rate}x{}",
        states.len(),
        path.display(),
        info.valve().topics.state,
        if repeat { ", looping" } else { "" }
    );
    play(&states, rate, repeat, &tx, &stop);
    stop.store(true, Ordering::Release);
    drop(tx);
    let _ = publisher.join();
    runtime.shutdown_timeout(Duration::from_millis(200));
    Ok(())
}

/// Hand each recorded tick to the publishing thread at its recorded time divided by `rate`.
fn play(states: &[(u64, ValveState)], rate: f64, repeat: bool, tx: &Sink, stop: &AtomicBool) {
    let t0 = states[0].0;
    loop {
        let start = Instant::now();
        for (log_time, s) in states {
            let due = start + Duration::from_secs_f64((log_time - t0) as f64 / 1e9 / rate);
            while let Some(wait) = due.checked_duration_since(Instant::now()) {
                if stop.load(Ordering::Acquire) {
                    return;
                }
                std::thread::sleep(wait.min(Duration::from_millis(50)));
            }
            tx.deliver(Event::Tick(TickEvent {
                output: s.to_output(),
                stamp: s.header.stamp,
            }));
        }
        if !repeat || stop.load(Ordering::Acquire) {
            return;
        }
    }
}
