//! `valve_sim replay`: re-simulate a recording and check it bit for bit (default), print what
//! it holds (`--info`), or republish it on ROS at the recorded timing (`--publish`, through
//! the node's publishers).

mod info;
mod publish;
mod run_set;

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use crate::record::verify::{verify, Divergence, Outcome, Report};
use crate::record::Error as RecordError;

/// Arguments of `valve_sim replay`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Exit codes: 0 every recorded output reproduced bit for bit (ticks the \
recorder did not record are re-simulated through); 1 a divergence; 2 a file that cannot be \
replayed; 3 reproduced up to the step from which the recording lost inputs."
)]
pub struct Args {
    /// The recording (`recordings/valve_sim_<UTC>.mcap`), or the directory of a split run.
    pub file: PathBuf,
    /// Further files of the same split run: the files are replayed in index order and every
    /// seam between them is checked.
    #[arg(conflicts_with_all = ["info", "publish"])]
    pub more: Vec<PathBuf>,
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
    File(#[from] RecordError),
    #[error("{divergence}{note}")]
    Diverged {
        divergence: Box<Divergence>,
        note: String,
    },
    #[error("`{path}` is not finalized or damaged: {source}")]
    Incomplete { path: String, source: RecordError },
    #[error("`{0}` is not a valve_sim recording (no `{run}` metadata record before its messages)", run = crate::record::meta::RUN_METADATA)]
    NoRunMetadata(String),
    #[error("`{0}` has no `state` messages to republish")]
    NoStates(String),
    #[error("--rate must be a finite number > 0, got {0}")]
    Rate(f64),
    #[error("ROS: {0}")]
    Ros(#[from] ros2_client::CreateError),
    #[error("ROS: {0}")]
    Node(#[from] ros2_client::NodeCreateError),
    #[error("ROS: node name: {0}")]
    NodeName(#[from] ros2_client::names::NameError),
    #[error("ROS: {0}")]
    Publishers(#[from] crate::node::Error),
    #[error("cannot start: {0}")]
    Io(#[from] std::io::Error),
}

impl crate::ExitStatus for Error {
    fn exit_code(&self) -> u8 {
        match self {
            Error::File(_) | Error::NoRunMetadata(_) | Error::NoStates(_) | Error::Rate(_) => 2,
            _ => 1,
        }
    }
}

pub fn run(args: Args) -> Result<ExitCode, Error> {
    if args.info {
        return info::info(&args.file);
    }
    if args.publish {
        publish::publish(&args.file, args.rate, args.repeat)?;
        return Ok(ExitCode::SUCCESS);
    }
    if !args.more.is_empty() || args.file.is_dir() {
        return run_set::run(&args);
    }
    match verify(&args.file, args.allow_truncated)? {
        Outcome::Identical(r) => {
            let _ = writeln!(std::io::stdout().lock(), "{}", identical(&r));
            Ok(ExitCode::SUCCESS)
        }
        Outcome::InputsLost(r) => {
            let _ = writeln!(std::io::stdout().lock(), "{}", identical(&r));
            Ok(ExitCode::from(INPUTS_LOST))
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

/// The exit code of a replay that verified a recording up to the step from which it lost
/// inputs.
pub const INPUTS_LOST: u8 = 3;

/// The line a bit-exact replay prints (up to the loss of inputs, if the file declares one).
fn identical(r: &Report) -> String {
    let run = r.info.as_ref().map_or(String::new(), |i| {
        let valves = match i.valves.as_slice() {
            [v] if !i.is_terminal() => format!("preset {}", v.params.preset),
            vs => format!("terminal of {} valves", vs.len()),
        };
        format!(" ({} run, clock {}, {valves})", i.source, i.clock_mode)
    });
    let upto = match r.inputs_lost_from {
        Some(step) => format!(" up to step {step}"),
        None => String::new(),
    };
    format!(
        "replay: identical{upto}{run}: {} steps re-simulated, {} output messages reproduced bit \
         for bit; {} commands, {} parameter changes, {} resets applied{}{}{}{}",
        r.steps - r.start.as_ref().map_or(0, |s| s.first_step),
        r.messages_checked,
        r.commands_applied,
        r.parameter_changes,
        r.resets,
        if r.ticks_not_recorded > 0 {
            format!(
                "; {} ticks were not recorded (the recorder fell behind; re-simulated through)",
                r.ticks_not_recorded
            )
        } else {
            String::new()
        },
        match r.inputs_lost_from {
            Some(step) => format!(
                "; inputs were lost from step {step} on (the record input queue overflowed): \
                 {} later output messages not checked",
                r.outputs_unchecked
            ),
            None => String::new(),
        },
        if r.complete {
            ""
        } else {
            "; the file was not finalized (readable part only)"
        },
        r.start.as_ref().map_or(String::new(), |s| format!(
            "; file {} of split run `{}`, from step {}",
            s.index, s.run_id, s.first_step
        ))
    )
}
