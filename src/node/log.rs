//! Node logging: one line on stderr and one `/rosout` message per event, filtered by
//! `--log-level`. Never called from the real-time loop (which sends notices instead).

use ros2_client::{ros2::LogLevel, rosout::RosoutRaw, NodeLoggingHandle};

pub struct Logger {
    rosout: Option<NodeLoggingHandle>,
    stdout: bool,
    level: LogLevel,
    /// The logger name as rcl makes it (`arm.valve_sim`), on stderr and in `/rosout`.
    name: String,
}

impl Logger {
    pub fn new(
        rosout: Option<NodeLoggingHandle>,
        stdout: bool,
        level: LogLevel,
        name: &str,
    ) -> Self {
        Logger {
            rosout,
            stdout,
            level,
            name: name.to_string(),
        }
    }

    pub fn log(&self, level: LogLevel, msg: &str) {
        if level < self.level {
            return;
        }
        let t = super::rt::now_stamp();
        if self.stdout {
            let tag = match level {
                LogLevel::Debug => "DEBUG",
                LogLevel::Info => "INFO",
                LogLevel::Warn => "WARN",
                LogLevel::Error => "ERROR",
                LogLevel::Fatal => "FATAL",
            };
            eprintln!(
                "[{tag}] [{}.{:09}] [{}]: {msg}",
                t.sec, t.nanosec, self.name
            );
        }
        if let Some(h) = &self.rosout {
            // Not `rosout!`, which names the logger after the node's base name only.
            let stamp = ros2_client::builtin_interfaces::Time::from_nanos(t.to_nanos());
            h.rosout_raw(stamp, level, &self.name, msg, file!(), "log", line!());
        }
    }
}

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
}
