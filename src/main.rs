//! `valve_sim`: subcommand dispatch. `run` (the ROS node) is the default, so
//! `valve_sim --ros-args ...` and plain `valve_sim` start the node.
#![deny(clippy::print_stderr)]

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use valve_sim::node;
use valve_sim::{cli, ExitStatus};

#[derive(Parser)]
#[command(
    name = "valve_sim",
    version,
    about = "Simulated proportional electro-pneumatic spool valve (ROS 2 node)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the ROS 2 node (default). Accepts `--ros-args ...`.
    Run(node::RunArgs),
    /// Headless simulation to CSV (and MCAP), as fast as the machine allows.
    Simulate(cli::simulate::Args),
    /// Re-run or republish a recorded MCAP file.
    Replay(cli::replay::Args),
    /// Transfer-function and flow-curve analysis of a preset (text or JSON).
    Analyze(cli::analyze::Args),
    /// PNG plots of a step response and of the flow curves.
    Plot(cli::plot::Args),
}

const SUBCOMMANDS: &[&str] = &[
    "run",
    "simulate",
    "replay",
    "analyze",
    "plot",
    "help",
    "-h",
    "--help",
    "-V",
    "--version",
];

fn finish<E: ExitStatus>(result: Result<ExitCode, E>) -> ExitCode {
    match result {
        Ok(code) => code,
        Err(e) => {
            valve_sim::console::line(format_args!("valve_sim: {e}"));
            ExitCode::from(e.exit_code())
        }
    }
}

/// A first word that is neither a subcommand nor an option (`--ros-args`, `-h`, ...) is a
/// mistyped subcommand: one line naming it and the subcommands, exit code 2.
fn unknown_subcommand(word: &str) -> ExitCode {
    use clap::CommandFactory;
    let names: Vec<String> = Cli::command()
        .get_subcommands()
        .map(|c| c.get_name().to_string())
        .collect();
    valve_sim::console::line(format_args!(
        "valve_sim: unknown subcommand `{word}`; the subcommands are {} (`valve_sim` alone or \
         `valve_sim --ros-args ...` runs the node; see `valve_sim --help`)",
        names.join(", ")
    ));
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let mut argv: Vec<String> = std::env::args().collect();
    match argv.get(1) {
        Some(a) if SUBCOMMANDS.contains(&a.as_str()) => {}
        Some(a) if !a.starts_with('-') => return unknown_subcommand(a),
        // `run` is the default subcommand (`valve_sim`, `valve_sim --ros-args ...`).
        _ => argv.insert(1, "run".to_string()),
    }
    let cli = match Cli::try_parse_from(argv) {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match cli.command {
        Command::Run(a) => finish(node::run(a)),
        Command::Simulate(a) => finish(cli::simulate::run(a)),
        Command::Replay(a) => finish(cli::replay::run(a)),
        Command::Analyze(a) => finish(cli::analyze::run(a)),
        Command::Plot(a) => finish(cli::plot::run(a)),
    }
}
