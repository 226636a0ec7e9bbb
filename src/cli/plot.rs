//! `valve_sim plot`. PLACEHOLDER: not built yet.

use std::process::ExitCode;

/// Arguments of `valve_sim plot`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Errors of `valve_sim plot`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("`plot` is not implemented yet")]
    NotImplemented,
}

impl super::ExitStatus for Error {}

pub fn run(_args: Args) -> Result<ExitCode, Error> {
    Err(Error::NotImplemented)
}
