//! MCAP recording and reading, in rosbag2's MCAP conventions (README.md, "Recording to MCAP").
//!
//! - [`recorder`]: [`Recorder`] and its non-blocking [`RecorderHandle`] (off the real-time loop).
//! - [`reader`]: streaming reader of recordings (complete or truncated).
//! - [`schema`]: `ros2msg` schemas and `offered_qos_profiles`.
//! - [`topics`]: the channels of a run and the replay schedule.
//! - [`meta`]: the `valve_sim` metadata records.

pub mod meta;
pub mod node;
pub mod publish;
pub mod reader;
pub mod recorder;
pub mod schema;
pub mod simulate;
pub mod topics;
pub mod verify;

pub use meta::RunInfo;
pub use recorder::{
    CommandRecord, Compression, RecordError, RecordOptions, Recorder, RecorderHandle, RecorderStats,
};
pub use topics::{Origin, Role, ScheduleEvent, TopicNames};
