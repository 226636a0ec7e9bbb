#![doc = include_str!("../README.md")]
//! Crate layout (functional core, imperative shell):
//! - [`model`]: the pure, deterministic, allocation-free physics.
//! - [`msgs`]: ROS message structs, checked against `msg/*.msg`.
//! - [`cli`]: the `simulate`, `analyze`, `plot` and `replay` shells.
//! - [`node`]: the ROS 2 node shell (`run`).
//! - [`record`]: the MCAP recorder and reader.

pub mod cli;
pub mod model;
pub mod msgs;
pub mod node;
pub mod record;
