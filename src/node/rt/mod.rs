//! The real-time loop: a dedicated thread that owns the [`Valve`] and advances it one output
//! tick at a time.
//!
//! - `wall`: sleeps to absolute deadlines (`start + n·period`) on a SCHED_FIFO thread, because
//!   tokio's millisecond timer wheel cannot hold a 1 kHz loop (see `shared/notes`). A tick that
//!   starts a period or more after its deadline is counted late; after a stall longer than
//!   [`RESYNC_AFTER`] the loop skips ahead and counts the skipped ticks as missed instead of
//!   bursting through them.
//! - Wake-up latency: while it runs, the timed loop holds a PM QoS CPU-latency request
//!   (`/dev/cpu_dma_latency`, parameter `cpu_dma_latency_us`, default 0), the standard knob of
//!   real-time Linux (cyclictest sets it too). Measured with cyclictest on these 2-vCPU KVM
//!   machines (haltpoll idle driver), 1 kHz, SCHED_FIFO: a halted vCPU wakes in p50 43 µs /
//!   p99 152 µs, a polling one in p50 21 µs / p99 52 µs; a bare 1 kHz wake costs 3.1 % and
//!   1.9 % of a core respectively. Holding the request, the loop sleeps right up to the
//!   deadline; without it (no root, or -1) it wakes [`SPIN_MARGIN`] early and spins the rest,
//!   which buys back part of the jitter for about 6 % of a core.
//! - `sim`: the same, at `real_time_factor` × real time (0 = no waiting); stamps are simulated time.
//! - `lockstep`: waits for `~/step` requests; each advances the model a given number of ticks.
//!
//! It never blocks on anything but its own deadline: inputs arrive through one bounded
//! [`Control`] queue that it drains without waiting at each tick; results leave through
//! [`Sinks::emit`] (`try_send`), log notices through a bounded queue, counters through atomics.

use std::sync::{
    atomic::{AtomicBool, AtomicI32, AtomicI64, AtomicU32, AtomicU64, Ordering::Relaxed},
    mpsc::{Receiver, RecvTimeoutError, SyncSender, TryRecvError},
    Arc,
};
use std::time::{Duration, Instant, SystemTime};

use ros2_client::ParameterValue;
use tokio::sync::oneshot;

use crate::model::{CommandOutcome, Valve};
use crate::msgs::Time;

use super::params::{ClockMode, Config};
use super::sink::{CommandEvent, Event, ParamChangeEvent, Sinks, TickEvent};

/// How early the loop wakes before a deadline to spin the rest when it holds no PM QoS request
/// with a latency of at most [`NO_SPIN_LATENCY_US`]: covers the wake-up from a halted CPU.
/// Measured on these VMs: 20 µs under SCHED_FIFO gave p50 11 µs / p99 566 µs against 2 µs /
/// 189 µs with 60 µs.
pub const SPIN_MARGIN: Duration = Duration::from_micros(60);
/// A held CPU-latency request at or below this (µs) keeps idle CPUs polling, which wakes the
/// loop fast enough without spinning.
pub const NO_SPIN_LATENCY_US: u32 = 10;
/// A stall longer than this is not caught up: the loop skips ahead and counts missed ticks.
pub const RESYNC_AFTER: Duration = Duration::from_millis(100);
/// Largest `ticks` one `~/step` call may ask for.
pub const MAX_STEP_TICKS: u32 = 10_000_000;

/// Inputs to the loop.
#[derive(Debug)]
pub enum Control {
    /// A setpoint from `command_voltage`.
    Command {
        value: f64,
        receive_time: Time,
        source_time: Option<Time>,
    },
    /// A validated new configuration and the changes that produced it.
    Config {
        config: Box<Config>,
        changes: Vec<(String, ParameterValue)>,
    },
    /// Return the model to its initial state; replies with the last tick before the reset.
    Reset(oneshot::Sender<u64>),
    /// `lockstep`: apply `command` (NaN = keep the setpoint) and advance `ticks` ticks.
    Step {
        command: f64,
        ticks: u32,
        reply: oneshot::Sender<Result<TickEvent, String>>,
    },
}

/// Things worth a rosout line, sent by the loop without waiting.
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    WatchdogTripped {
        timeout_s: f64,
        failsafe_voltage: f64,
    },
    WatchdogRecovered {
        voltage: f64,
    },
    Resynchronised {
        skipped_ticks: u64,
    },
    ParamsRejectedByModel(String),
    /// Whether the loop thread got a real-time scheduling class.
    Priority(Result<i32, String>),
    /// Whether the PM QoS CPU-latency request (µs) is held.
    CpuLatency(Result<u32, String>),
}

/// A PM QoS CPU-latency request: the kernel honours it while the file stays open.
struct CpuLatencyRequest {
    us: u32,
    _file: std::fs::File,
}

impl CpuLatencyRequest {
    const PATH: &'static str = "/dev/cpu_dma_latency";

    /// Asks that idle CPUs wake within `us` microseconds (the device takes a binary s32).
    fn hold(us: u32) -> Result<Self, String> {
        use std::io::Write;
        let value = i32::try_from(us).map_err(|e| e.to_string())?;
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(Self::PATH)
            .map_err(|e| format!("{}: {e}", Self::PATH))?;
        f.write_all(&value.to_ne_bytes())
            .map_err(|e| format!("{}: {e}", Self::PATH))?;
        Ok(CpuLatencyRequest { us, _file: f })
    }
}

/// SCHED_FIFO priority of the `wall` loop thread (below the kernel's IRQ threads at 50 on
/// PREEMPT_RT kernels is customary; the loop sleeps ~94 % of each period, so it cannot starve
/// the machine).
pub const RT_PRIORITY: i32 = 40;

/// Moves the calling thread to SCHED_FIFO at [`RT_PRIORITY`]; needs CAP_SYS_NICE or an rtprio
/// limit, otherwise the loop keeps the normal scheduler (and says so).
fn set_realtime_priority() -> Result<i32, String> {
    let param = libc::sched_param {
        sched_priority: RT_PRIORITY,
    };
    // SAFETY: plain syscall on the calling thread with a valid sched_param.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(RT_PRIORITY)
    } else {
        Err(std::io::Error::from_raw_os_error(rc).to_string())
    }
}

/// Number of lateness histogram buckets: 1 µs wide up to 1 ms, then 100 µs wide to ~105 ms.
const BUCKETS: usize = 2048;

/// Counters shared with `/diagnostics`; written by the loop with relaxed atomics only.
#[derive(Debug)]
pub struct LoopStats {
    pub ticks: AtomicU64,
    pub late_ticks: AtomicU64,
    pub missed_ticks: AtomicU64,
    pub commands: AtomicU64,
    pub clamped: AtomicU64,
    pub rejected: AtomicU64,
    pub non_finite_outputs: AtomicU64,
    pub watchdog_tripped: AtomicBool,
    pub watchdog_trips: AtomicU64,
    /// SCHED_FIFO priority of the loop thread, 0 when it runs under the normal scheduler.
    pub rt_priority: AtomicI32,
    /// The PM QoS CPU-latency request the loop holds, µs; -1 when none.
    pub cpu_latency_us: AtomicI64,
    /// Stamp of the last tick, ns.
    pub last_stamp_ns: AtomicI64,
    /// Longest model step (all substeps) since the last [`LoopStats::take_window`], ns.
    max_step_ns: AtomicU64,
    /// Tick-start lateness (actual start − deadline) since the last window.
    lateness: Box<[AtomicU32]>,
}

/// Lateness percentiles of one diagnostics window.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Window {
    pub samples: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    pub max_step_us: f64,
}

fn bucket_of(us: u64) -> usize {
    if us < 1000 {
        us as usize
    } else {
        (1000 + (us - 1000) / 100).min(BUCKETS as u64 - 1) as usize
    }
}

/// Upper edge of a bucket, µs.
fn bucket_upper_us(b: usize) -> f64 {
    if b < 1000 {
        (b + 1) as f64
    } else {
        (1000 + (b - 999) * 100) as f64
    }
}

impl Default for LoopStats {
    fn default() -> Self {
        LoopStats {
            ticks: AtomicU64::new(0),
            late_ticks: AtomicU64::new(0),
            missed_ticks: AtomicU64::new(0),
            commands: AtomicU64::new(0),
            clamped: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            non_finite_outputs: AtomicU64::new(0),
            watchdog_tripped: AtomicBool::new(false),
            watchdog_trips: AtomicU64::new(0),
            rt_priority: AtomicI32::new(0),
            cpu_latency_us: AtomicI64::new(-1),
            last_stamp_ns: AtomicI64::new(0),
            max_step_ns: AtomicU64::new(0),
            lateness: (0..BUCKETS).map(|_| AtomicU32::new(0)).collect(),
        }
    }
}

impl LoopStats {
    fn record_lateness(&self, late: Duration) {
        let b = bucket_of(late.as_micros() as u64);
        self.lateness[b].fetch_add(1, Relaxed);
    }

    /// Reads and clears the lateness histogram and the step-time maximum.
    pub fn take_window(&self) -> Window {
        let counts: Vec<u64> = self
            .lateness
            .iter()
            .map(|c| c.swap(0, Relaxed) as u64)
            .collect();
        let samples: u64 = counts.iter().sum();
        let max_step_us = self.max_step_ns.swap(0, Relaxed) as f64 / 1e3;
        if samples == 0 {
            return Window {
                max_step_us,
                ..Window::default()
            };
        }
        let quantile = |q: f64| {
            let rank = ((samples as f64) * q).ceil().max(1.0) as u64;
            let mut seen = 0;
            for (b, c) in counts.iter().enumerate() {
                seen += c;
                if seen >= rank {
                    return bucket_upper_us(b);
                }
            }
            bucket_upper_us(BUCKETS - 1)
        };
        let max_bucket = counts.iter().rposition(|c| *c > 0).unwrap_or(0);
        Window {
            samples,
            p50_us: quantile(0.5),
            p99_us: quantile(0.99),
            max_us: bucket_upper_us(max_bucket),
            max_step_us,
        }
    }
}

/// System time as a ROS stamp.
pub fn now_stamp() -> Time {
    let ns = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or_default();
    Time::from_nanos(ns)
}

/// Everything the loop thread owns.
pub struct Loop {
    valve: Valve,
    config: Config,
    sinks: Sinks,
    stats: Arc<LoopStats>,
    control: Receiver<Control>,
    notices: SyncSender<Notice>,
    stop: Arc<AtomicBool>,
    /// `tick` of the model's last output (0 after start and reset).
    last_tick: u64,
    /// Ticks since start, never reset: the simulated clock of `sim` and `lockstep`.
    clock_ticks: u64,
    /// Watchdog: ticks since the last command, armed by the first command.
    since_command: u64,
    armed: bool,
    /// The last tick, for `~/step` with 0 ticks.
    last: Option<TickEvent>,
}

impl Loop {
    pub fn new(
        config: Config,
        sinks: Sinks,
        stats: Arc<LoopStats>,
        control: Receiver<Control>,
        notices: SyncSender<Notice>,
        stop: Arc<AtomicBool>,
    ) -> Result<Self, String> {
        let valve = Valve::new(config.valve.clone()).map_err(|e| e.to_string())?;
        Ok(Loop {
            valve,
            config,
            sinks,
            stats,
            control,
            notices,
            stop,
            last_tick: 0,
            clock_ticks: 0,
            since_command: 0,
            armed: false,
            last: None,
        })
    }

    fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.config.valve.rate_hz)
    }

    /// Runs until the stop flag is set.
    pub fn run(mut self) {
        match self.config.node.clock_mode {
            ClockMode::Lockstep => self.run_lockstep(),
            ClockMode::Wall | ClockMode::Sim => self.run_timed(),
        }
    }

    fn wall_period(&self) -> Option<Duration> {
        match self.config.node.clock_mode {
            ClockMode::Sim if self.config.node.real_time_factor == 0.0 => None,
            ClockMode::Sim => Some(self.period().div_f64(self.config.node.real_time_factor)),
            _ => Some(self.period()),
        }
    }

    fn run_timed(&mut self) {
        if self.config.node.clock_mode == ClockMode::Wall {
            let priority = set_realtime_priority();
            self.stats
                .rt_priority
                .store(*priority.as_ref().unwrap_or(&0), Relaxed);
            self.notify(Notice::Priority(priority));
        }
        let mut wall_period = self.wall_period();
        // Held until the loop returns; only a loop that sleeps needs fast wake-ups.
        let latency = match (self.config.node.cpu_dma_latency_us, wall_period) {
            (Some(us), Some(_)) => self.hold_cpu_latency(us),
            _ => None,
        };
        let spin = match &latency {
            Some(request) if request.us <= NO_SPIN_LATENCY_US => Duration::ZERO,
            _ => SPIN_MARGIN,
        };
        let mut next = Instant::now() + wall_period.unwrap_or_default();
        while !self.stop.load(Relaxed) {
            if let Some(period) = wall_period {
                wait_until(next, spin);
                let late = Instant::now().saturating_duration_since(next);
                self.stats.record_lateness(late);
                if late >= period {
                    self.stats.late_ticks.fetch_add(1, Relaxed);
                }
                if late > RESYNC_AFTER.max(period * 10) {
                    let skipped = (late.as_nanos() / period.as_nanos()) as u64;
                    next += period * skipped as u32;
                    self.stats.missed_ticks.fetch_add(skipped, Relaxed);
                    self.notify(Notice::Resynchronised {
                        skipped_ticks: skipped,
                    });
                }
                next += period;
            }
            self.drain_control();
            self.tick(false);
            let p = self.wall_period();
            if p != wall_period {
                // real_time_factor changed: restart the deadline series from now.
                wall_period = p;
                next = Instant::now() + p.unwrap_or_default();
            }
        }
    }

    /// Holds a PM QoS request for `us`, or says why not.
    fn hold_cpu_latency(&self, us: u32) -> Option<CpuLatencyRequest> {
        match CpuLatencyRequest::hold(us) {
            Ok(request) => {
                self.stats.cpu_latency_us.store(us.into(), Relaxed);
                self.notify(Notice::CpuLatency(Ok(us)));
                Some(request)
            }
            Err(e) => {
                self.notify(Notice::CpuLatency(Err(e)));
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
        let lockstep = self.config.node.clock_mode == ClockMode::Lockstep;
        match c {
            Control::Command {
                value,
                receive_time,
                source_time,
            } => self.command(value, receive_time, source_time, lockstep),
            Control::Config { config, changes } => {
                if config.valve != self.config.valve {
                    if let Err(e) = self.valve.update_params(config.valve.clone()) {
                        self.notify(Notice::ParamsRejectedByModel(e.to_string()));
                        return;
                    }
                }
                self.config = *config;
                for (name, value) in changes {
                    let e = Event::ParamChange(ParamChangeEvent {
                        effective_tick: self.last_tick + 1,
                        name,
                        value,
                    });
                    self.sinks.emit(e, lockstep);
                }
            }
            Control::Reset(reply) => {
                let after_tick = self.last_tick;
                self.valve.reset();
                self.last_tick = 0;
                self.since_command = 0;
                self.armed = false;
                self.last = None;
                self.set_tripped(false);
                self.sinks.emit(Event::Reset { after_tick }, lockstep);
                let _ = reply.send(after_tick);
            }
            Control::Step {
                command,
                ticks,
                reply,
            } => {
                let _ = reply.send(self.step(command, ticks));
            }
        }
    }

    fn step(&mut self, command: f64, ticks: u32) -> Result<TickEvent, String> {
        if self.config.node.clock_mode != ClockMode::Lockstep {
            return Err(format!(
                "~/step works only with clock_mode lockstep (this node runs `{}`); start it with \
                 -p clock_mode:=lockstep",
                self.config.node.clock_mode
            ));
        }
        if ticks > MAX_STEP_TICKS {
            return Err(format!(
                "ticks = {ticks} is more than {MAX_STEP_TICKS} per call"
            ));
        }
        if !command.is_nan() {
            self.command(command, now_stamp(), None, true);
        }
        for _ in 0..ticks {
            self.tick(true);
        }
        self.last
            .ok_or_else(|| "no tick has run yet: ask for at least one tick".to_string())
    }

    fn command(&mut self, value: f64, receive_time: Time, source_time: Option<Time>, wait: bool) {
        let outcome = self.valve.command(value);
        self.stats.commands.fetch_add(1, Relaxed);
        if outcome != CommandOutcome::Rejected {
            self.since_command = 0;
            self.armed = true;
            if self.stats.watchdog_tripped.load(Relaxed) {
                self.set_tripped(false);
                self.notify(Notice::WatchdogRecovered { voltage: value });
            }
        }
        let e = Event::Command(CommandEvent {
            receive_time,
            source_time,
            value,
            effective_tick: self.last_tick + 1,
            outcome,
        });
        self.sinks.emit(e, wait);
    }

    fn set_tripped(&self, tripped: bool) {
        self.stats.watchdog_tripped.store(tripped, Relaxed);
    }

    fn watchdog(&mut self, wait: bool) {
        let timeout = self.config.node.command_timeout;
        if timeout <= 0.0 || !self.armed || self.stats.watchdog_tripped.load(Relaxed) {
            return;
        }
        let limit = (timeout * self.config.valve.rate_hz).round().max(1.0) as u64;
        if self.since_command >= limit {
            let v = self.config.node.failsafe_voltage;
            self.valve.command(v);
            self.set_tripped(true);
            self.stats.watchdog_trips.fetch_add(1, Relaxed);
            self.sinks.emit(
                Event::WatchdogTrip {
                    effective_tick: self.last_tick + 1,
                    failsafe_voltage: v,
                },
                wait,
            );
            self.notify(Notice::WatchdogTripped {
                timeout_s: timeout,
                failsafe_voltage: v,
            });
        }
    }

    fn tick(&mut self, wait: bool) {
        self.watchdog(wait);
        // `wall`: the system time at which the tick starts, i.e. when the loop woke and took the
        // setpoint (the sample's acquisition time), not after the model's step.
        let wall_stamp = (self.config.node.clock_mode == ClockMode::Wall).then(now_stamp);
        let t0 = Instant::now();
        let output = self.valve.step();
        let step_ns = t0.elapsed().as_nanos() as u64;
        self.stats.max_step_ns.fetch_max(step_ns, Relaxed);
        self.last_tick = output.tick;
        self.clock_ticks += 1;
        self.since_command = self.since_command.saturating_add(1);
        // `sim` and `lockstep`: simulated time since start.
        let stamp = wall_stamp.unwrap_or_else(|| {
            Time::from_nanos(
                (self.clock_ticks as f64 * 1e9 / self.config.valve.rate_hz).round() as i64,
            )
        });
        let s = &self.stats;
        s.ticks.fetch_add(1, Relaxed);
        s.clamped.store(output.clamped_commands, Relaxed);
        s.rejected.store(output.rejected_commands, Relaxed);
        s.last_stamp_ns.store(stamp.to_nanos(), Relaxed);
        if !output_is_finite(&output) {
            s.non_finite_outputs.fetch_add(1, Relaxed);
        }
        let t = TickEvent { output, stamp };
        self.last = Some(t);
        self.sinks.emit(Event::Tick(t), wait);
    }

    fn notify(&self, n: Notice) {
        let _ = self.notices.try_send(n);
    }
}

/// Every float the node publishes is finite.
pub fn output_is_finite(o: &crate::model::Output) -> bool {
    [
        o.command_voltage,
        o.applied_voltage,
        o.control_force,
        o.spool_position,
        o.spool_velocity,
        o.opening,
        o.mass_flow,
        o.volume_flow,
        o.standard_volume_flow,
        o.pressure_a,
        o.pressure_b,
        o.supply_pressure,
        o.exhaust_pressure,
        o.gas_dynamic_force,
    ]
    .iter()
    .chain(o.edge_mass_flow.iter())
    .all(|x| x.is_finite())
}

/// Sleeps until `margin` before `deadline`, then spins to it.
fn wait_until(deadline: Instant, margin: Duration) {
    let now = Instant::now();
    if deadline > now + margin {
        std::thread::sleep(deadline - now - margin);
    }
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::params::Config;
    use crate::node::sink::Sink;

    fn lockstep_loop() -> (Loop, crate::node::sink::SinkReceiver) {
        let (mut config, _) = Config::from_assignments(&[]).unwrap();
        config.node.clock_mode = ClockMode::Lockstep;
        config.node.command_timeout = 0.01;
        let (sink, rx) = Sink::bounded(100_000);
        let (_ctl_tx, ctl_rx) = std::sync::mpsc::sync_channel(1);
        let (ntx, _nrx) = std::sync::mpsc::sync_channel(16);
        let l = Loop::new(
            config,
            Sinks {
                publish: None,
                record: Some(sink),
            },
            Arc::default(),
            ctl_rx,
            ntx,
            Arc::default(),
        )
        .unwrap();
        (l, rx)
    }

    #[test]
    fn lockstep_is_deterministic() {
        let run = || {
            let (mut l, _rx) = lockstep_loop();
            let mut states = Vec::new();
            for (v, n) in [(7.5, 30), (f64::NAN, 5), (2.5, 40), (1e9, 3), (-3.0, 2)] {
                states.push(l.step(v, n).unwrap().output);
            }
            states
        };
        let a = run();
        let b = run();
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        assert_eq!(a[0].tick, 30);
        assert_eq!(a[4].tick, 80);
    }

    #[test]
    fn events_carry_effective_ticks_and_watchdog_trips() {
        let (mut l, rx) = lockstep_loop();
        l.step(7.5, 3).unwrap();
        // 0.01 s at the preset's rate, then the watchdog applies the fail-safe.
        let limit = (0.01 * l.config.valve.rate_hz).round() as u32;
        l.step(f64::NAN, limit + 2).unwrap();
        assert!(l.stats.watchdog_tripped.load(Relaxed));
        let events: Vec<Event> = rx.try_iter().collect();
        assert!(matches!(
            events[0],
            Event::Command(CommandEvent {
                value: 7.5,
                effective_tick: 1,
                outcome: CommandOutcome::Accepted,
                ..
            })
        ));
        let trip = events
            .iter()
            .find_map(|e| match e {
                Event::WatchdogTrip { effective_tick, .. } => Some(*effective_tick),
                _ => None,
            })
            .unwrap();
        assert_eq!(trip, limit as u64 + 1);
        // A command recovers.
        l.step(6.0, 1).unwrap();
        assert!(!l.stats.watchdog_tripped.load(Relaxed));
    }

    #[test]
    fn step_needs_lockstep_and_bounds_ticks() {
        let (mut l, _rx) = lockstep_loop();
        assert!(l
            .step(5.0, MAX_STEP_TICKS + 1)
            .unwrap_err()
            .contains("ticks"));
        l.config.node.clock_mode = ClockMode::Wall;
        assert!(l.step(5.0, 1).unwrap_err().contains("lockstep"));
    }

    #[test]
    fn lateness_window_percentiles() {
        let s = LoopStats::default();
        for us in 0..100u64 {
            s.record_lateness(Duration::from_micros(us));
        }
        s.record_lateness(Duration::from_millis(5));
        let w = s.take_window();
        assert_eq!(w.samples, 101);
        assert_eq!(w.p50_us, 51.0);
        assert_eq!(w.p99_us, 100.0);
        assert_eq!(w.max_us, 5100.0); // upper edge of the [5000, 5100) µs bucket
        assert_eq!(s.take_window().samples, 0);
    }
}
