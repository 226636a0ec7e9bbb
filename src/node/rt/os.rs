//! What the loop thread asks of the operating system: a real-time scheduling class, a PM QoS
//! CPU wake-up latency, the clocks, and the sleep-then-spin wait for a deadline.

use std::io::Write;
use std::time::{Duration, Instant, SystemTime};

use crate::msgs::Time;

use super::Error;

/// How early the loop wakes before a deadline to spin the rest when it holds no PM QoS request
/// with a latency of at most [`NO_SPIN_LATENCY_US`]: covers the wake-up from a halted CPU.
/// Measured on these VMs: 20 µs under SCHED_FIFO gave p50 11 µs / p99 566 µs against 2 µs /
/// 189 µs with 60 µs.
pub const SPIN_MARGIN: Duration = Duration::from_micros(60);
/// A held CPU-latency request at or below this (µs) keeps idle CPUs polling, which wakes the
/// loop fast enough without spinning.
pub const NO_SPIN_LATENCY_US: u32 = 10;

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

    /// How long the loop spins before each deadline while this request (if any) is held.
    pub fn spin_margin(request: Option<&Self>) -> Duration {
        match request {
            Some(r) if r.us <= NO_SPIN_LATENCY_US => Duration::ZERO,
            _ => SPIN_MARGIN,
        }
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

/// Sleeps until `margin` before `deadline`, then spins to it.
pub fn wait_until(deadline: Instant, margin: Duration) {
    let now = Instant::now();
    if deadline > now + margin {
        std::thread::sleep(deadline - now - margin);
    }
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}
