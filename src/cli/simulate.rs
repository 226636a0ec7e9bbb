//! `valve_sim simulate`. PLACEHOLDER: not built yet.

use std::process::ExitCode;

/// Arguments of `valve_sim simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Errors of `valve_sim simulate`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("`simulate` is not implemented yet")]
    NotImplemented,
}

impl super::ExitStatus for Error {}

pub fn run(_args: Args) -> Result<ExitCode, Error> {
    Err(Error::NotImplemented)
}
