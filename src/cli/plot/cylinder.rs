//! `valve_sim plot cylinder`: the step response of a DSNU-25 cylinder on the valve's ports A
//! (piston side) and B (rod side): setpoint, piston position, both chamber pressures and the
//! pneumatic force against the load, one panel each over a shared time axis
//! ([`crate::model::actuator::cylinder`]). `--set` takes the cylinder's parameters by the
//! node's names (`bore`, `stroke`, `piston_mass`, ...) as `simulate --actuator cylinder` does,
//! every other `--set` going to the valve.

use crate::cli::profile::Profile;
use crate::cli::simulate::{self, single, tick_count, ValveArgs};
use crate::model::{Actuated, ActuatedOutput, Actuator};

use super::canvas::{
    render, time_panels, ImageArgs, PlotError, Series, BLUE_, GREEN_, ORANGE_, RED_,
};
use super::Error;

/// Arguments of `valve_sim plot cylinder`.
#[derive(Debug, clap::Args)]
pub struct CylinderArgs {
    #[command(flatten)]
    pub valve: ValveArgs,
    /// Setpoint profile (same syntax as `simulate --input`).
    #[arg(long, value_name = "PROFILE", default_value = "step:to=6.5,at=0.02")]
    pub input: String,
    /// Simulated time, s.
    #[arg(long, value_name = "T", default_value_t = 0.25)]
    pub duration: f64,
    /// External load force against extension, N (`--set load_force=N` overrides it).
    #[arg(long, value_name = "N", default_value_t = 100.0)]
    pub load: f64,
    /// RK4 steps per tick (the cylinder's chambers, small at its end stops, need 9 at 1 kHz
    /// with the default valve; fewer is refused, naming how many); overrides the preset's.
    #[arg(long, value_name = "K", default_value_t = 10)]
    pub substeps: i64,
    #[command(flatten)]
    pub image: ImageArgs,
}

/// Runs the cylinder and draws it into `--out`.
pub(super) fn cylinder(a: &CylinderArgs) -> Result<(), Error> {
    // `--load` first, so that a `--set load_force` wins.
    let load = format!("load_force={:?}", a.load);
    let args = ValveArgs {
        set: [vec![load], a.valve.set.clone()].concat(),
        ..a.valve.clone()
    };
    let (actuator, valve) = single::actuator("cylinder", &args).map_err(simulate::Error::from)?;
    let mut params = valve.params()?;
    params.chambers = 2;
    params
        .set("substeps", &crate::model::ParamValue::I64(a.substeps))
        .map_err(simulate::Error::from)?;
    let profile: Profile = a.input.parse().map_err(simulate::Error::from)?;
    let ticks = tick_count(a.duration, params.rate_hz)?;
    let Actuator::Cylinder(c) = actuator else {
        unreachable!("a cylinder's parameters make a cylinder")
    };
    let title = format!(
        "cylinder (bore {} mm, stroke {} mm) on preset {}: input {}, load {} N",
        c.bore * 1e3,
        c.stroke * 1e3,
        params.preset,
        a.input,
        c.load_force
    );
    let mut sys = Actuated::new(std::slice::from_ref(&params), actuator)?;
    let rows: Vec<ActuatedOutput> = (0..ticks)
        .map(|i| {
            sys.command(0, profile.voltage_at(i as f64 / params.rate_hz));
            sys.step()
        })
        .collect();
    Ok(render(&a.image, |img| {
        draw(img, &title, &rows, c.load_force)
    })?)
}

fn draw(img: &ImageArgs, title: &str, rows: &[ActuatedOutput], load: f64) -> Result<(), PlotError> {
    let series = |f: &dyn Fn(&ActuatedOutput) -> f64| -> Vec<(f64, f64)> {
        rows.iter()
            .map(|o| (o.valves[0].time_s * 1e3, f(o)))
            .collect()
    };
    let joint = |o: &ActuatedOutput| o.joint.unwrap_or_default();
    let t_end = rows.last().map_or(1.0, |o| o.valves[0].time_s * 1e3);
    let content: [(&str, Vec<Series>); 4] = [
        (
            "setpoint / V",
            vec![("applied", BLUE_, series(&|o| o.valves[0].applied_voltage))],
        ),
        (
            "piston position / mm",
            vec![("y", GREEN_, series(&|o| joint(o).position * 1e3))],
        ),
        (
            "pressure / bar abs",
            vec![
                (
                    "chamber A (piston side)",
                    RED_,
                    series(&|o| o.valves[0].pressure_a * 1e-5),
                ),
                (
                    "chamber B (rod side)",
                    BLUE_,
                    series(&|o| o.valves[0].pressure_b * 1e-5),
                ),
            ],
        ),
        (
            "force / N",
            vec![
                ("pneumatic", ORANGE_, series(&|o| joint(o).effort)),
                ("load", BLUE_, series(&|_| load)),
            ],
        ),
    ];
    time_panels(img, title, t_end, &content)
}
