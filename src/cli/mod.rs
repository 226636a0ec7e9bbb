//! Command-line shells around the model: `simulate`, `analyze`, `plot`, `replay`.
//! Each subcommand has its own module with a clap `Args` struct, a `run(args)` entry point
//! and a `thiserror` error type that says which exit code it maps to.

pub mod analyze;
pub mod plot;
pub mod profile;
pub mod replay;
pub mod simulate;

/// Exit-code mapping of a subcommand's error: 2 for bad input or configuration (before anything
/// ran), 1 for failures while running.
pub trait ExitStatus: std::error::Error {
    fn exit_code(&self) -> u8 {
        1
    }
}
