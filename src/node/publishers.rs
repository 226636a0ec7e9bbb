//! The node's publishers: every output topic's type name and QoS, in one place (also used by
//! `valve_sim replay --publish`).

use std::time::Duration;

use ros2_client::qos::{History, Reliability, WhenFull};
use ros2_client::{MessageTypeName, Node, Publisher, QosProfile};
use serde::Serialize;

use super::params::ClockMode;
use super::publish;
use super::topics::{TerminalTopics, Topics};
use super::{parse_name, ros_err, Error};

/// Reliable, volatile, keep-last `depth`. rustdds bounds a reliable writer's unacknowledged
/// samples by `depth`; when that window is full, `publish` fails at once (counted in
/// `/diagnostics`) instead of stalling the publishing thread, except in lock-step, which has no
/// deadline and waits up to 100 ms for acknowledgements so that bursts of ticks arrive whole.
pub(super) fn reliable_qos(depth: usize, mode: ClockMode) -> QosProfile {
    let when_full = match mode {
        ClockMode::Lockstep => WhenFull::Wait(Duration::from_millis(100)),
        ClockMode::Wall | ClockMode::Sim => WhenFull::Fail,
    };
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable { when_full })
        .history(History::KeepLast { depth })
}

pub(super) fn publisher<M: Serialize>(
    node: &mut Node,
    name: &str,
    pkg: &str,
    ty: &str,
    qos: QosProfile,
) -> Result<Publisher<M>, Error> {
    let n = parse_name("topic", name)?;
    let topic = node
        .create_topic(&n, MessageTypeName::new(pkg, ty), &qos)
        .map_err(ros_err(name))?;
    node.create_publisher(&topic, Some(qos))
        .map_err(ros_err(name))
}

/// The node's output publishers (type names and QoS in one place): also used by
/// `valve_sim replay --publish`. `/clock` is published in `sim` and `lockstep` modes.
pub(crate) fn topic_publishers(
    node: &mut Node,
    topics: &Topics,
    mode: ClockMode,
    depth: usize,
) -> Result<publish::TopicPublishers, Error> {
    let data_qos = reliable_qos(depth, mode);
    Ok(publish::TopicPublishers {
        spool_position: publisher(
            node,
            &topics.recorded.spool_position,
            "std_msgs",
            "Float64",
            data_qos.clone(),
        )?,
        mass_flow: publisher(
            node,
            &topics.recorded.mass_flow,
            "std_msgs",
            "Float64",
            data_qos.clone(),
        )?,
        chamber_pressure: publisher(
            node,
            &topics.recorded.chamber_pressure,
            "sensor_msgs",
            "FluidPressure",
            data_qos.clone(),
        )?,
        state: publisher(
            node,
            &topics.recorded.state,
            "valve_sim_msgs",
            "ValveState",
            data_qos.clone(),
        )?,
        clock: topic_clock(node, topics, mode)?,
        joint_states: None,
    })
}

/// The publishers of a terminal: each valve's four topics and `state`, `states`, `/clock`.
pub(super) fn terminal_publishers(
    node: &mut Node,
    topics: &Topics,
    terminal: &TerminalTopics,
    mode: ClockMode,
) -> Result<publish::TerminalPublishers, Error> {
    let mut valves = Vec::with_capacity(terminal.valves.len());
    for names in &terminal.valves {
        let valve = Topics {
            recorded: names.clone(),
            ..topics.clone()
        };
        // The clock is the terminal's, below.
        valves.push(topic_publishers(
            node,
            &valve,
            ClockMode::Wall,
            TERMINAL_DATA_DEPTH,
        )?);
    }
    let states = publisher(
        node,
        &terminal.states,
        "valve_sim_msgs",
        "ValveStateArray",
        reliable_qos(TERMINAL_DATA_DEPTH, mode),
    )?;
    Ok(publish::TerminalPublishers {
        valves,
        states,
        clock: topic_clock(node, topics, mode)?,
        joint_states: None,
    })
}

/// `/clock` in `sim` and `lockstep` modes.
fn topic_clock(
    node: &mut Node,
    topics: &Topics,
    mode: ClockMode,
) -> Result<Option<Publisher<crate::msgs::Clock>>, Error> {
    match mode {
        ClockMode::Wall => Ok(None),
        ClockMode::Sim | ClockMode::Lockstep => Some(publisher(
            node,
            &topics.clock,
            "rosgraph_msgs",
            "Clock",
            reliable_qos(DATA_DEPTH, mode),
        ))
        .transpose(),
    }
}

/// Keep-last depth of the output topics of a single valve (also recorded as their offered
/// QoS): a subscriber may lag a second (at 1 kHz) in acknowledging.
pub const DATA_DEPTH: usize = 1000;
/// Keep-last depth of every output topic of a valve terminal: 0.1 s of `states` at 1 kHz, 10 s
/// of a valve's own topics at the default `per_valve_rate_hz`. A writer with no reliable reader
/// holds its last `depth` samples: at [`DATA_DEPTH`] forty valves' 200 per-valve writers and a
/// 10 kB `states` would hold over 100 MB (measured: RSS +0.67 MB/s with per-valve topics at 10 Hz
/// and nobody subscribed, still filling after 15 s). With a reliable reader rustdds also keeps
/// every sample since its last cache cleaning (every 6 s), whatever the depth: about 60 MiB of
/// `states` for forty valves at 1 kHz (docs/performance.md, "Where the memory goes").
pub const TERMINAL_DATA_DEPTH: usize = 100;

/// The keep-last depth of the output topics: [`DATA_DEPTH`] for one valve,
/// [`TERMINAL_DATA_DEPTH`] for a terminal.
pub fn data_depth(terminal: bool) -> usize {
    if terminal {
        TERMINAL_DATA_DEPTH
    } else {
        DATA_DEPTH
    }
}
