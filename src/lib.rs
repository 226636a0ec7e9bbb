#![doc = include_str!("../README.md")]
#![deny(clippy::print_stderr)]
//! Crate layout (functional core, imperative shell):
//! - [`model`]: the pure, deterministic, allocation-free physics.
//! - [`msgs`]: ROS message structs, checked against `msg/*.msg`.
//! - [`cli`]: the `simulate`, `analyze`, `plot` and `replay` shells.
//! - [`node`]: the ROS 2 node shell (`run`).
//! - [`record`]: the MCAP recorder and reader.
//! - [`console`]: lines on standard error that a closed stream cannot stop.

pub mod cli;
pub mod console;
pub mod model;
pub mod msgs;
pub mod node;
pub mod record;

/// Exit-code mapping of a subcommand's error (the node's and every CLI shell's): 2 for bad
/// input or configuration (before anything ran), 1 for failures while running.
pub trait ExitStatus: std::error::Error {
    fn exit_code(&self) -> u8 {
        1
    }
}
