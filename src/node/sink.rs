//! The seam between the real-time loop and everything that consumes its results.
//!
//! The loop hands every [`Event`] to up to two optional [`Sink`]s: one for publishing on ROS
//! (ticks only) and one for recording (ticks, commands and parameter changes). A sink is a
//! bounded channel; the loop only ever calls [`Sink::offer`] (`try_send`), so a slow consumer
//! can never stall it: an event that does not fit is dropped and counted in
//! [`Sink::dropped`], which `/diagnostics` reports. (In `lockstep` mode there is no real time to
//! keep, so the loop uses [`Sink::deliver`], which waits for room and loses nothing.)
//!
//! A recorder plugs in by creating a sink with [`Sink::bounded`], passing it as
//! [`Sinks::record`], consuming the [`Event`] receiver on its own thread, and reporting its
//! health through [`RecorderStatus`] (shown in `/diagnostics`).

use std::sync::{
    atomic::{AtomicU64, Ordering},
    mpsc::{Receiver, SyncSender, TrySendError},
    Arc, Mutex,
};

use ros2_client::ParameterValue;

use crate::model::{CommandOutcome, Output};
use crate::msgs::Time;

/// One output tick of the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickEvent {
    /// The model's output after the tick (its `tick` field counts from 1 after start/reset).
    pub output: Output,
    /// The tick's stamp: system time in `wall` mode, simulated time since start in `sim` and
    /// `lockstep` modes (the time also published on `/clock`).
    pub stamp: Time,
}

/// A setpoint received on `command_voltage`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandEvent {
    /// When the node received it (system time).
    pub receive_time: Time,
    /// The sender's source timestamp, if DDS carried one.
    pub source_time: Option<Time>,
    /// The value as received (may be NaN, infinite, out of range).
    pub value: f64,
    /// The output tick at which it takes effect (the next tick after it was handed to the model).
    pub effective_tick: u64,
    /// What the model did with it.
    pub outcome: CommandOutcome,
}

/// A parameter that changed while running.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamChangeEvent {
    /// The output tick at which the new value takes effect.
    pub effective_tick: u64,
    pub name: String,
    pub value: ParameterValue,
}

/// What the real-time loop produces.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    Tick(TickEvent),
    Command(CommandEvent),
    ParamChange(ParamChangeEvent),
    /// The watchdog applied the fail-safe setpoint (no command for `command_timeout`).
    WatchdogTrip {
        effective_tick: u64,
        failsafe_voltage: f64,
    },
    /// The model was reset to its initial state; the next tick is tick 1 again.
    Reset {
        after_tick: u64,
    },
}

/// A bounded, never-blocking (for the real-time loop) event queue with a drop counter.
#[derive(Debug, Clone)]
pub struct Sink {
    tx: SyncSender<Event>,
    dropped: Arc<AtomicU64>,
}

impl Sink {
    /// A sink holding at most `capacity` events, and the receiving end for its consumer.
    pub fn bounded(capacity: usize) -> (Sink, Receiver<Event>) {
        let (tx, rx) = std::sync::mpsc::sync_channel(capacity);
        (
            Sink {
                tx,
                dropped: Arc::new(AtomicU64::new(0)),
            },
            rx,
        )
    }

    /// Hands an event over without waiting; if the queue is full (or the consumer is gone) the
    /// event is dropped and counted.
    pub fn offer(&self, event: Event) {
        match self.tx.try_send(event) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Hands an event over, waiting for room (only for `lockstep`, which has no deadline).
    pub fn deliver(&self, event: Event) {
        if self.tx.send(event).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Events dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The loop's optional consumers.
#[derive(Debug, Clone, Default)]
pub struct Sinks {
    /// Publishing on ROS; receives [`Event::Tick`] only.
    pub publish: Option<Sink>,
    /// Recording; receives every event.
    pub record: Option<Sink>,
}

impl Sinks {
    /// Hands `event` to every sink that wants it; `wait` selects [`Sink::deliver`].
    pub fn emit(&self, event: Event, wait: bool) {
        let hand = |s: &Sink, e: Event| if wait { s.deliver(e) } else { s.offer(e) };
        if let (Some(p), Event::Tick(t)) = (&self.publish, &event) {
            hand(p, Event::Tick(*t));
        }
        if let Some(r) = &self.record {
            hand(r, event);
        }
    }
}

/// Severity shown in `/diagnostics` (diagnostic_msgs/DiagnosticStatus levels).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    Ok = 0,
    Warn = 1,
    Error = 2,
}

/// The recorder's health, written by the recorder, read by `/diagnostics` once a second.
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderStatus {
    pub level: Level,
    /// One line: the file being written, or what went wrong.
    pub message: String,
}

/// Shared handle to a [`RecorderStatus`].
pub type SharedRecorderStatus = Arc<Mutex<RecorderStatus>>;

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(n: u64) -> Event {
        Event::Tick(TickEvent {
            output: Output {
                tick: n,
                ..Output::default()
            },
            stamp: Time::default(),
        })
    }

    #[test]
    fn offer_never_blocks_and_counts_drops() {
        let (sink, rx) = Sink::bounded(2);
        for n in 0..5 {
            sink.offer(tick(n));
        }
        assert_eq!(sink.dropped(), 3);
        assert_eq!(rx.try_recv().unwrap(), tick(0));
        assert_eq!(rx.try_recv().unwrap(), tick(1));
        assert!(rx.try_recv().is_err());
        drop(rx);
        sink.offer(tick(9));
        assert_eq!(sink.dropped(), 4);
    }

    #[test]
    fn publish_sink_gets_ticks_only_record_sink_everything() {
        let (p, prx) = Sink::bounded(8);
        let (r, rrx) = Sink::bounded(8);
        let sinks = Sinks {
            publish: Some(p),
            record: Some(r),
        };
        let change = Event::ParamChange(ParamChangeEvent {
            effective_tick: 3,
            name: "supply_pressure".into(),
            value: ParameterValue::Double(6e5),
        });
        sinks.emit(tick(1), false);
        sinks.emit(change.clone(), true);
        assert_eq!(prx.try_iter().collect::<Vec<_>>(), vec![tick(1)]);
        assert_eq!(rrx.try_iter().collect::<Vec<_>>(), vec![tick(1), change]);
    }
}
