//! Node logging: one line on stderr and one `/rosout` message per event, filtered by
//! `--log-level`. Never called from the real-time loop (which sends notices instead).

use ros2_client::{log::LogLevel as RosLevel, rosout, NodeLoggingHandle};

use super::ros_args::LogLevel;

pub use super::ros_args::LogLevel as Severity;

pub struct Logger {
    rosout: Option<NodeLoggingHandle>,
    stdout: bool,
    level: LogLevel,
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

    pub fn log(&self, severity: Severity, msg: &str) {
        if severity < self.level {
            return;
        }
        let (tag, ros) = match severity {
            LogLevel::Debug => ("DEBUG", RosLevel::Debug),
            LogLevel::Info => ("INFO", RosLevel::Info),
            LogLevel::Warn => ("WARN", RosLevel::Warn),
            LogLevel::Error => ("ERROR", RosLevel::Error),
            LogLevel::Fatal => ("FATAL", RosLevel::Fatal),
        };
        if self.stdout {
            let t = super::rt::now_stamp();
            eprintln!(
                "[{tag}] [{}.{:09}] [{}]: {msg}",
                t.sec, t.nanosec, self.name
            );
        }
        if let Some(h) = &self.rosout {
            rosout!(*h, ros, "{}", msg);
        }
    }
}
