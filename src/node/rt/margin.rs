//! How early the timed loop wakes before a deadline to spin the rest, learned from how late its
//! sleeps return. Pure: the driver hands it each measured oversleep (the wake-up time minus the
//! requested one) and asks for the margin; no clock or syscall here.
//!
//! A wake-up later than the margin starts the tick late; every microsecond of margin not used
//! up by the oversleep is spun, at full CPU. So the margin follows a high quantile
//! ([`QUANTILE`]) of the oversleeps of the last window (about one second of ticks), plus
//! [`HEADROOM`], within [`MIN`]..=[`MAX`]: small on a machine that wakes fast (a polling CPU, a
//! held PM QoS request, SCHED_FIFO), larger where the wake-up from a halted CPU is slow.

use std::time::Duration;

/// The oversleep quantile the margin covers (the rest of the wake-ups start their tick late).
pub const QUANTILE: f64 = 0.95;
/// Added to the quantile: the spin loop's own granularity and the clock read.
pub const HEADROOM: Duration = Duration::from_micros(5);
/// Bounds of the learned margin. It only ever shrinks below the old fixed 60 µs: where wake-ups
/// are slower (no SCHED_FIFO on a busy machine), spinning longer cost up to twice the CPU
/// (18 % against 11 % of a core, tests/bench) without a better p99.
pub const MIN: Duration = Duration::from_micros(5);
pub const MAX: Duration = Duration::from_micros(60);
/// The margin before the first window closed: the fixed margin the loop used before it learned.
pub const INITIAL: Duration = MAX;

/// The learned spin margin of one loop.
#[derive(Debug, Clone)]
pub struct SpinMargin {
    /// Oversleeps of the current window, ns (saturated); capacity reserved once.
    samples: Vec<u32>,
    window: usize,
    margin: Duration,
}

impl SpinMargin {
    /// An estimator whose window is about one second of ticks at `period` (100 to 100 000).
    pub fn new(period: Duration) -> Self {
        let per_second = 1.0 / period.as_secs_f64().max(1e-9);
        let window = per_second.round().clamp(100.0, 100_000.0) as usize;
        SpinMargin {
            samples: Vec::with_capacity(window),
            window,
            margin: INITIAL,
        }
    }

    /// How early to wake before the next deadline.
    pub fn margin(&self) -> Duration {
        self.margin
    }

    /// Notes how long after its requested time one sleep returned; closes the window (and
    /// re-estimates the margin) when it is full.
    pub fn record(&mut self, oversleep: Duration) {
        let ns = u32::try_from(oversleep.as_nanos()).unwrap_or(u32::MAX);
        self.samples.push(ns);
        if self.samples.len() >= self.window {
            let rank = ((self.samples.len() as f64 * QUANTILE).ceil() as usize).max(1) - 1;
            let (_, q, _) = self.samples.select_nth_unstable(rank);
            let q = Duration::from_nanos(u64::from(*q));
            self.margin = (q + HEADROOM).clamp(MIN, MAX);
            self.samples.clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn us(n: u64) -> Duration {
        Duration::from_micros(n)
    }

    #[test]
    fn spin_margin_starts_at_the_old_fixed_margin_and_learns_the_oversleep_quantile() {
        let mut m = SpinMargin::new(Duration::from_millis(1));
        assert_eq!(m.margin(), INITIAL);
        // 95 % of the wake-ups within 10 µs, 5 % at 300 µs (a preempted vCPU): the margin
        // covers the 95th percentile, not the outliers.
        for i in 0..1000 {
            m.record(us(if i % 20 == 0 { 300 } else { 10 }));
            if i < 999 {
                assert_eq!(m.margin(), INITIAL, "window not closed at {i}");
            }
        }
        assert_eq!(m.margin(), us(10) + HEADROOM);
    }

    #[test]
    fn spin_margin_stays_within_its_bounds_and_follows_each_window() {
        let mut m = SpinMargin::new(Duration::from_millis(1));
        (0..1000).for_each(|_| m.record(us(900)));
        assert_eq!(m.margin(), MAX);
        (0..1000).for_each(|_| m.record(Duration::ZERO));
        assert_eq!(m.margin(), MIN);
        (0..1000).for_each(|_| m.record(us(40)));
        assert_eq!(m.margin(), us(45));
        (0..1000).for_each(|_| m.record(Duration::from_secs(3600)));
        assert_eq!(m.margin(), MAX);
    }

    #[test]
    fn spin_margin_window_is_about_one_second_of_ticks() {
        let mut slow = SpinMargin::new(Duration::from_millis(100));
        (0..99).for_each(|_| slow.record(us(20)));
        assert_eq!(slow.margin(), INITIAL); // at least 100 samples
        slow.record(us(20));
        assert_eq!(slow.margin(), us(25));
        let mut fast = SpinMargin::new(Duration::from_micros(200));
        (0..5000).for_each(|_| fast.record(us(20)));
        assert_eq!(fast.margin(), us(25));
    }
}
