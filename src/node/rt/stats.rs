//! The loop's counters and tick-lateness histogram, shared with `/diagnostics`: written by the
//! loop thread with relaxed atomics only, read once a second.

use std::sync::atomic::{
    AtomicBool, AtomicI32, AtomicI64, AtomicU32, AtomicU64, Ordering::Relaxed,
};
use std::time::Duration;

use super::core::{LoopCounts, ValveCounts};

/// Number of lateness histogram buckets: 1 µs wide up to 1 ms, then 100 µs wide to ~105 ms.
const BUCKETS: usize = 2048;

/// Counters shared with `/diagnostics`; written by the loop with relaxed atomics only.
#[derive(Debug)]
pub struct LoopStats {
    pub ticks: AtomicU64,
    pub late_ticks: AtomicU64,
    pub missed_ticks: AtomicU64,
    pub commands: AtomicU64,
    pub command_arrays: AtomicU64,
    pub rejected_arrays: AtomicU64,
    /// The setpoints' counts ([`LoopCounts`]).
    pub commands_refused: AtomicU64,
    pub pressure_setpoints: AtomicU64,
    pub pressure_setpoints_refused: AtomicU64,
    pub rejected_pressure_arrays: AtomicU64,
    pub targets: AtomicU64,
    pub targets_refused: AtomicU64,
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
    /// Longest tick computation (watchdog, model step with all substeps, the tick's events)
    /// since the last [`LoopStats::take_window`], ns.
    max_step_ns: AtomicU64,
    /// Tick-start lateness (actual start − deadline) since the last window.
    lateness: Box<[AtomicU32]>,
    /// Each valve's counters, in bank order.
    pub valves: Box<[ValveStats]>,
}

/// One valve's counters.
#[derive(Debug, Default)]
pub struct ValveStats {
    pub commands: AtomicU64,
    pub watchdog_tripped: AtomicBool,
    pub watchdog_trips: AtomicU64,
}

impl ValveStats {
    /// A snapshot.
    pub fn load(&self) -> ValveCounts {
        ValveCounts {
            commands: self.commands.load(Relaxed),
            tripped: self.watchdog_tripped.load(Relaxed),
            trips: self.watchdog_trips.load(Relaxed),
        }
    }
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
        LoopStats::new(1)
    }
}

impl LoopStats {
    /// Counters of a bank of `valves` valves.
    pub fn new(valves: usize) -> Self {
        LoopStats {
            valves: (0..valves).map(|_| ValveStats::default()).collect(),
            ticks: AtomicU64::new(0),
            late_ticks: AtomicU64::new(0),
            missed_ticks: AtomicU64::new(0),
            commands: AtomicU64::new(0),
            command_arrays: AtomicU64::new(0),
            rejected_arrays: AtomicU64::new(0),
            commands_refused: AtomicU64::new(0),
            pressure_setpoints: AtomicU64::new(0),
            pressure_setpoints_refused: AtomicU64::new(0),
            rejected_pressure_arrays: AtomicU64::new(0),
            targets: AtomicU64::new(0),
            targets_refused: AtomicU64::new(0),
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

    /// Publishes each valve's totals, in bank order.
    pub fn store_valves(&self, counts: impl Iterator<Item = ValveCounts>) {
        for (s, c) in self.valves.iter().zip(counts) {
            s.commands.store(c.commands, Relaxed);
            s.watchdog_tripped.store(c.tripped, Relaxed);
            s.watchdog_trips.store(c.trips, Relaxed);
        }
    }

    /// Publishes the core's totals (the loop thread is the only writer).
    pub fn store(&self, c: &LoopCounts) {
        self.ticks.store(c.ticks, Relaxed);
        self.late_ticks.store(c.late_ticks, Relaxed);
        self.missed_ticks.store(c.missed_ticks, Relaxed);
        self.commands.store(c.commands, Relaxed);
        self.command_arrays.store(c.command_arrays, Relaxed);
        self.rejected_arrays.store(c.rejected_arrays, Relaxed);
        self.commands_refused.store(c.commands_refused, Relaxed);
        self.pressure_setpoints.store(c.pressure_setpoints, Relaxed);
        self.pressure_setpoints_refused
            .store(c.pressure_setpoints_refused, Relaxed);
        self.rejected_pressure_arrays
            .store(c.rejected_pressure_arrays, Relaxed);
        self.targets.store(c.targets, Relaxed);
        self.targets_refused.store(c.targets_refused, Relaxed);
        self.clamped.store(c.clamped, Relaxed);
        self.rejected.store(c.rejected, Relaxed);
        self.non_finite_outputs.store(c.non_finite_outputs, Relaxed);
        self.watchdog_tripped.store(c.watchdog_tripped, Relaxed);
        self.watchdog_trips.store(c.watchdog_trips, Relaxed);
        self.last_stamp_ns.store(c.last_stamp.to_nanos(), Relaxed);
    }

    /// Adds one tick-start lateness sample.
    pub fn record_lateness(&self, late: Duration) {
        let b = bucket_of(late.as_micros() as u64);
        self.lateness[b].fetch_add(1, Relaxed);
    }

    /// Notes how long one tick's computation took.
    pub fn record_step(&self, took: Duration) {
        self.max_step_ns.fetch_max(took.as_nanos() as u64, Relaxed);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lateness_window_percentiles() {
        let s = LoopStats::default();
        for us in 0..100u64 {
            s.record_lateness(Duration::from_micros(us));
        }
        s.record_lateness(Duration::from_millis(5));
        s.record_step(Duration::from_micros(7));
        s.record_step(Duration::from_micros(3));
        let w = s.take_window();
        assert_eq!(w.samples, 101);
        assert_eq!(w.p50_us, 51.0);
        assert_eq!(w.p99_us, 100.0);
        assert_eq!(w.max_us, 5100.0); // upper edge of the [5000, 5100) µs bucket
        assert_eq!(w.max_step_us, 7.0);
        let w = s.take_window();
        assert_eq!((w.samples, w.max_step_us), (0, 0.0));
    }
}
