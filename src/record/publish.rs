//! `valve_sim replay --publish`: republish a recording on ROS at its recorded timing, like
//! `ros2 bag play`, through the node's own publishers (same type names, QoS and message
//! construction: `crate::node::topic_publishers`, [`crate::node::publish::run`]).
//!
//! Each recorded `state` message is one tick: its values rebuild the tick's model output, which
//! the node's publishing thread turns into `spool_position`, `mass_flow`, `chamber_pressure`,
//! `state` (with the recorded stamps and frame id) and, for `sim` and lock-step recordings,
//! `/clock`. Ticks are released at their recorded log times divided by `rate`. The recorded
//! commands are not republished (they would drive a live valve node on the same topic).

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use byteorder::LittleEndian;
use mcap::records::Record;
use ros2_client::{Context, ContextOptions, NodeName, NodeOptions};

use crate::model::{FlowRegime, Output};
use crate::msgs::ValveState;
use crate::node::params::ClockMode;
use crate::node::sink::{Event, Sink, TickEvent};

use super::meta::{RunInfo, RUN_METADATA};
use super::reader::{ReadError, Reader};
use super::verify::CDR_HEADER;

/// Errors of `replay --publish`.
#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error("`{0}` is not a valve_sim recording (no `{RUN_METADATA}` metadata record before its messages)")]
    Foreign(String),
    #[error(transparent)]
    Meta(#[from] super::meta::MetaError),
    #[error("`{0}` has no `state` messages to republish")]
    Empty(String),
    #[error("ROS: {0}")]
    Ros(String),
    #[error("--rate must be a finite number > 0, got {0}")]
    Rate(f64),
}

impl PublishError {
    /// Bad input (exit 2) rather than a failure while running (exit 1).
    pub fn is_input(&self) -> bool {
        !matches!(self, PublishError::Ros(_))
    }
}

/// The model output a recorded state was published from.
fn output_of(s: &ValveState) -> Output {
    Output {
        tick: s.tick,
        time_s: 0.0,
        command_voltage: s.command_voltage,
        applied_voltage: s.applied_voltage,
        control_force: s.control_force,
        spool_position: s.spool_position,
        spool_velocity: s.spool_velocity,
        opening: s.normalized_opening,
        edge_mass_flow: [
            s.mass_flow_supply_to_a,
            s.mass_flow_a_to_exhaust,
            s.mass_flow_supply_to_b,
            s.mass_flow_b_to_exhaust,
        ],
        mass_flow: s.mass_flow,
        volume_flow: s.volume_flow,
        standard_volume_flow: s.standard_volume_flow,
        pressure_a: s.pressure_a,
        pressure_b: s.pressure_b,
        supply_pressure: s.supply_pressure,
        exhaust_pressure: s.exhaust_pressure,
        flow_regime: match s.flow_regime {
            1 => FlowRegime::Laminar,
            2 => FlowRegime::Subsonic,
            3 => FlowRegime::Choked,
            _ => FlowRegime::Closed,
        },
        gas_dynamic_force: s.gas_dynamic_force,
        clamped_commands: s.clamped_commands,
        rejected_commands: s.rejected_commands,
    }
}

/// The recorded ticks: (log time, state).
fn read_states(path: &Path) -> Result<(RunInfo, Vec<(u64, ValveState)>), PublishError> {
    let foreign = || PublishError::Foreign(path.display().to_string());
    let mut r = Reader::open(path)?;
    let mut info: Option<RunInfo> = None;
    let mut channels = std::collections::BTreeMap::new();
    let mut states = Vec::new();
    loop {
        let rec = match r.next_record() {
            Ok(Some(rec)) => rec,
            Ok(None) | Err(ReadError::Truncated { .. }) => break,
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
                if channels.get(&header.channel_id) != Some(&info.topics.state) {
                    continue;
                }
                let Some(body) = data.strip_prefix(&CDR_HEADER) else {
                    continue;
                };
                if let Ok((s, _)) =
                    rustdds::cdr_encoding::from_bytes::<ValveState, LittleEndian>(body)
                {
                    states.push((header.log_time, s));
                }
            }
            _ => {}
        }
    }
    let info = info.ok_or_else(foreign)?;
    if states.is_empty() {
        return Err(PublishError::Empty(path.display().to_string()));
    }
    Ok((info, states))
}

/// Republish `path` until it ends (or forever with `repeat`), or until SIGINT/SIGTERM.
pub fn publish(path: &Path, rate: f64, repeat: bool) -> Result<(), PublishError> {
    if !(rate.is_finite() && rate > 0.0) {
        return Err(PublishError::Rate(rate));
    }
    let (info, states) = read_states(path)?;
    let ros = |e: &dyn std::fmt::Debug| PublishError::Ros(format!("{e:?}"));
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(|e| ros(&e))?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let _guard = runtime.enter();
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = signal(SignalKind::terminate()).map_err(|e| ros(&e))?;
        let mut int = signal(SignalKind::interrupt()).map_err(|e| ros(&e))?;
        let stop = stop.clone();
        runtime.spawn(async move {
            tokio::select! {
                _ = term.recv() => {}
                _ = int.recv() => {}
            }
            stop.store(true, Ordering::Release);
        });
    }
    let domain = std::env::var("ROS_DOMAIN_ID")
        .ok()
        .and_then(|d| d.parse().ok())
        .unwrap_or(0);
    let context =
        Context::with_options(ContextOptions::new().domain_id(domain)).map_err(|e| ros(&e))?;
    let name = NodeName::new("/", &format!("valve_sim_replay_{}", std::process::id()))
        .map_err(|e| ros(&e))?;
    let mut node = context
        .new_node(name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| ros(&e))?;
    // Publish as the node did: `/clock` unless it ran on the wall clock.
    let mode = if info.clock_mode == "wall" {
        ClockMode::Wall
    } else {
        ClockMode::Sim
    };
    let topics = crate::node::Topics {
        command_voltage: info.topics.command.clone(),
        spool_position: info.topics.spool_position.clone(),
        mass_flow: info.topics.mass_flow.clone(),
        chamber_pressure: info.topics.chamber_pressure.clone(),
        state: info.topics.state.clone(),
        diagnostics: "/diagnostics".into(),
        clock: "/clock".into(),
    };
    let pubs = crate::node::topic_publishers(&mut node, &topics, mode)
        .map_err(|e| PublishError::Ros(e.to_string()))?;
    runtime.spawn(node.spinner().map_err(|e| ros(&e))?.spin());

    let (tx, rx) = Sink::bounded(256);
    let failed = Arc::new(AtomicU64::new(0));
    let publisher = {
        let (failed, stop) = (failed.clone(), stop.clone());
        let frame = states[0].1.header.frame_id.clone();
        std::thread::Builder::new()
            .name("valve_sim replay publish".into())
            .spawn(move || crate::node::publish::run(rx, pubs, frame, failed, stop))
            .map_err(|e| ros(&e))?
    };
    eprintln!(
        "valve_sim replay: publishing {} ticks of {} on {}, ... at {rate}x{}",
        states.len(),
        path.display(),
        info.topics.state,
        if repeat { ", looping" } else { "" }
    );
    let t0 = states[0].0;
    'outer: loop {
        let start = Instant::now();
        for (log_time, s) in &states {
            let due = start + Duration::from_secs_f64((log_time - t0) as f64 / 1e9 / rate);
            while let Some(wait) = due.checked_duration_since(Instant::now()) {
                if stop.load(Ordering::Acquire) {
                    break 'outer;
                }
                std::thread::sleep(wait.min(Duration::from_millis(50)));
            }
            let ev = Event::Tick(TickEvent {
                output: output_of(s),
                stamp: s.header.stamp,
            });
            tx.deliver(ev);
        }
        if !repeat || stop.load(Ordering::Acquire) {
            break;
        }
    }
    stop.store(true, Ordering::Release);
    drop(tx);
    let _ = publisher.join();
    runtime.shutdown_timeout(Duration::from_millis(200));
    node.stop_spinner();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Header, TickMessages, Time};

    #[test]
    fn a_state_rebuilds_the_output_it_was_published_from() {
        let out = Output {
            tick: 9,
            command_voltage: 7.5,
            applied_voltage: 7.5,
            spool_position: 1e-4,
            edge_mass_flow: [1.0, 2.0, 3.0, 4.0],
            pressure_a: 3e5,
            pressure_b: 1e5,
            flow_regime: FlowRegime::Choked,
            clamped_commands: 2,
            rejected_commands: 1,
            ..Output::default()
        };
        let stamp = Time::from_nanos(123_456_789);
        let m = TickMessages::new(&out, stamp, "valve");
        let again = TickMessages::new(&output_of(&m.state), stamp, "valve");
        assert_eq!(again, m);
        assert_eq!(
            m.state.header,
            Header {
                stamp,
                frame_id: "valve".into()
            }
        );
    }
}
