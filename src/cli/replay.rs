//! `valve_sim replay`. PLACEHOLDER: not built yet.

use std::process::ExitCode;

/// Arguments of `valve_sim replay`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Errors of `valve_sim replay`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("`replay` is not implemented yet")]
    NotImplemented,
}

impl super::ExitStatus for Error {}

pub fn run(_args: Args) -> Result<ExitCode, Error> {
    Err(Error::NotImplemented)
}
