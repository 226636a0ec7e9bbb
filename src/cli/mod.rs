//! Command-line shells around the model: `simulate`, `analyze`, `plot`, `replay`.
//! Each subcommand has its own module with a clap `Args` struct, a `run(args)` entry point
//! and a `thiserror` error type that says which exit code it maps to ([`crate::ExitStatus`]).
//! [`record`] is `simulate`'s recording (flags and sink); `replay --publish` republishes
//! through the node's publishers (`node::topic_publishers`).

pub mod analyze;
pub mod plot;
pub mod profile;
pub mod record;
pub mod replay;
pub mod simulate;
