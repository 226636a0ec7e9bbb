//! What the loop thread asks of the operating system: a real-time scheduling class, its timer
//! slack, a PM QoS CPU wake-up latency, the clocks, and the sleep-then-spin wait for a deadline.

use std::io::Write;
use std::time::{Duration, SystemTime};

use crate::msgs::Time;

use super::Error;

/// A held CPU-latency request at or below this (µs) keeps idle CPUs polling, which wakes the
/// loop fast enough without spinning.
pub const NO_SPIN_LATENCY_US: u32 = 10;

/// Timer slack of the loop thread, ns: the kernel may delay a normal thread's timer wake-up by
/// its slack (50 µs by default) to batch wake-ups; SCHED_FIFO threads have none.
pub const TIMER_SLACK_NS: libc::c_ulong = 1;

/// SCHED_FIFO priority of the `wall` loop thread (below the kernel's IRQ threads at 50 on
/// PREEMPT_RT kernels is customary; the loop sleeps ~94 % of each period, so it cannot starve
/// the machine).
pub const RT_PRIORITY: i32 = 40;

/// A PM QoS CPU-latency request: the kernel honours it while the file stays open.
pub struct CpuLatencyRequest {
    us: u32,
    _file: std::fs::File,
}

impl CpuLatencyRequest {
    /// The PM QoS device.
    pub const PATH: &'static str = "/dev/cpu_dma_latency";

    /// Asks that idle CPUs wake within `us` microseconds (the device takes a binary s32).
    pub fn hold(us: u32) -> Result<Self, Error> {
        let value = i32::try_from(us).map_err(|_| Error::CpuLatencyRange { us })?;
        let io = |source| Error::CpuLatency { source };
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(Self::PATH)
            .map_err(io)?;
        f.write_all(&value.to_ne_bytes()).map_err(io)?;
        Ok(CpuLatencyRequest { us, _file: f })
    }

    /// Whether this request (if any) wakes the loop fast enough that it need not spin.
    pub fn wakes_fast(request: Option<&Self>) -> bool {
        request.is_some_and(|r| r.us <= NO_SPIN_LATENCY_US)
    }
}

/// Moves the calling thread to SCHED_FIFO at [`RT_PRIORITY`]; needs CAP_SYS_NICE or an rtprio
/// limit, otherwise the loop keeps the normal scheduler (and says so).
pub fn set_realtime_priority() -> Result<i32, Error> {
    let param = libc::sched_param {
        sched_priority: RT_PRIORITY,
    };
    // SAFETY: plain syscall on the calling thread with a valid sched_param.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(RT_PRIORITY)
    } else {
        Err(Error::Priority(std::io::Error::from_raw_os_error(rc)))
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

/// Sets the calling thread's timer slack to [`TIMER_SLACK_NS`] (what a thread without a
/// real-time class can do for its wake-up time).
pub fn set_timer_slack() -> Result<(), Error> {
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument and affects the calling thread only.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, TIMER_SLACK_NS) };
    if rc == 0 {
        Ok(())
    } else {
        Err(Error::TimerSlack(std::io::Error::last_os_error()))
    }
}

/// CLOCK_MONOTONIC since the loop started: the loop's deadlines are in this time.
#[derive(Debug, Clone, Copy)]
pub struct LoopClock {
    start: Duration,
}

impl LoopClock {
    /// Time 0 is now.
    pub fn start() -> Self {
        LoopClock { start: monotonic() }
    }

    /// Time since the start.
    pub fn elapsed(&self) -> Duration {
        monotonic().saturating_sub(self.start)
    }

    /// Sleeps (to an absolute time: no drift from computing a relative sleep) until `margin`
    /// before `deadline`, then spins to it. Returns how late the sleep returned after the time
    /// it asked for, or `None` when there was no time to sleep.
    pub fn wait_until(&self, deadline: Duration, margin: Duration) -> Option<Duration> {
        let wake = deadline.saturating_sub(margin);
        let oversleep = (wake > self.elapsed()).then(|| {
            sleep_until(self.start + wake);
            self.elapsed().saturating_sub(wake)
        });
        while self.elapsed() < deadline {
            std::hint::spin_loop();
        }
        oversleep
    }
}

fn monotonic() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: CLOCK_MONOTONIC always exists; `ts` is a valid out-pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// Sleeps until CLOCK_MONOTONIC reads `t` (restarting after signals).
fn sleep_until(t: Duration) {
    let ts = libc::timespec {
        tv_sec: t.as_secs() as libc::time_t,
        tv_nsec: t.subsec_nanos() as libc::c_long,
    };
    // SAFETY: absolute sleep on an existing clock with a valid timespec; no remainder pointer.
    while unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    } == libc::EINTR
    {}
}
