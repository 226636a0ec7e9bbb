//! Command-line shells around the model: `simulate`, `analyze`, `plot`, `replay`.
//! Each subcommand has its own module with a clap `Args` struct, a `run(args)` entry point
//! and a `thiserror` error type that says which exit code it maps to ([`crate::ExitStatus`]).

pub mod analyze;
pub mod plot;
pub mod profile;
pub mod replay;
pub mod simulate;
