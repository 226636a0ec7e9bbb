//! The MCAP format layer: recording and reading runs in rosbag2's MCAP conventions
//! (docs/recording-format.md). It knows the model and the messages, and nothing of the node or
//! the command line: the shells that record (`node::recording`, `cli::simulate::recording`) own
//! their threads and queues and call the synchronous [`Recorder`].
//!
//! - [`recorder`]: [`Recorder`], a lossless MCAP writer for one run (no thread, no queue).
//! - [`reader`]: streaming reader of recordings (complete or truncated).
//! - [`verify`]: bit-exact re-simulation of a recording.
//! - [`schema`]: `ros2msg` schemas and `offered_qos_profiles`.
//! - [`topics`]: the channels of a run, their topic names, commands and the replay schedule: the
//!   vocabulary the other modules share (it uses none of them but [`schema`]).
//! - [`meta`]: the `valve_sim` metadata records.
//! - [`split`]: a run split into numbered files, each replayable on its own; [`start`]: the
//!   record a split run's file starts with (its step and the model's state there).
//! - [`cdr`]: the CDR framing of every recorded message.

use std::io;
use std::path::PathBuf;

use mcap::McapError;

use crate::model::ConfigError;

pub mod cdr;
pub mod meta;
pub mod reader;
pub mod recorder;
pub mod schema;
pub mod split;
pub mod start;
pub mod topics;
pub mod verify;

pub use meta::{JointRun, Joints, RunInfo, ValveRun};
pub use recorder::{Compression, RecordOptions, Recorder, RecorderStats};
pub use topics::{
    CommandOrigin, CommandRecord, Role, ScheduleEvent, SetpointEvent, TerminalRole,
    TerminalTopicNames, TopicNames,
};

/// Everything that can go wrong in the record layer: recording, reading, replaying.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    // Recording.
    #[error("recording option `{field}` = {value} is out of range: allowed {allowed}")]
    Option {
        field: &'static str,
        value: String,
        allowed: &'static str,
    },
    #[error("cannot record to `{path}`: {source}")]
    Create { path: PathBuf, source: io::Error },
    #[error("cannot write recording `{path}`: {source}")]
    Write { path: PathBuf, source: McapError },

    // Reading.
    #[error("cannot open `{path}`: {source}")]
    Open { path: PathBuf, source: io::Error },
    #[error("`{0}` is empty (0 bytes): not an MCAP file")]
    Empty(PathBuf),
    #[error("`{0}` is not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap(PathBuf),
    #[error(
        "`{path}` is truncated at byte {offset} (no summary/footer; the recording was not \
         finalized, e.g. killed): {messages} messages before that point are readable"
    )]
    Truncated {
        path: PathBuf,
        offset: u64,
        messages: u64,
    },
    #[error("`{path}` is corrupt near byte {offset}: {source}")]
    Corrupt {
        path: PathBuf,
        offset: u64,
        source: McapError,
    },
    #[error("`{path}` is corrupt: chunk {chunk} (the chunk record at byte {offset}): {source}")]
    BadChunk {
        path: PathBuf,
        /// Index of the chunk in the file, from 0.
        chunk: u64,
        offset: u64,
        source: McapError,
    },
    #[error("cannot read `{path}`: {source}")]
    Read { path: PathBuf, source: io::Error },

    // The `valve_sim` metadata record.
    #[error("metadata record `{run}` has no `{0}`", run = meta::RUN_METADATA)]
    MetaMissing(String),
    #[error(
        "metadata format version `{0}` is not supported (this build reads {v})",
        v = meta::FORMAT_VERSION
    )]
    MetaVersion(String),
    #[error("valve name `{name}` is invalid: {reason}")]
    ValveName { name: String, reason: &'static str },
    #[error("joint `{joint}` of the recording: {reason}")]
    Joint { joint: String, reason: String },
    #[error("recorded parameters are invalid: {0}")]
    Params(#[from] ConfigError),

    // Messages.
    #[error("no CDR little-endian encapsulation header")]
    NoCdrHeader,
    #[error(transparent)]
    Cdr(#[from] rustdds::serialization::Error),

    // Replay.
    #[error("`{path}` is not a valve_sim recording: {reason}")]
    Foreign { path: String, reason: String },
    #[error("the recorded parameters do not build a model: {0}")]
    Model(ConfigError),
    #[error(
        "the recording's valves drive actuated joints ({0}) but it predates format version \
         {v}, which records them for replay: it cannot be re-simulated (its topics read as \
         usual)",
        v = meta::JOINTS_FORMAT_VERSION
    )]
    Actuated(String),
    #[error("the recorded valves and joints are not a bank: {0}")]
    Spec(crate::model::SpecError),
    #[error("joint `{joint}`: the recorded actuator does not build: {source}")]
    Actuator {
        joint: String,
        source: Box<crate::model::ActuatorError>,
    },
    #[error("cannot decode a `{topic}` message (MCAP sequence {sequence}): {source}")]
    Decode {
        topic: String,
        sequence: u32,
        source: Box<Error>,
    },
    #[error("the replay schedule is inconsistent: {0}")]
    Schedule(String),
    #[error(
        "the recorder dropped {0} input events (commands, parameter changes or resets) while \
         recording: this run cannot be re-simulated bit for bit"
    )]
    DroppedEvents(u64),
    #[error("the `{record}` record is malformed: {0}", record = start::START_STATE)]
    StartRecord(String),
    #[error("the start state of `{path}` does not fit its run: {reason}")]
    StartState { path: String, reason: String },
    #[error("the files of a split run do not join: {0}")]
    Seam(String),
    #[error(
        "`{path}` is corrupt near byte {offset}: a message claims model step {step}, but the \
         file holds at most {limit} ticks"
    )]
    StepBeyondFile {
        path: String,
        offset: u64,
        step: u64,
        limit: u64,
    },
}

/// `e` and each of its causes that its text does not already end with, `: `-separated (the mcap
/// crate's I/O error names its cause, e.g. "No space left on device", only as its source).
pub fn with_causes(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let more = c.to_string();
        if !text.ends_with(&more) {
            text.push_str(": ");
            text.push_str(&more);
        }
        cause = c.source();
    }
    text
}
