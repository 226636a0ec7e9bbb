//! The publishing thread: turns each tick from the publish sink into the four topics, `state`
//! and (in `sim`/`lockstep`) `/clock`; in terminal mode into `states` (every valve, every tick)
//! and each valve's own topics at `per_valve_rate_hz`. Publishers never wait for a full
//! reliable send window (`WhenFull::Fail`): a slow subscriber costs dropped samples, counted,
//! not a stalled thread.

use std::sync::{
    atomic::{AtomicBool, AtomicU64, Ordering::Relaxed},
    mpsc::RecvTimeoutError,
    Arc,
};
use std::time::Duration;

use ros2_client::Publisher;

use crate::msgs::{
    Clock, Float64, FluidPressure, Header, JointState, TickMessages, ValveState, ValveStateArray,
};

use super::sink::{Event, JointEvent, Routed, SinkReceiver, TickEvent};

pub struct TopicPublishers {
    pub spool_position: Publisher<Float64>,
    pub mass_flow: Publisher<Float64>,
    pub chamber_pressure: Publisher<FluidPressure>,
    pub state: Publisher<ValveState>,
    /// `sim` and `lockstep` only.
    pub clock: Option<Publisher<Clock>>,
    /// With an actuator only.
    pub joint_states: Option<JointPublisher>,
}

/// The publishers of a terminal.
pub struct TerminalPublishers {
    /// Each valve's own topics, in bank order (their `clock` is `None`).
    pub valves: Vec<TopicPublishers>,
    pub states: Publisher<ValveStateArray>,
    /// `sim` and `lockstep` only.
    pub clock: Option<Publisher<Clock>>,
    /// With actuated joints only.
    pub joint_states: Option<JointPublisher>,
}

/// `joint_states`: every actuated joint at every tick, in the configuration's order.
pub struct JointPublisher {
    pub publisher: Publisher<JointState>,
    /// The message being filled; its `name` are the joints'.
    pub message: JointState,
}

impl JointPublisher {
    /// On `joint_states` with one entry per name.
    pub fn new(publisher: Publisher<JointState>, names: Vec<String>) -> Self {
        let n = names.len();
        JointPublisher {
            publisher,
            message: JointState {
                header: Header::default(),
                name: names,
                position: vec![0.0; n],
                velocity: vec![0.0; n],
                effort: vec![0.0; n],
            },
        }
    }

    /// Takes joint `e`; publishes once the last joint of the tick is in.
    fn take(&mut self, e: &JointEvent, frame_id: &str, count: &impl Fn(bool)) {
        let m = &mut self.message;
        let Some(position) = m.position.get_mut(e.joint) else {
            return;
        };
        *position = e.state.position;
        m.velocity[e.joint] = e.state.velocity;
        m.effort[e.joint] = e.state.effort;
        if e.joint + 1 == m.name.len() {
            m.header = Header {
                stamp: e.stamp,
                frame_id: frame_id.to_string(),
            };
            count(self.publisher.publish(m.clone()).is_ok());
        }
    }
}

/// An item of a publish sink that may be a tick of a valve of the bank or of a joint.
pub trait Item {
    fn into_tick(self) -> Option<(usize, TickEvent)>;
    /// The joint's tick, if it is one.
    fn joint(&self) -> Option<JointEvent> {
        None
    }
}

impl Item for Event {
    /// A single valve's.
    fn into_tick(self) -> Option<(usize, TickEvent)> {
        match self {
            Event::Tick(t) => Some((0, t)),
            _ => None,
        }
    }

    /// A single valve's joint (`replay --publish` hands them on).
    fn joint(&self) -> Option<JointEvent> {
        match self {
            Event::Joint(j) => Some(*j),
            _ => None,
        }
    }
}

impl Item for Routed {
    fn into_tick(self) -> Option<(usize, TickEvent)> {
        match (self.valve, self.event) {
            (Some(v), Event::Tick(t)) => Some((v, t)),
            _ => None,
        }
    }

    fn joint(&self) -> Option<JointEvent> {
        match self.event {
            Event::Joint(j) => Some(j),
            _ => None,
        }
    }
}

/// How long the publishing thread waits for a tick before it looks at its stop flag again (the
/// loop's sink, dropped as the loop stops, wakes it earlier).
const POLL: Duration = Duration::from_millis(50);

/// Calls `each` with every tick taken from `rx` until `stop` is set and the queue is drained
/// (or its sender is gone); hands joint ticks to `joints`.
fn drain<T: Item>(
    rx: SinkReceiver<T>,
    stop: &AtomicBool,
    (mut joints, frame_id, count): (Option<JointPublisher>, &str, &impl Fn(bool)),
    mut each: impl FnMut(usize, TickEvent),
) {
    loop {
        // Once stopping, only what is queued: never wait again (the loop's last pushes and its
        // sink's drop can wake this thread once for both).
        let item = match stop.load(Relaxed) {
            true => rx.try_recv().map_err(|_| RecvTimeoutError::Disconnected),
            false => rx.recv_timeout(POLL),
        };
        let item = match item {
            Ok(e) => e,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => return,
        };
        if let (Some(j), Some(p)) = (item.joint(), joints.as_mut()) {
            p.take(&j, frame_id, count);
        } else if let Some((valve, t)) = item.into_tick() {
            each(valve, t);
        }
    }
}

/// Counts a failed publish in `failed`.
fn counter(failed: &AtomicU64) -> impl Fn(bool) + '_ {
    move |ok: bool| {
        if !ok {
            failed.fetch_add(1, Relaxed);
        }
    }
}

impl TopicPublishers {
    /// One tick on the four topics and `state` (not `/clock`).
    fn publish(&self, t: &TickEvent, frame_id: &str, count: &impl Fn(bool)) {
        let m = TickMessages::new(&t.output, t.stamp, frame_id);
        count(self.spool_position.publish(m.spool_position).is_ok());
        count(self.mass_flow.publish(m.mass_flow).is_ok());
        count(self.chamber_pressure.publish(m.chamber_pressure).is_ok());
        count(self.state.publish(m.state).is_ok());
    }
}

/// Publishes one valve's ticks until `stop` is set and the queue is drained (or its sender is
/// gone).
pub fn run<T: Item>(
    rx: SinkReceiver<T>,
    mut pubs: TopicPublishers,
    frame_id: String,
    failed: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
) {
    let count = counter(&failed);
    let joints = (pubs.joint_states.take(), frame_id.as_str(), &count);
    drain(rx, &stop, joints, |_, t| {
        if let Some(clock) = &pubs.clock {
            count(clock.publish(Clock { clock: t.stamp }).is_ok());
        }
        pubs.publish(&t, &frame_id, &count);
    });
}

/// Whether output tick `tick` goes out on a terminal valve's own topics, every `every`-th tick
/// (0: never); the recording keeps the same ticks.
pub fn per_valve_due(every: u64, tick: u64) -> bool {
    every > 0 && tick.is_multiple_of(every)
}

/// Publishes a terminal's ticks: once the last valve of a tick is in, `states` and `/clock`;
/// each valve's own topics on every `every`-th tick (0: never). Every header has the tick's
/// stamp and `frame_id` (the node's name), as the recording has them.
pub fn run_terminal(
    rx: SinkReceiver<Routed>,
    mut pubs: TerminalPublishers,
    (frame_id, names): (String, Vec<String>),
    every: u64,
    failed: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
) {
    let count = counter(&failed);
    let mut states = ValveStateArray {
        header: Header::default(),
        names: names.clone(),
        states: vec![ValveState::default(); names.len()],
    };
    let joints = (pubs.joint_states.take(), frame_id.as_str(), &count);
    drain(rx, &stop, joints, |valve, t| {
        let Some(p) = pubs.valves.get(valve) else {
            return;
        };
        if per_valve_due(every, t.output.tick) {
            p.publish(&t, &frame_id, &count);
        }
        let header = Header {
            stamp: t.stamp,
            frame_id: frame_id.clone(),
        };
        states.states[valve] = ValveState::from_output(&t.output, header);
        if valve + 1 == names.len() {
            if let Some(clock) = &pubs.clock {
                count(clock.publish(Clock { clock: t.stamp }).is_ok());
            }
            states.header = Header {
                stamp: t.stamp,
                frame_id: frame_id.clone(),
            };
            count(pubs.states.publish(states.clone()).is_ok());
        }
    });
}
