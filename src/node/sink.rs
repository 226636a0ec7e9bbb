//! The seam between the real-time loop and everything that consumes its results.
//!
//! The loop hands every [`Event`] to an optional [`Sink`] for publishing on ROS (outputs only)
//! and to the recording's two sinks ([`RecordSinks`]): one for the run's inputs (commands,
//! pressure setpoints and joint targets, parameter changes, watchdog trips, resets), which replay needs and which is large enough
//! never to fill, and one for its outputs, which replay recomputes and which may be thinned.
//! A sink is a bounded lock-free queue; the loop only ever calls [`Sink::offer`], so a slow
//! consumer can never stall it: an event that does not fit is dropped and counted in
//! [`Sink::dropped`], which `/diagnostics` reports. (In `lockstep` mode there is no real time to
//! keep, so the loop uses [`Sink::deliver`], which waits for room and loses nothing.)
//!
//! Every event leaves numbered with its recording step ([`Steps`]): the loop's output ticks
//! restart at 1 after a reset, a recording's steps count every step since the start. The loop
//! numbers them, so a lost input (a reset among them) cannot shift the numbers of what follows,
//! and if an input is lost after all the recording learns the first step it affected
//! ([`RecordReceivers::inputs_lost_from`]).
//!
//! Why not `std::sync::mpsc`: its `try_send` takes a mutex whenever the receiver is blocked in
//! `recv`, and holds it across the futex wake-up; the receiver takes the same mutex to
//! register and unregister. A consumer of normal priority preempted inside that section would
//! block the SCHED_FIFO loop (priority inversion). Here the loop pushes with an atomic
//! compare-and-swap ([`crossbeam_queue::ArrayQueue`]) and wakes a consumer parked in
//! [`SinkReceiver::recv_timeout`] with [`std::thread::Thread::unpark`], an atomic swap plus a
//! futex wake only when the consumer is actually asleep. Consumers that poll
//! ([`SinkReceiver::try_recv`] and sleep) are never woken at all. A parked consumer is also
//! woken when a [`Sink`] is dropped (the loop's, as it ends): it sees at once that the last one
//! is gone, or checks its stop flag, instead of sleeping out its timeout during the shutdown.
//!
//! A recorder plugs in by creating a sink with [`Sink::bounded`], passing it as
//! [`Sinks::record`], consuming the [`Event`] receiver on its own thread, and reporting its
//! health through [`RecorderStatus`] (shown in `/diagnostics`).

use std::sync::{
    atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering},
    mpsc::{RecvTimeoutError, TryRecvError},
    Arc, Mutex, OnceLock,
};
use std::thread::Thread;
use std::time::Duration;

use crossbeam_queue::ArrayQueue;

use crate::model::{CommandOutcome, JointState, JointTarget, Output, ParamValue, SetpointOutcome};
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
    /// Terminal mode: one value of a `command_voltages` array (recorded as the array, in its
    /// [`Event::CommandArray`]), not a sample of the valve's own topic.
    pub array: bool,
}

/// A closed-loop setpoint: a valve's pressure or a joint's target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// Valve `valve` (bank index), in `pressure` mode, holds chamber A at `pa`, Pa absolute.
    Pressure { valve: usize, pa: f64 },
    /// Joint `joint` (index among the actuated joints), in `position` mode, goes to `target`.
    Target { joint: usize, target: JointTarget },
}

/// A setpoint handed to the bank (`pressure_setpoint(s)`, `joint_commands`, `~/step`, a
/// trajectory): an input, recorded for replay like a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointEvent {
    /// When the node received it (system time).
    pub receive_time: Time,
    /// The sender's source timestamp, if DDS carried one.
    pub source_time: Option<Time>,
    /// As received (may be NaN, out of range, for a valve or joint in another mode).
    pub setpoint: Setpoint,
    /// The output tick at which it takes effect.
    pub effective_tick: u64,
    /// What the bank did with it.
    pub outcome: SetpointOutcome,
}

/// One output tick of an actuated joint (after its valves' ticks of the same tick).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointEvent {
    /// Index among the configuration's actuated joints ([`super::params::Config::actuated`]).
    pub joint: usize,
    /// The tick (as its valves' `tick`).
    pub tick: u64,
    /// As its valves' [`TickEvent::stamp`].
    pub stamp: Time,
    pub state: JointState,
}

/// A parameter that changed while running.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamChangeEvent {
    /// The output tick at which the new value takes effect.
    pub effective_tick: u64,
    pub name: String,
    pub value: ParamValue,
}

/// What the real-time loop produces.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    Tick(TickEvent),
    Joint(JointEvent),
    Command(CommandEvent),
    Setpoint(SetpointEvent),
    ParamChange(ParamChangeEvent),
    /// A `command_voltages` array as received, before the commands it gave (none when its
    /// length was not the bank's).
    CommandArray {
        receive_time: Time,
        source_time: Option<Time>,
        effective_tick: u64,
        values: Vec<f64>,
    },
    /// The watchdog applied the fail-safe setpoint (no command for `command_timeout`).
    WatchdogTrip {
        effective_tick: u64,
        failsafe_voltage: f64,
    },
    /// The model was reset to its initial state; the next tick is tick 1 again.
    Reset {
        after_tick: u64,
    },
    /// A split recording's seam: the bank's state after tick `after_tick` is in the
    /// recording's [`Seam`](super::seam::Seam) buffer.
    Seam {
        after_tick: u64,
    },
    /// The loop stopped after this tick (its last event).
    Stopped {
        after_tick: u64,
    },
}

impl Event {
    /// Whether this is an output of a tick (which replay recomputes) rather than an input.
    pub fn is_output(&self) -> bool {
        matches!(self, Event::Tick(_) | Event::Joint(_))
    }
}

/// An event of the loop, the valve of the bank it belongs to (`None`: the whole bank, as a
/// parameter change or a reset) and its recording step ([`Steps`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Routed {
    pub valve: Option<usize>,
    /// An output's step, or the step before which an input takes effect (a reset: the steps
    /// completed before it).
    pub step: u64,
    pub event: Event,
}

/// Numbers a run's events with recording steps: the steps completed since the start of the
/// run, which a reset does not restart (output ticks do).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Steps {
    /// Steps completed before the last reset.
    base: u64,
}

impl Steps {
    /// The step of `event`: an output's, or the one before which an input takes effect. A
    /// reset (and the loop's stop) comes after `after_tick`; a reset starts the ticks anew.
    pub fn of(&mut self, event: &Event) -> u64 {
        let tick = match event {
            Event::Tick(t) => t.output.tick,
            Event::Joint(j) => j.tick,
            Event::Command(c) => c.effective_tick,
            Event::Setpoint(s) => s.effective_tick,
            Event::ParamChange(p) => p.effective_tick,
            Event::CommandArray { effective_tick, .. }
            | Event::WatchdogTrip { effective_tick, .. } => *effective_tick,
            Event::Reset { after_tick } => {
                self.base += after_tick;
                return self.base;
            }
            Event::Stopped { after_tick } | Event::Seam { after_tick } => {
                return self.base + after_tick
            }
        };
        self.base + tick.saturating_sub(1)
    }
}

/// What a sink and its receiver share.
#[derive(Debug)]
struct Shared<T> {
    queue: ArrayQueue<T>,
    /// The thread parked in [`SinkReceiver::recv_timeout`], once it has called it.
    consumer: OnceLock<Thread>,
    /// Cleared when the [`SinkReceiver`] is dropped.
    receiver_alive: AtomicBool,
    /// The [`Sink`]s that exist (0: the receiver is disconnected once the queue is empty).
    senders: AtomicUsize,
    dropped: AtomicU64,
}

/// A bounded, never-blocking (for the real-time loop) event queue with a drop counter.
#[derive(Debug)]
pub struct Sink<T = Event> {
    shared: Arc<Shared<T>>,
}

impl<T> Clone for Sink<T> {
    fn clone(&self) -> Self {
        self.shared.senders.fetch_add(1, Ordering::Relaxed);
        Sink {
            shared: self.shared.clone(),
        }
    }
}

impl<T> Drop for Sink<T> {
    /// Wakes a parked consumer: to find the queue disconnected if this was the last sink, or to
    /// look at its stop flag (the loop drops its sinks as it stops).
    fn drop(&mut self) {
        self.shared.senders.fetch_sub(1, Ordering::AcqRel);
        self.wake();
    }
}

/// The consuming end of a [`Sink`] (one consumer thread).
#[derive(Debug)]
pub struct SinkReceiver<T = Event> {
    shared: Arc<Shared<T>>,
}

/// How long [`Sink::deliver`] sleeps while the queue is full.
const DELIVER_BACKOFF: Duration = Duration::from_micros(50);

impl<T> Sink<T> {
    /// A sink holding at most `capacity` (at least 1) events, and the receiving end for its
    /// consumer.
    pub fn bounded(capacity: usize) -> (Sink<T>, SinkReceiver<T>) {
        let shared = Arc::new(Shared {
            queue: ArrayQueue::new(capacity.max(1)),
            consumer: OnceLock::new(),
            receiver_alive: AtomicBool::new(true),
            senders: AtomicUsize::new(1),
            dropped: AtomicU64::new(0),
        });
        (
            Sink {
                shared: shared.clone(),
            },
            SinkReceiver { shared },
        )
    }

    fn wake(&self) {
        if let Some(t) = self.shared.consumer.get() {
            t.unpark();
        }
    }

    fn count_drop(&self) {
        self.shared.dropped.fetch_add(1, Ordering::Relaxed);
    }

    /// Hands an event over without waiting (lock-free); if the queue is full or the consumer
    /// is gone, the event is dropped and counted. Returns whether it was queued.
    pub fn offer(&self, event: T) -> bool {
        if !self.shared.receiver_alive.load(Ordering::Acquire) {
            self.count_drop();
            return false;
        }
        match self.shared.queue.push(event) {
            Ok(()) => {
                self.wake();
                true
            }
            Err(_) => {
                self.count_drop();
                false
            }
        }
    }

    /// Hands an event over, waiting for room (only for `lockstep`, which has no deadline);
    /// counted as dropped only if the consumer is gone. Returns whether it was queued.
    pub fn deliver(&self, mut event: T) -> bool {
        loop {
            if !self.shared.receiver_alive.load(Ordering::Acquire) {
                self.count_drop();
                return false;
            }
            match self.shared.queue.push(event) {
                Ok(()) => {
                    self.wake();
                    return true;
                }
                Err(back) => {
                    event = back;
                    self.wake();
                    std::thread::sleep(DELIVER_BACKOFF);
                }
            }
        }
    }

    /// Events dropped so far.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }
}

impl<T> SinkReceiver<T> {
    /// Events its sinks dropped so far (as [`Sink::dropped`]).
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// The next event if one is queued; `Disconnected` once the queue is empty and every
    /// [`Sink`] is gone.
    pub fn try_recv(&self) -> Result<T, TryRecvError> {
        if let Some(e) = self.shared.queue.pop() {
            return Ok(e);
        }
        if self.shared.senders.load(Ordering::Acquire) == 0 {
            // The last sink may have pushed just before it went.
            return self.shared.queue.pop().ok_or(TryRecvError::Disconnected);
        }
        Err(TryRecvError::Empty)
    }

    /// Every event queued now.
    pub fn try_iter(&self) -> impl Iterator<Item = T> + '_ {
        std::iter::from_fn(|| self.try_recv().ok())
    }

    /// Waits up to `timeout` for an event, parked until the first wake-up: a push, the drop of
    /// a [`Sink`] (`Disconnected` if it was the last one), or a spurious one. `Timeout` when
    /// nothing came by then: callers loop, checking what else ends their wait. Always call it
    /// from the same thread: the first call registers the calling thread as the consumer.
    pub fn recv_timeout(&self, timeout: Duration) -> Result<T, RecvTimeoutError> {
        let me = self.shared.consumer.get_or_init(std::thread::current);
        debug_assert_eq!(me.id(), std::thread::current().id());
        let taken = |r: Result<T, TryRecvError>| {
            r.map_err(|e| match e {
                TryRecvError::Empty => RecvTimeoutError::Timeout,
                TryRecvError::Disconnected => RecvTimeoutError::Disconnected,
            })
        };
        match self.try_recv() {
            Err(TryRecvError::Empty) => {}
            r => return taken(r),
        }
        // A wake-up between the empty pop and here makes this return at once.
        std::thread::park_timeout(timeout);
        taken(self.try_recv())
    }
}

impl<T> Drop for SinkReceiver<T> {
    fn drop(&mut self) {
        self.shared.receiver_alive.store(false, Ordering::Release);
    }
}

/// The loop's optional consumers.
#[derive(Debug, Clone, Default)]
pub struct Sinks {
    /// Publishing on ROS; receives the outputs ([`Event::is_output`]) only.
    pub publish: Option<Sink<Routed>>,
    /// Recording; receives every event.
    pub record: Option<RecordSinks>,
    /// Numbers the events as they leave.
    steps: Steps,
}

impl Sinks {
    pub fn new(publish: Option<Sink<Routed>>, record: Option<RecordSinks>) -> Self {
        Sinks {
            publish,
            record,
            steps: Steps::default(),
        }
    }

    /// Hands `event` of `valve` (`None`: the bank) to every sink that wants it; `wait`
    /// selects [`Sink::deliver`].
    pub fn emit(&mut self, valve: Option<usize>, event: Event, wait: bool) {
        let step = self.steps.of(&event);
        let hand = |s: &Sink<Routed>, event: Event| {
            let r = Routed { valve, step, event };
            if wait {
                s.deliver(r)
            } else {
                s.offer(r)
            }
        };
        let output = event.is_output();
        if let (Some(p), true) = (&self.publish, output) {
            hand(p, event.clone());
        }
        let Some(r) = &self.record else {
            return;
        };
        if output {
            hand(&r.outputs, event);
        } else if !hand(&r.inputs, event) {
            // The first loss counts: everything the recording holds before it replays.
            let _ = (r.lost_from).compare_exchange(
                NONE_LOST,
                step,
                Ordering::Release,
                Ordering::Relaxed,
            );
        }
    }
}

/// [`RecordSinks::lost_from`] while no input is lost.
const NONE_LOST: u64 = u64::MAX;

/// The recording's queues: the run's inputs (never thinned: sized to hold most of a second of
/// a command flood while the recording thread takes none) and its outputs (thinned when the
/// recording thread falls behind).
#[derive(Debug, Clone)]
pub struct RecordSinks {
    pub inputs: Sink<Routed>,
    pub outputs: Sink<Routed>,
    /// The step of the first input lost ([`NONE_LOST`]: none).
    lost_from: Arc<AtomicU64>,
}

/// The recording thread's ends of [`RecordSinks`].
#[derive(Debug)]
pub struct RecordReceivers {
    pub inputs: SinkReceiver<Routed>,
    pub outputs: SinkReceiver<Routed>,
    lost_from: Arc<AtomicU64>,
}

impl RecordSinks {
    /// Queues for `inputs` and `outputs` events.
    pub fn bounded(inputs: usize, outputs: usize) -> (RecordSinks, RecordReceivers) {
        let (in_tx, in_rx) = Sink::bounded(inputs);
        let (out_tx, out_rx) = Sink::bounded(outputs);
        let lost_from = Arc::new(AtomicU64::new(NONE_LOST));
        let sinks = RecordSinks {
            inputs: in_tx,
            outputs: out_tx,
            lost_from: lost_from.clone(),
        };
        let receivers = RecordReceivers {
            inputs: in_rx,
            outputs: out_rx,
            lost_from,
        };
        (sinks, receivers)
    }

    /// Events of either queue dropped so far.
    pub fn dropped(&self) -> u64 {
        self.inputs.dropped() + self.outputs.dropped()
    }
}

impl RecordReceivers {
    /// The step before which the first lost input was to take effect, if one was lost. Read
    /// after taking outputs: an output queued after the loss finds it set.
    pub fn inputs_lost_from(&self) -> Option<u64> {
        let step = self.lost_from.load(Ordering::Acquire);
        (step != NONE_LOST).then_some(step)
    }

    /// Outputs and inputs dropped so far.
    pub fn dropped(&self) -> (u64, u64) {
        (self.outputs.dropped(), self.inputs.dropped())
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
    use std::time::Instant;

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
    fn recv_timeout_parks_until_an_offer_wakes_it() {
        let (sink, rx) = Sink::bounded(4);
        let consumer = std::thread::spawn(move || {
            let t0 = Instant::now();
            let got = rx.recv_timeout(Duration::from_secs(20));
            (
                got,
                t0.elapsed(),
                rx.recv_timeout(Duration::from_millis(20)),
            )
        });
        std::thread::sleep(Duration::from_millis(100));
        sink.offer(tick(7));
        let (got, waited, then) = consumer.join().unwrap();
        assert_eq!(got, Ok(tick(7)));
        assert!(waited < Duration::from_secs(10), "woken after {waited:?}");
        assert_eq!(then, Err(RecvTimeoutError::Timeout));
        // The receiver is gone: offers and deliveries are dropped, not queued or waited for.
        sink.offer(tick(8));
        sink.deliver(tick(9));
        assert_eq!(sink.dropped(), 2);
    }

    #[test]
    fn a_parked_consumer_wakes_when_a_sink_is_dropped_not_at_its_timeout() {
        // The node's shutdown: the loop drops its sinks as it stops; the publishing thread must
        // get to check its stop flag (another sink is left), the notice thread must see its
        // queue disconnected (none is left).
        let (sink, rx) = Sink::<Event>::bounded(4);
        let other = sink.clone();
        let shared = sink.shared.clone();
        let (first_tx, first_rx) = std::sync::mpsc::channel();
        let consumer = std::thread::spawn(move || {
            let t0 = Instant::now();
            first_tx
                .send((rx.recv_timeout(Duration::from_secs(20)), t0.elapsed()))
                .unwrap();
            let t1 = Instant::now();
            (rx.recv_timeout(Duration::from_secs(20)), t1.elapsed())
        });
        while shared.consumer.get().is_none() {
            std::thread::yield_now();
        }
        // Parked by now or about to be: either way the wake-up is not lost.
        drop(other);
        let (first, waited) = first_rx.recv().unwrap();
        assert_eq!(first, Err(RecvTimeoutError::Timeout));
        assert!(waited < Duration::from_secs(10), "woken after {waited:?}");
        drop(sink);
        let (second, waited) = consumer.join().unwrap();
        assert_eq!(second, Err(RecvTimeoutError::Disconnected));
        assert!(waited < Duration::from_secs(10), "woken after {waited:?}");
    }

    #[test]
    fn deliver_waits_for_room_and_loses_nothing() {
        let (sink, rx) = Sink::bounded(2);
        let producer = std::thread::spawn(move || (0..100).all(|n| sink.deliver(tick(n))));
        let mut got = Vec::new();
        while got.len() < 100 {
            got.extend(rx.recv_timeout(Duration::from_secs(10)));
        }
        assert!(producer.join().unwrap());
        assert_eq!(got, (0..100).map(tick).collect::<Vec<_>>());
        assert_eq!(rx.try_recv(), Err(TryRecvError::Disconnected));
    }

    #[test]
    fn publish_sink_gets_outputs_only_record_sinks_split_inputs_from_outputs() {
        let (p, prx) = Sink::bounded(8);
        let (r, rrx) = RecordSinks::bounded(8, 8);
        let mut sinks = Sinks::new(Some(p), Some(r));
        let change = Event::ParamChange(ParamChangeEvent {
            effective_tick: 3,
            name: "supply_pressure".into(),
            value: ParamValue::F64(6e5),
        });
        sinks.emit(Some(1), tick(1), false);
        sinks.emit(None, change.clone(), true);
        let routed = |valve, step, event| Routed { valve, step, event };
        assert_eq!(
            prx.try_iter().collect::<Vec<_>>(),
            vec![routed(Some(1), 0, tick(1))]
        );
        assert_eq!(
            rrx.outputs.try_iter().collect::<Vec<_>>(),
            vec![routed(Some(1), 0, tick(1))]
        );
        assert_eq!(
            rrx.inputs.try_iter().collect::<Vec<_>>(),
            vec![routed(None, 2, change)]
        );
        assert_eq!(rrx.inputs_lost_from(), None);
    }

    /// Steps count on through a reset, which restarts the ticks.
    #[test]
    fn steps_number_events_across_resets() {
        let mut steps = Steps::default();
        let of = |steps: &mut Steps, e: Event| steps.of(&e);
        assert_eq!(of(&mut steps, tick(1)), 0);
        assert_eq!(of(&mut steps, tick(40)), 39);
        assert_eq!(of(&mut steps, Event::Reset { after_tick: 40 }), 40);
        assert_eq!(of(&mut steps, tick(1)), 40);
        assert_eq!(of(&mut steps, Event::Stopped { after_tick: 5 }), 45);
    }

    /// The bug: one record queue for everything dropped commands with ticks under overload,
    /// and the recording could not tell which step the loss began at.
    #[test]
    fn a_full_input_queue_marks_the_first_lost_step_and_outputs_drop_alone() {
        let (r, rrx) = RecordSinks::bounded(2, 1);
        let mut sinks = Sinks::new(None, Some(r.clone()));
        let command = |effective_tick| Event::WatchdogTrip {
            effective_tick,
            failsafe_voltage: 5.0,
        };
        for t in 1..=3 {
            sinks.emit(Some(0), command(t), false);
            sinks.emit(Some(0), tick(t), false);
        }
        sinks.emit(Some(0), command(4), false);
        assert_eq!(rrx.dropped(), (2, 2));
        assert_eq!(r.dropped(), 4);
        assert_eq!(
            rrx.inputs_lost_from(),
            Some(2),
            "the third command, before step 2"
        );
        assert_eq!(rrx.inputs.try_iter().count(), 2);
    }
}
