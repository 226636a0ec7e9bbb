//! `valve_sim replay`: re-simulate a recording and check it bit for bit (default), print what
//! it holds (`--info`), or republish it on ROS at the recorded timing (`--publish`).

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use crate::model::param_specs;
use crate::record::meta::{RunInfo, FINAL_METADATA, RUN_METADATA};
use crate::record::reader::{scan, ReadError};
use crate::record::verify::{verify, Divergence, Outcome, VerifyError};

/// Arguments of `valve_sim replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording (`recordings/valve_sim_<UTC>.mcap`).
    pub file: PathBuf,
    /// Print duration, topics with types and counts, preset and parameters; do not replay.
    #[arg(long, conflicts_with = "publish")]
    pub info: bool,
    /// Republish the recorded topics on ROS at the recorded timing, like `ros2 bag play`
    /// (on $ROS_DOMAIN_ID; stops at the end, or at SIGINT/SIGTERM).
    #[arg(long)]
    pub publish: bool,
    /// Playback speed factor for `--publish` (2 = twice as fast).
    #[arg(long, default_value_t = 1.0, requires = "publish")]
    pub rate: f64,
    /// Repeat the playback until interrupted (`--publish`).
    #[arg(long = "loop", requires = "publish")]
    pub repeat: bool,
    /// Check the readable part of a recording that was not finalized (killed) instead of
    /// refusing it.
    #[arg(long)]
    pub allow_truncated: bool,
}

/// Errors of `valve_sim replay`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    File(#[from] VerifyError),
    #[error("{divergence}{note}")]
    Diverged {
        divergence: Box<Divergence>,
        note: String,
    },
    #[error("`{path}` is not finalized or damaged: {reason}")]
    Incomplete { path: String, reason: String },
    #[error(transparent)]
    Publish(#[from] crate::record::publish::PublishError),
}

impl crate::ExitStatus for Error {
    fn exit_code(&self) -> u8 {
        match self {
            Error::Diverged { .. } | Error::Incomplete { .. } => 1,
            Error::Publish(e) if !e.is_input() => 1,
            _ => 2,
        }
    }
}

impl From<ReadError> for Error {
    fn from(e: ReadError) -> Self {
        Error::File(VerifyError::Read(e))
    }
}

pub fn run(args: Args) -> Result<ExitCode, Error> {
    if args.info {
        return info(&args);
    }
    if args.publish {
        crate::record::publish::publish(&args.file, args.rate, args.repeat)?;
        return Ok(ExitCode::SUCCESS);
    }
    match verify(&args.file, args.allow_truncated)? {
        Outcome::Identical(r) => {
            let run = r.info.as_ref().map_or(String::new(), |i| {
                format!(
                    " ({} run, clock {}, preset {})",
                    i.source, i.clock_mode, i.params.preset
                )
            });
            let line = format!(
                "replay: identical{run}: {} steps re-simulated, {} output messages reproduced bit \
                 for bit; {} commands, {} parameter changes, {} resets applied{}{}",
                r.steps,
                r.messages_checked,
                r.commands_applied,
                r.parameter_changes,
                r.resets,
                if r.dropped_ticks > 0 {
                    format!("; {} ticks were dropped while recording", r.dropped_ticks)
                } else {
                    String::new()
                },
                if r.complete {
                    ""
                } else {
                    "; the file was not finalized (readable part only)"
                }
            );
            let _ = writeln!(std::io::stdout().lock(), "{line}");
            Ok(ExitCode::SUCCESS)
        }
        Outcome::Diverged(d, r) => Err(Error::Diverged {
            divergence: d,
            note: if r.dropped_upstream > 0 {
                format!(
                    " (note: the node's record queue dropped {} events under overload; if \
                     commands were among them, this divergence is the consequence)",
                    r.dropped_upstream
                )
            } else {
                String::new()
            },
        }),
    }
}

fn seconds(ns: u64) -> String {
    format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000)
}

/// `writeln!` into a String (cannot fail).
macro_rules! outln {
    ($o:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($o, $($arg)*);
    }};
}

fn info(args: &Args) -> Result<ExitCode, Error> {
    let s = scan(&args.file)?;
    let mut o = String::new();
    let size = std::fs::metadata(&args.file).map(|m| m.len()).unwrap_or(0);
    outln!(o, "file:      {} ({size} bytes)", args.file.display());
    outln!(
        o,
        "status:    {}",
        match &s.problem {
            None => "complete (finalized: summary and indexes)".to_string(),
            Some(e) => format!("INCOMPLETE: {e}"),
        }
    );
    outln!(o, "profile:   {:?}, written by {:?}", s.profile, s.library);
    if let Some((a, b)) = s.time_range() {
        outln!(
            o,
            "duration:  {} s (log time {} .. {} s)",
            seconds(b - a),
            seconds(a),
            seconds(b)
        );
    }
    outln!(o, "messages:  {}", s.messages);
    outln!(o, "topics:");
    let width = s
        .channels
        .values()
        .map(|c| c.topic.len())
        .max()
        .unwrap_or(0);
    for c in s.channels.values() {
        let rate = match (c.first_log_time, c.last_log_time) {
            (Some(a), Some(b)) if b > a && c.count > 1 => {
                format!("{:10.1} Hz", (c.count - 1) as f64 * 1e9 / (b - a) as f64)
            }
            _ => String::new(),
        };
        outln!(
            o,
            "  {:width$}  {:34} {:>9} msgs {rate}",
            c.topic,
            c.schema_name,
            c.count
        );
    }
    match s.metadata(RUN_METADATA) {
        None => {
            outln!(
                o,
                "run:       not a valve_sim recording (no `{RUN_METADATA}` metadata record)"
            )
        }
        Some(m) => {
            let g = |k: &str| m.get(k).map_or("?", |v| v.as_str());
            outln!(
                o,
                "run:       {} `{}` in namespace `{}`, clock {}, valve_sim {} ({})",
                g("source"),
                g("node_name"),
                g("namespace"),
                g("clock_mode"),
                g("program_version"),
                g("ros_distro")
            );
            outln!(
                o,
                "model:     preset {}, flow model {}, rate {} Hz, {} substeps",
                g("preset"),
                g("flow_model"),
                g("rate_hz"),
                g("substeps")
            );
            outln!(o, "parameters:");
            for (k, v) in m
                .iter()
                .filter_map(|(k, v)| k.strip_prefix("param.").map(|k| (k, v)))
            {
                let unit = param_specs()
                    .iter()
                    .find(|p| p.name == k)
                    .map_or("", |p| p.unit);
                outln!(o, "  {k} = {v} {unit}");
            }
            for (k, v) in m
                .iter()
                .filter_map(|(k, v)| k.strip_prefix("extra.").map(|k| (k, v)))
            {
                outln!(o, "  ({k} = {v})");
            }
            if let Err(e) = RunInfo::from_metadata(m) {
                outln!(o, "  WARNING: cannot be replayed: {e}");
            }
        }
    }
    if let Some(f) = s.metadata(FINAL_METADATA) {
        let g = |k: &str| f.get(k).map_or("?", |v| v.as_str());
        outln!(
            o,
            "recorder:  {} ticks written, {} ticks and {} input events dropped",
            g("ticks_written"),
            g("dropped_ticks"),
            g("dropped_events")
        );
        let changes = g("parameter_changes");
        if !changes.is_empty() {
            outln!(o, "parameter changes (step name=value):");
            for line in changes.lines() {
                outln!(o, "  {line}");
            }
        }
    }
    // One write; a closed pipe (`| head`) is not an error worth a panic.
    let _ = std::io::Write::write_all(&mut std::io::stdout().lock(), o.as_bytes());
    match s.problem {
        None => Ok(ExitCode::SUCCESS),
        Some(e) => Err(Error::Incomplete {
            path: args.file.display().to_string(),
            reason: e.to_string(),
        }),
    }
}
