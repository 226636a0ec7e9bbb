//! `valve_sim analyze`. PLACEHOLDER: not built yet.

use std::process::ExitCode;

/// Arguments of `valve_sim analyze`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Errors of `valve_sim analyze`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("`analyze` is not implemented yet")]
    NotImplemented,
}

impl super::ExitStatus for Error {}

pub fn run(_args: Args) -> Result<ExitCode, Error> {
    Err(Error::NotImplemented)
}
