//! The ROS 2 node shell (`valve_sim run`). PLACEHOLDER: not built yet.

use std::process::ExitCode;

/// Arguments of `valve_sim run`: everything after it, `--ros-args ...` included, is parsed by
/// the node itself (ros2-client does not parse ROS arguments).
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub args: Vec<String>,
}

/// Errors of the node.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("the node is not implemented yet")]
    NotImplemented,
}

impl crate::cli::ExitStatus for Error {}

pub fn run(_args: RunArgs) -> Result<ExitCode, Error> {
    Err(Error::NotImplemented)
}
