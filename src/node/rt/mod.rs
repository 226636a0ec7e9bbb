//! The real-time loop: a dedicated thread that owns the bank of valves and joints
//! ([`Bank`](crate::model::Bank), up to [`MAX_VALVES`](crate::model::MAX_VALVES) valves) and
//! advances it one output tick at a time.
//!
//! - [`core`]: the decisions, without I/O. It is handed the time and the inputs and returns what
//!   to emit ([`Effect`]s); the tests drive it with simulated time.
//! - [`margin`]: how early to wake before a deadline, learned from the sleeps' lateness (pure).
//! - [`os`]: SCHED_FIFO, timer slack, the PM QoS request, the clocks and the deadline wait.
//! - [`stats`]: the counters and the lateness histogram shared with `/diagnostics`.
//! - this module: the driver, the thread ([`Loop`]) that reads the clocks, asks the OS for its
//!   scheduling, drains the [`Control`] queue, calls the core and hands its effects to the
//!   sinks, the atomics and the notice queue.
//!
//! Clock modes:
//! - `wall`: sleeps to absolute deadlines (`start + n·period`) on a SCHED_FIFO thread, because
//!   tokio's millisecond timer wheel cannot hold a 1 kHz loop. A tick that starts a period or
//!   more after its deadline is counted late; after a stall longer than [`RESYNC_AFTER`] the
//!   loop skips ahead and counts the skipped ticks as missed instead of bursting through them.
//! - Wake-up latency: by default (`cpu_dma_latency_us` -1) the loop leaves the system's power
//!   management alone. It sleeps with `clock_nanosleep(TIMER_ABSTIME)` to a point before each
//!   deadline and spins the rest; how early is learned ([`margin::SpinMargin`]) from how late
//!   its recent sleeps returned. The thread's timer slack is 1 ns (a normal thread's default
//!   of 50 µs would delay every wake-up; SCHED_FIFO threads have none). Opt-in: with
//!   `cpu_dma_latency_us` 0 or more the loop holds a PM QoS CPU-latency request
//!   (`/dev/cpu_dma_latency`), the standard knob of real-time Linux (cyclictest sets it too);
//!   at most [`os::NO_SPIN_LATENCY_US`] keeps idle CPUs polling and the loop sleeps right up to
//!   the deadline, at the price of idle CPUs that never sleep while the node runs. Measured
//!   with cyclictest on these 2-vCPU KVM machines (haltpoll idle driver), 1 kHz, SCHED_FIFO: a
//!   halted vCPU wakes in p50 43 µs / p99 152 µs, a polling one in p50 21 µs / p99 52 µs.
//! - `sim`: the same, at `real_time_factor` × real time (0 = no waiting); stamps are simulated time.
//! - `lockstep`: waits for `~/step` requests; each advances the model a given number of ticks.
//!
//! It never blocks on anything but its own deadline: inputs arrive through one bounded
//! [`Control`] queue that it drains without waiting at each tick; results leave through
//! [`Sinks::emit`] and notices through a [`Sink`] of their own (lock-free queues: a full one
//! drops and counts, [`Sink::offer`]), counters through atomics.

pub mod core;
pub mod margin;
pub mod os;
pub mod stats;

use std::sync::{
    atomic::{AtomicBool, AtomicU64, Ordering::Relaxed},
    mpsc::{Receiver, RecvTimeoutError, SyncSender, TryRecvError},
    Arc,
};
use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::Subscription;
use tokio::sync::oneshot;

use crate::model::{BankSpec, JointTarget};
use crate::msgs::{Float64, Float64MultiArray, JointState, StepRequest, Time};

pub use self::core::follow::{Ending, Feedback, Goal, Report, FEEDBACK_HZ};
pub use self::core::{
    ClockMode, Command, Core, Effect, LoopCounts, Notice, Now, Settings, StepError, StepReply,
    Update, ValveCounts, MAX_STEP_TICKS, RESYNC_AFTER,
};

use super::sink::{Event, Sink, Sinks};
use margin::SpinMargin;
pub use os::now_stamp;
pub use stats::{LoopStats, Window};

/// Why the OS refused one of the driver's requests.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("SCHED_FIFO refused: {0}")]
    Priority(std::io::Error),
    #[error("PR_SET_TIMERSLACK refused: {0}")]
    TimerSlack(std::io::Error),
    #[error("{}: {source}", os::CpuLatencyRequest::PATH)]
    CpuLatency { source: std::io::Error },
    #[error(
        "cpu_dma_latency_us = {us} does not fit the device's s32: allowed 0..={}",
        i32::MAX
    )]
    CpuLatencyRange { us: u32 },
}

/// Inputs to the loop.
#[derive(Debug)]
pub enum Control {
    /// A setpoint from `command_voltage` (or a valve's `name/command_voltage`).
    Command(Command),
    /// `command_voltages`: one setpoint per valve (NaN keeps one); `command.valve` unused.
    CommandAll { values: Vec<f64>, command: Command },
    /// A pressure setpoint, Pa, from `pressure_setpoint` (or a valve's
    /// `name/pressure_setpoint`).
    Pressure(Command),
    /// `pressure_setpoints`: one pressure setpoint per valve (NaN keeps one); `command.valve`
    /// and `command.value` unused.
    PressureAll { values: Vec<f64>, command: Command },
    /// Joint targets (`joint_commands`): (joint index, target), and how many entries named
    /// no joint of the bank (refused, counted); `command` carries the times only.
    Targets {
        targets: Vec<(usize, JointTarget)>,
        unknown: usize,
        command: Command,
    },
    /// `~/follow_joint_trajectory`: run a goal (preempting the active one), reporting to
    /// `reports`.
    Follow {
        goal: Box<Goal>,
        reports: tokio::sync::mpsc::Sender<Report>,
    },
    /// `~/follow_joint_trajectory`: cancel goal `id` if it runs.
    CancelFollow { id: u64 },
    /// A validated update of the settings and plants.
    Config(Box<Update>),
    /// Return the model to its initial state; replies with the last tick before the reset.
    Reset(oneshot::Sender<u64>),
    /// `lockstep`: apply the request's setpoints and advance its `ticks` ticks.
    Step {
        request: Box<StepRequest>,
        reply: oneshot::Sender<Result<StepReply, StepError>>,
    },
}

/// What the loop has to say: the core's notices, and the driver's about the OS.
#[derive(Debug)]
pub enum LoopNotice {
    Core(Notice),
    /// Whether the loop thread got a real-time scheduling class.
    Priority(Result<i32, Error>),
    /// The loop thread's timer slack could not be lowered.
    TimerSlack(Error),
    /// Whether the PM QoS CPU-latency request (µs) is held.
    CpuLatency(Result<u32, Error>),
}

/// Where the loop's effects go.
struct Outlets {
    sinks: Sinks,
    notices: Sink<LoopNotice>,
    stats: Arc<LoopStats>,
    /// `lockstep`: wait for room in the sinks instead of dropping (no deadline to keep).
    wait: bool,
    /// The action server's reports ([`Control::Follow`]); a full queue drops a report.
    follow: Option<tokio::sync::mpsc::Sender<Report>>,
}

impl Outlets {
    fn notify(&self, n: LoopNotice) {
        self.notices.offer(n);
    }

    /// Publishes the core's totals, then hands over (and clears) `effects` in order.
    fn flush(&mut self, core: &Core, effects: &mut Vec<Effect>) {
        self.stats.store(&core.counts());
        self.stats.store_valves(core.valve_counts());
        for e in effects.drain(..) {
            match e {
                Effect::Valve { valve, event } => self.sinks.emit(Some(valve), event, self.wait),
                Effect::Bank(event) => self.sinks.emit(None, event, self.wait),
                Effect::Notice(n) => self.notify(LoopNotice::Core(n)),
                Effect::Follow(r) => {
                    if let Some(tx) = &self.follow {
                        let _ = tx.try_send(r);
                    }
                }
            }
        }
    }
}

/// Everything the loop thread owns.
pub struct Loop {
    os: OsRequests,
    core: Core,
    outlets: Outlets,
    control: Receiver<Control>,
    stop: Arc<AtomicBool>,
    /// Reused for every call into the core (no allocation per tick).
    effects: Vec<Effect>,
}

/// What the driver asks of the OS, besides the core's settings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OsRequests {
    /// The PM QoS CPU wake-up latency to hold while the timed loop runs, µs; `None`: leave
    /// the system's setting alone.
    pub cpu_dma_latency_us: Option<u32>,
}

/// Where the loop's inputs come from and its outputs go.
pub struct Wiring {
    pub sinks: Sinks,
    pub stats: Arc<LoopStats>,
    pub control: Receiver<Control>,
    pub notices: Sink<LoopNotice>,
    pub stop: Arc<AtomicBool>,
    /// A split recording's seam ([`super::seam`]).
    pub seam: Option<Arc<super::seam::Seam>>,
}

impl Loop {
    /// The loop over the bank of `spec` with `settings`, asking the OS for `os`.
    pub fn new(spec: &BankSpec, settings: Settings, os: OsRequests, wiring: Wiring) -> Self {
        let Wiring {
            sinks,
            stats,
            control,
            notices,
            stop,
            seam,
        } = wiring;
        let wait = settings.clock_mode == ClockMode::Lockstep;
        Loop {
            os,
            core: Core::new(spec, settings).with_seam(seam),
            outlets: Outlets {
                sinks,
                notices,
                stats,
                wait,
                follow: None,
            },
            control,
            stop,
            effects: Vec::with_capacity(64),
        }
    }

    /// A `lockstep` loop that offers its events as a timed loop does, dropping what does not
    /// fit: overload made deterministic, for tests.
    #[cfg(test)]
    pub(crate) fn dropping(mut self) -> Self {
        self.outlets.wait = false;
        self
    }

    /// Runs until the stop flag is set; the last event says after which tick it stopped.
    pub fn run(mut self) {
        match self.core.settings().clock_mode {
            ClockMode::Lockstep => self.run_lockstep(),
            ClockMode::Wall | ClockMode::Sim => self.run_timed(),
        }
        let stopped = Event::Stopped {
            after_tick: self.core.last_tick(),
        };
        self.outlets.sinks.emit(None, stopped, true);
    }

    fn run_timed(&mut self) {
        let wall = self.core.settings().clock_mode == ClockMode::Wall;
        if wall {
            let priority = os::set_realtime_priority();
            let p = *priority.as_ref().unwrap_or(&0);
            self.outlets.stats.rt_priority.store(p, Relaxed);
            self.outlets.notify(LoopNotice::Priority(priority));
        }
        if let Err(e) = os::set_timer_slack() {
            self.outlets.notify(LoopNotice::TimerSlack(e));
        }
        // Held until the loop returns; only a loop that sleeps needs fast wake-ups.
        let latency = match self.os.cpu_dma_latency_us {
            Some(us) if self.core.poll_timeout().is_some() => self.hold_cpu_latency(us),
            _ => None,
        };
        // Without a fast-wake request the loop wakes early and spins, by a learned margin.
        let mut spin = (!os::CpuLatencyRequest::wakes_fast(latency.as_ref()))
            .then(|| SpinMargin::new(self.core.poll_timeout().unwrap_or_default()));
        let clock = os::LoopClock::start();
        while !self.stop.load(Relaxed) {
            if let Some(deadline) = self.core.poll_timeout() {
                let margin = spin.as_ref().map_or(Duration::ZERO, SpinMargin::margin);
                let oversleep = clock.wait_until(deadline, margin);
                if let (Some(spin), Some(o)) = (spin.as_mut(), oversleep) {
                    spin.record(o);
                }
            }
            let mono = clock.elapsed();
            self.drain_control();
            // `wall`: the tick's stamp, taken when the loop woke and took the setpoints.
            let wall = if wall { now_stamp() } else { Time::default() };
            let t0 = Instant::now();
            let late = self
                .core
                .handle_timeout(Now { mono, wall }, &mut self.effects);
            let stats = &self.outlets.stats;
            stats.record_step(t0.elapsed());
            if let Some(late) = late {
                stats.record_lateness(late);
            }
            self.outlets.flush(&self.core, &mut self.effects);
        }
    }

    /// Holds a PM QoS request for `us`, or says why not.
    fn hold_cpu_latency(&self, us: u32) -> Option<os::CpuLatencyRequest> {
        match os::CpuLatencyRequest::hold(us) {
            Ok(request) => {
                self.outlets.stats.cpu_latency_us.store(us.into(), Relaxed);
                self.outlets.notify(LoopNotice::CpuLatency(Ok(us)));
                Some(request)
            }
            Err(e) => {
                self.outlets.notify(LoopNotice::CpuLatency(Err(e)));
                None
            }
        }
    }

    fn run_lockstep(&mut self) {
        while !self.stop.load(Relaxed) {
            match self.control.recv_timeout(Duration::from_millis(50)) {
                Ok(c) => self.handle(c),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
    }

    fn drain_control(&mut self) {
        loop {
            match self.control.try_recv() {
                Ok(c) => self.handle(c),
                Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => return,
            }
        }
    }

    fn handle(&mut self, c: Control) {
        let out = &mut self.effects;
        match c {
            Control::Command(c) => self.core.command(c, out),
            Control::CommandAll { values, command } => self.core.command_all(values, command, out),
            Control::Pressure(c) => {
                self.core
                    .pressure(c.valve, c.value, c.receive_time, c.source_time, out);
            }
            Control::PressureAll { values, command: c } => {
                self.core
                    .pressure_all(&values, c.receive_time, c.source_time, out);
            }
            Control::Targets {
                targets,
                unknown,
                command: c,
            } => {
                for (joint, t) in targets {
                    self.core
                        .target(joint, t, c.receive_time, c.source_time, out);
                }
                (0..unknown).for_each(|_| self.core.refuse_target());
            }
            Control::Follow { goal, reports } => {
                self.core.follow(*goal, out);
                self.outlets.follow = Some(reports);
            }
            Control::CancelFollow { id } => self.core.cancel_follow(id, out),
            Control::Config(update) => self.core.configure(*update, out),
            Control::Reset(reply) => {
                let after_tick = self.core.reset(out);
                self.outlets.flush(&self.core, out);
                let _ = reply.send(after_tick);
            }
            Control::Step { request, reply } => {
                let _ = reply.send(self.step(&request));
            }
        }
        self.outlets.flush(&self.core, &mut self.effects);
    }

    /// `~/step`: each tick's effects leave before the next tick runs.
    fn step(&mut self, request: &StepRequest) -> Result<StepReply, StepError> {
        let result = self
            .core
            .begin_step(request, now_stamp(), &mut self.effects);
        self.outlets.flush(&self.core, &mut self.effects);
        for _ in 0..result? {
            let t0 = Instant::now();
            self.core.step_tick(&mut self.effects);
            self.outlets.stats.record_step(t0.elapsed());
            self.outlets.flush(&self.core, &mut self.effects);
        }
        self.core.last_step()
    }
}

/// Feeds the samples of a valve's `command_voltage` (`as_control`: [`Control::Command`]) or
/// `pressure_setpoint` ([`Control::Pressure`]) to the loop as setpoints of valve `valve`,
/// counting samples that did not decode and inputs lost to a full control queue.
pub async fn receive_setpoints(
    sub: Subscription<Float64>,
    (valve, as_control): (usize, fn(Command) -> Control),
    control: SyncSender<Control>,
    undecodable: Arc<AtomicU64>,
    dropped: Arc<AtomicU64>,
) {
    receive(sub, control, undecodable, dropped, move |msg, command| {
        as_control(Command {
            valve,
            value: msg.data,
            ..command
        })
    })
    .await
}

/// Feeds `command_voltages` arrays (`as_control`: a [`Control::CommandAll`]) or
/// `pressure_setpoints` arrays ([`Control::PressureAll`]) to the loop, one setpoint per valve,
/// counting as [`receive_setpoints`] does.
pub async fn receive_arrays(
    sub: Subscription<Float64MultiArray>,
    as_control: fn(Vec<f64>, Command) -> Control,
    control: SyncSender<Control>,
    undecodable: Arc<AtomicU64>,
    dropped: Arc<AtomicU64>,
) {
    receive(sub, control, undecodable, dropped, move |msg, command| {
        as_control(msg.data, command)
    })
    .await
}

/// Feeds `joint_commands` to the loop as the targets of the joints `joints` (the actuated
/// joints' names, in bank order), counting as [`receive_setpoints`] does.
pub async fn receive_joint_commands(
    sub: Subscription<JointState>,
    joints: Vec<String>,
    control: SyncSender<Control>,
    undecodable: Arc<AtomicU64>,
    dropped: Arc<AtomicU64>,
) {
    receive(sub, control, undecodable, dropped, move |msg, command| {
        let (targets, unknown) = targets_of(&msg, &joints);
        Control::Targets {
            targets,
            unknown,
            command,
        }
    })
    .await
}

/// The targets of a `joint_commands` message: each entry whose name is one of `joints`, with
/// its `position` and, where the message has one per name, its `velocity` and `effort` as
/// feed-forward (else 0); and how many entries it refuses: names no joint has, or every entry
/// when `position` has not one value per name.
pub fn targets_of(msg: &JointState, joints: &[String]) -> (Vec<(usize, JointTarget)>, usize) {
    let n = msg.name.len();
    if msg.position.len() != n {
        return (Vec::new(), n);
    }
    let per_name = |v: &[f64], i: usize| if v.len() == n { v[i] } else { 0.0 };
    let targets: Vec<(usize, JointTarget)> = (msg.name.iter().enumerate())
        .filter_map(|(i, name)| {
            let joint = joints.iter().position(|j| j == name)?;
            let t = JointTarget {
                position: msg.position[i],
                velocity: per_name(&msg.velocity, i),
                effort: per_name(&msg.effort, i),
            };
            Some((joint, t))
        })
        .collect();
    let unknown = n - targets.len();
    (targets, unknown)
}

/// Reads `sub` until it ends, handing each sample to the loop as `control(sample, command)`,
/// where `command` carries the receive and source times.
async fn receive<M: serde::de::DeserializeOwned + 'static>(
    sub: Subscription<M>,
    control: SyncSender<Control>,
    undecodable: Arc<AtomicU64>,
    dropped: Arc<AtomicU64>,
    to_control: impl Fn(M, Command) -> Control,
) {
    let stream = sub.async_stream();
    futures::pin_mut!(stream);
    while let Some(r) = stream.next().await {
        match r {
            Ok((msg, info)) => {
                let command = Command {
                    valve: 0,
                    value: f64::NAN,
                    receive_time: now_stamp(),
                    source_time: info
                        .source_timestamp()
                        .map(|t| Time::from_nanos(t.to_nanos())),
                };
                if control.try_send(to_control(msg, command)).is_err() {
                    dropped.fetch_add(1, Relaxed);
                }
            }
            Err(_) => {
                undecodable.fetch_add(1, Relaxed);
            }
        }
    }
}

#[cfg(test)]
mod tests;
