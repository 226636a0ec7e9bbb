//! `valve_sim plot step`: the step response of one valve (setpoint, spool position, mass flow
//! and chamber pressure), one panel each over a shared time axis.

use std::io;

use crate::cli::profile::Profile;
use crate::cli::simulate::{self, run_ticks, tick_count, ProfileCommand, TickSink, ValveArgs};
use crate::model::{Output, Valve};

use super::canvas::{
    render, time_panels, ImageArgs, PlotError, Series, BLUE_, GREEN_, ORANGE_, RED_,
};
use super::Error;

/// Arguments of `valve_sim plot step`.
#[derive(Debug, clap::Args)]
pub struct StepArgs {
    #[command(flatten)]
    pub valve: ValveArgs,
    /// Setpoint profile (same syntax as `simulate --input`).
    #[arg(long, value_name = "PROFILE", default_value = "step:to=7.5,at=0.01")]
    pub input: String,
    /// Simulated time, s.
    #[arg(long, value_name = "T", default_value_t = 0.1)]
    pub duration: f64,
    #[command(flatten)]
    pub image: ImageArgs,
}

/// Collects every command event and output of a run (for plotting).
#[derive(Debug, Default)]
pub struct Collect {
    pub commands: Vec<ProfileCommand>,
    pub outputs: Vec<Output>,
}

impl TickSink for Collect {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        self.commands.extend(command);
        self.outputs.push(*out);
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// Runs the valve through `--input` and draws the response into `--out`.
pub(super) fn step(a: &StepArgs) -> Result<(), Error> {
    let params = a.valve.params()?;
    let profile: Profile = a.input.parse().map_err(simulate::Error::from)?;
    let ticks = tick_count(a.duration, params.rate_hz)?;
    let title = format!(
        "Step response: preset {}, flow model {}, input {}",
        params.preset, params.flow_model, a.input
    );
    let mut valve = Valve::new(params).map_err(simulate::Error::from)?;
    let mut run = Collect::default();
    run_ticks(&mut valve, &profile, ticks, &mut run).expect("Collect never fails");
    Ok(render(&a.image, |img| draw_step(img, &title, &run))?)
}

fn draw_step(img: &ImageArgs, title: &str, run: &Collect) -> Result<(), PlotError> {
    let rows = &run.outputs;
    let t_ms: Vec<f64> = rows.iter().map(|o| o.time_s * 1e3).collect();
    let series = |f: fn(&Output) -> f64| -> Vec<(f64, f64)> {
        t_ms.iter().zip(rows).map(|(&t, o)| (t, f(o))).collect()
    };
    let t_end = t_ms.last().copied().unwrap_or(1.0);
    // The command as a staircase: each event holds until the next one (or the end).
    let mut command = Vec::with_capacity(2 * run.commands.len());
    for (i, c) in run.commands.iter().enumerate() {
        let until = run.commands.get(i + 1).map_or(t_end, |n| n.time_s * 1e3);
        command.push((c.time_s * 1e3, c.voltage));
        command.push((until, c.voltage));
    }
    let content: [(&str, Vec<Series>); 4] = [
        (
            "setpoint / V",
            vec![
                ("applied (output)", BLUE_, series(|o| o.applied_voltage)),
                ("command (event)", ORANGE_, command),
            ],
        ),
        (
            "spool position / mm",
            vec![("x", BLUE_, series(|o| o.spool_position * 1e3))],
        ),
        (
            "mass flow into A / g/s",
            vec![("G", GREEN_, series(|o| o.mass_flow * 1e3))],
        ),
        (
            "pressure / bar abs",
            vec![
                ("chamber A", RED_, series(|o| o.pressure_a * 1e-5)),
                ("chamber B", BLUE_, series(|o| o.pressure_b * 1e-5)),
            ],
        ),
    ];
    time_panels(img, title, t_end, &content)
}
