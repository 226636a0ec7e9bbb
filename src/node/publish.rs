//! The publishing thread: turns each tick from the publish sink into the four topics, `state`
//! and (in `sim`/`lockstep`) `/clock`. Publishers never wait for a full reliable send window
//! (`WhenFull::Fail`): a slow subscriber costs dropped samples, counted, not a stalled thread.

use std::sync::{
    atomic::{AtomicBool, AtomicU64, Ordering::Relaxed},
    mpsc::RecvTimeoutError,
    Arc,
};
use std::time::Duration;

use ros2_client::Publisher;

use crate::msgs::{Clock, Float64, FluidPressure, TickMessages, ValveState};

use super::sink::{Event, SinkReceiver};

pub struct TopicPublishers {
    pub spool_position: Publisher<Float64>,
    pub mass_flow: Publisher<Float64>,
    pub chamber_pressure: Publisher<FluidPressure>,
    pub state: Publisher<ValveState>,
    /// `sim` and `lockstep` only.
    pub clock: Option<Publisher<Clock>>,
}

/// Publishes until `stop` is set and the queue is drained (or its sender is gone).
pub fn run(
    rx: SinkReceiver,
    pubs: TopicPublishers,
    frame_id: String,
    failed: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
) {
    let count = |ok: bool| {
        if !ok {
            failed.fetch_add(1, Relaxed);
        }
    };
    loop {
        let event = match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(e) => e,
            Err(RecvTimeoutError::Timeout) if !stop.load(Relaxed) => continue,
            Err(_) => return,
        };
        let Event::Tick(t) = event else { continue };
        let m = TickMessages::new(&t.output, t.stamp, &frame_id);
        if let Some(clock) = &pubs.clock {
            count(clock.publish(Clock { clock: t.stamp }).is_ok());
        }
        count(pubs.spool_position.publish(m.spool_position).is_ok());
        count(pubs.mass_flow.publish(m.mass_flow).is_ok());
        count(pubs.chamber_pressure.publish(m.chamber_pressure).is_ok());
        count(pubs.state.publish(m.state).is_ok());
    }
}
