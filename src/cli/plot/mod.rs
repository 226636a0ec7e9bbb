//! `valve_sim plot`: PNG plots of the valve, one module per plot; this one only dispatches.
//!
//! - [`step`]: the step response (setpoint, spool position, mass flow, chamber pressure).
//! - [`flow`]: the steady-state flow curves and the flow characteristic against Festo's points.
//! - [`cylinder`]: a DSNU-25 cylinder on ports A and B.
//! - [`muscle`]: a DMSP fluidic muscle's force map (tension over contraction at several
//!   pressures) and volume.
//! - [`csv`]: a `simulate` CSV (a terminal's: every valve) over time.
//! - [`position`]: a joint's step response in `position` control (a muscle-pair elbow, a
//!   cylinder): target, position, pressures and voltages.
//! - [`bode`]: magnitude and phase of the linearised valve, with the limit frequency.
//! - [`canvas`]: the drawing toolkit they share (it uses none of them).
//!
//! Text is rendered in pure Rust (plotters' `ab_glyph` feature) with DejaVu Sans embedded in the
//! binary (crate `dejavu`), registered as `"sans-serif"` ([`canvas`]): no system font,
//! fontconfig or FreeType, and the same pixels on every machine.

use std::process::ExitCode;

use crate::cli::simulate;
use crate::model::linear::LinearError;
use crate::model::ActuatorError;
use crate::ExitStatus;

pub mod bode;
pub mod canvas;
pub mod csv;
pub mod cylinder;
pub mod flow;
pub mod muscle;
pub mod position;
pub mod step;

use self::csv::CsvArgs;
use bode::BodeArgs;
use canvas::ImageError;
use cylinder::CylinderArgs;
use flow::FlowArgs;
use muscle::MuscleArgs;
use position::PositionArgs;
use step::StepArgs;

/// Arguments of `valve_sim plot`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub plot: Plot,
}

/// Which plot to draw.
#[derive(Debug, clap::Subcommand)]
pub enum Plot {
    /// Step response: setpoint, spool position, mass flow and chamber pressure over time.
    Step(StepArgs),
    /// Flow curves G(x) and k_v(x) of one metering edge for the three flow models, and the
    /// flow characteristic against Festo's points.
    Flow(FlowArgs),
    /// A DSNU-25 cylinder on ports A and B: setpoint, position, pressures, force over time.
    Cylinder(CylinderArgs),
    /// Bode plot of the linearised valve: setpoint -> spool position and -> mass flow, with
    /// the limit frequency as Festo defines it.
    Bode(BodeArgs),
    /// A DMSP fluidic muscle's force map: tension over contraction at several pressures, and
    /// its volume.
    Muscle(MuscleArgs),
    /// A CSV of `valve_sim simulate` over time (a terminal's: one line per valve): setpoint,
    /// spool position, chamber pressures and the joints.
    Csv(CsvArgs),
    /// A joint's step response in position control (`--joint elbow`: a muscle pair, or
    /// `cylinder`): target and position, the muscles' or chambers' pressures, the valves'
    /// voltages over time.
    PositionStep(PositionArgs),
}

/// Errors of `valve_sim plot`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Sim(#[from] simulate::Error),
    #[error(transparent)]
    Actuator(#[from] ActuatorError),
    #[error(
        "--inlet-pressure {inlet} Pa and --outlet-pressure {outlet} Pa: allowed finite, outlet > 0 and inlet >= outlet"
    )]
    Pressures { inlet: f64, outlet: f64 },
    #[error("--min-freq {min} Hz and --max-freq {max} Hz: allowed finite, 0 < min < max")]
    Frequencies { min: f64, max: f64 },
    #[error("{option} = {value} is out of range: allowed [{min}, {max}]")]
    OutOfRange {
        option: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error(transparent)]
    Csv(#[from] csv::CsvError),
    #[error("small-signal model: {0}")]
    Linear(#[from] LinearError),
    #[error(transparent)]
    Image(#[from] ImageError),
}

impl ExitStatus for Error {
    fn exit_code(&self) -> u8 {
        match self {
            Error::Sim(e) => e.exit_code(),
            Error::Pressures { .. }
            | Error::Frequencies { .. }
            | Error::OutOfRange { .. }
            | Error::Csv(_)
            | Error::Linear(_)
            | Error::Actuator(_) => 2,
            Error::Image(_) => 1,
        }
    }
}

pub fn run(args: Args) -> Result<ExitCode, Error> {
    match args.plot {
        Plot::Step(a) => step::step(&a)?,
        Plot::Flow(a) => flow::flow(&a)?,
        Plot::Cylinder(a) => cylinder::cylinder(&a)?,
        Plot::Bode(a) => bode::bode(&a)?,
        Plot::Muscle(a) => muscle::muscle_plot(&a)?,
        Plot::Csv(a) => csv::csv_plot(&a)?,
        Plot::PositionStep(a) => position::position_step(&a)?,
    }
    Ok(ExitCode::SUCCESS)
}
