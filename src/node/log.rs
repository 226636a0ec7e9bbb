//! Node logging: one line on stderr and one `/rosout` message per event, filtered by
//! `--log-level`. Never called from the real-time loop, which sends notices instead; their
//! lines are here too ([`log_notices`]).

use std::sync::mpsc::RecvTimeoutError;
use std::time::Duration;

use ros2_client::{ros2::LogLevel, rosout::RosoutRaw, NodeLoggingHandle};

use super::rt::{LoopNotice, Notice};
use super::sink::SinkReceiver;

pub struct Logger {
    rosout: Option<NodeLoggingHandle>,
    /// Whether lines go to the console (stderr) too.
    console: bool,
    level: LogLevel,
    /// The logger name as rcl makes it (`arm.valve_sim`), on stderr and in `/rosout`.
    name: String,
}

impl Logger {
    pub fn new(
        rosout: Option<NodeLoggingHandle>,
        console: bool,
        level: LogLevel,
        name: &str,
    ) -> Self {
        Logger {
            rosout,
            console,
            level,
            name: name.to_string(),
        }
    }

    pub fn log(&self, level: LogLevel, msg: &str) {
        if level < self.level {
            return;
        }
        let t = super::rt::now_stamp();
        if self.console {
            let tag = match level {
                LogLevel::Debug => "DEBUG",
                LogLevel::Info => "INFO",
                LogLevel::Warn => "WARN",
                LogLevel::Error => "ERROR",
                LogLevel::Fatal => "FATAL",
            };
            crate::console::line(format_args!(
                "[{tag}] [{}.{:09}] [{}]: {msg}",
                t.sec, t.nanosec, self.name
            ));
        }
        if let Some(h) = &self.rosout {
            // Not `rosout!`, which names the logger after the node's base name only.
            let stamp = ros2_client::builtin_interfaces::Time::from_nanos(t.to_nanos());
            h.rosout_raw(stamp, level, &self.name, msg, file!(), "log", line!());
        }
    }
}

impl LoopNotice {
    /// The rosout line of this notice; `valves` are the terminal's names (empty: one valve).
    pub fn log_line(&self, valves: &[String]) -> (LogLevel, String) {
        let of = |i: &usize| {
            valves
                .get(*i)
                .map_or(String::new(), |n| format!(" of valve {n}"))
        };
        let notice = match self {
            LoopNotice::Core(notice) => notice,
            LoopNotice::Priority(Ok(p)) => return (LogLevel::Info, format!("real-time loop thread: SCHED_FIFO priority {p}")),
            LoopNotice::CpuLatency(Ok(us)) => return (LogLevel::Info, format!("real-time loop: PM QoS CPU wake-up latency held at {us} us (cpu_dma_latency_us)")),
            LoopNotice::CpuLatency(Err(e)) => return (
                LogLevel::Warn,
                format!("real-time loop: no PM QoS CPU-latency request ({e}); the loop spins before each deadline instead (the default -p cpu_dma_latency_us:=-1 asks for none)"),
            ),
            LoopNotice::Priority(Err(e)) => return (
                LogLevel::Warn,
                format!("real-time loop thread keeps the normal scheduler ({e}; SCHED_FIFO needs CAP_SYS_NICE or an rtprio limit); timer slack 1 ns, expect more jitter"),
            ),
            LoopNotice::TimerSlack(e) => return (
                LogLevel::Warn,
                format!("real-time loop thread keeps its timer slack ({e}); expect more jitter"),
            ),
        };
        match notice {
            Notice::WatchdogTripped {
                valve,
                timeout_s,
                failsafe_voltage,
            } => (
                LogLevel::Warn,
                format!(
                    "watchdog{}: no command for {timeout_s} s, fail-safe setpoint {failsafe_voltage} V applied; commands faster than {} Hz keep it fed (`ros2 topic pub -r {}`; its default is 1 Hz), or raise command_timeout",
                    of(valve),
                    1.0 / timeout_s,
                    feeding_rate(*timeout_s),
                ),
            ),
            Notice::WatchdogRecovered { valve, voltage } => (
                LogLevel::Info,
                format!("watchdog{}: command {voltage} V received, fail-safe released", of(valve)),
            ),
            Notice::Resynchronised { skipped_ticks } => (
                LogLevel::Error,
                format!("real-time loop stalled: skipped {skipped_ticks} ticks to catch up with the clock"),
            ),
            Notice::ParamsRejectedByModel(e) => (LogLevel::Error, format!("model rejected new parameters: {e}")),
            Notice::ParamsRejectedByActuator { joint, error } => (LogLevel::Error, format!("joint {joint}: actuator rejected new parameters: {error}")),
        }
    }
}

/// A whole publishing rate, Hz, that keeps a watchdog of `timeout_s` fed with a margin: two
/// commands per timeout, at least 1 Hz (`ros2 topic pub`'s default).
fn feeding_rate(timeout_s: f64) -> u64 {
    (2.0 / timeout_s).ceil().max(1.0) as u64
}

/// Logs the loop's notices until the loop is gone (runs on its own thread, parked between
/// notices); `valves` are the terminal's names (empty: one valve).
pub fn log_notices(rx: SinkReceiver<LoopNotice>, log: &Logger, valves: &[String]) {
    loop {
        match rx.recv_timeout(NOTICE_POLL) {
            Ok(n) => {
                let (severity, msg) = n.log_line(valves);
                log.log(severity, &msg);
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return,
        }
    }
}

/// How long the notice thread sleeps when nothing wakes it (a notice wakes it at once).
const NOTICE_POLL: Duration = Duration::from_secs(1);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_order_from_debug_to_fatal() {
        // `log` drops what is below the threshold: ros2-client's order must be rcl's.
        let order = [
            LogLevel::Debug,
            LogLevel::Info,
            LogLevel::Warn,
            LogLevel::Error,
            LogLevel::Fatal,
        ];
        assert!(order.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn a_watchdog_trip_says_which_command_rate_keeps_it_fed() {
        // The muscle pair's 0.5 s against `ros2 topic pub`'s 1 Hz: it trips every second.
        let trip = |timeout_s| {
            LoopNotice::Core(Notice::WatchdogTripped {
                valve: 0,
                timeout_s,
                failsafe_voltage: 5.0,
            })
            .log_line(&["flexor".to_string()])
        };
        let (s, line) = trip(0.5);
        assert_eq!(s, LogLevel::Warn);
        assert_eq!(
            line,
            "watchdog of valve flexor: no command for 0.5 s, fail-safe setpoint 5 V applied; \
             commands faster than 2 Hz keep it fed (`ros2 topic pub -r 4`; its default is 1 Hz), \
             or raise command_timeout"
        );
        assert!(trip(0.05)
            .1
            .contains("faster than 20 Hz keep it fed (`ros2 topic pub -r 40`"));
        assert!(trip(10.0)
            .1
            .contains("faster than 0.1 Hz keep it fed (`ros2 topic pub -r 1`"));
    }

    #[test]
    fn notices_keep_their_rosout_lines() {
        let (s, line) = LoopNotice::Core(Notice::Resynchronised { skipped_ticks: 7 }).log_line(&[]);
        assert_eq!(s, LogLevel::Error);
        assert_eq!(
            line,
            "real-time loop stalled: skipped 7 ticks to catch up with the clock"
        );
        let refused =
            super::super::rt::Error::Priority(std::io::Error::from_raw_os_error(libc::EPERM));
        let (s, line) = LoopNotice::Priority(Err(refused)).log_line(&[]);
        assert_eq!(s, LogLevel::Warn);
        assert!(
            line.starts_with(
                "real-time loop thread keeps the normal scheduler (SCHED_FIFO refused: "
            ),
            "{line}"
        );
    }
}
