//! `valve_sim plot flow`: the steady-state flow curves G(x) and k_v(x) of the three flow models
//! side by side (the paper's Fig. 5/6), above the valve's flow characteristic (normalised flow
//! vs setpoint at 6 -> 5 bar gauge) with Festo's published points.

use plotters::prelude::*;

use crate::cli::simulate::ValveArgs;
use crate::model::analysis::{self, NOMINAL_INLET, NOMINAL_OUTLET, PAPER_INLET, PAPER_OUTLET};
use crate::model::{FlowModel, ValveParams, FESTO_FLOW_CHARACTERISTIC};

use super::canvas::{
    canvas, panel, render, Axes, ImageArgs, PlotError, Series, BLUE_, GREEN_, ORANGE_, RED_,
};
use super::Error;

/// Arguments of `valve_sim plot flow`.
#[derive(Debug, clap::Args)]
pub struct FlowArgs {
    #[command(flatten)]
    pub valve: ValveArgs,
    /// Inlet pressure, Pa absolute (default 5 bar, the paper's Fig. 5/6).
    #[arg(long, value_name = "PA", default_value_t = PAPER_INLET)]
    pub inlet_pressure: f64,
    /// Outlet pressure, Pa absolute (default 3 bar).
    #[arg(long, value_name = "PA", default_value_t = PAPER_OUTLET)]
    pub outlet_pressure: f64,
    #[command(flatten)]
    pub image: ImageArgs,
}

/// Points per flow curve.
const CURVE_POINTS: usize = 201;

/// Computes the curves and the characteristic and draws them into `--out`.
pub(super) fn flow(a: &FlowArgs) -> Result<(), Error> {
    let p = a.valve.params()?;
    let (p_in, p_out) = (a.inlet_pressure, a.outlet_pressure);
    if !(p_in.is_finite() && p_out.is_finite() && p_out > 0.0 && p_in >= p_out) {
        return Err(Error::Pressures {
            inlet: p_in,
            outlet: p_out,
        });
    }
    let x_mm = p.x_max * 1e3;
    let mut g = Vec::new();
    let mut kv = Vec::new();
    for (model, color) in FlowModel::ALL.into_iter().zip([BLUE_, ORANGE_, GREEN_]) {
        let curve = analysis::flow_curve(&p, model, p_in, p_out, CURVE_POINTS);
        let at = |c: &analysis::CurvePoint| c.opening * x_mm;
        g.push((
            model.into(),
            color,
            curve.iter().map(|c| (at(c), c.mass_flow * 1e3)).collect(),
        ));
        // k_v = Q / x is undefined at x = 0
        kv.push((
            model.into(),
            color,
            curve
                .iter()
                .filter(|c| c.opening > 0.0)
                .map(|c| (at(c), c.k_v))
                .collect(),
        ));
    }
    let title = format!(
        "Flow curves of one metering edge, {:.1} -> {:.1} bar abs: preset {}",
        p_in * 1e-5,
        p_out * 1e-5,
        p.preset
    );
    let characteristic = vec![("model", RED_, characteristic_percent(&p))];
    Ok(render(&a.image, |img| {
        draw_flow(img, &title, (0.0, x_mm), [g, kv], &characteristic)
    })?)
}

/// The flow characteristic at 6 -> 5 bar gauge, % of each branch's maximum, vs setpoint (V).
fn characteristic_percent(p: &ValveParams) -> Vec<(f64, f64)> {
    let ch = analysis::flow_characteristic(p, p.flow_model, NOMINAL_INLET, NOMINAL_OUTLET);
    let (lo, hi) = ch.iter().fold((0.0_f64, 0.0_f64), |(lo, hi), c| {
        (lo.min(c.flow_l_min), hi.max(c.flow_l_min))
    });
    let scale = |q: f64| {
        let max = if q >= 0.0 { hi } else { -lo };
        if max > 0.0 {
            100.0 * q / max
        } else {
            0.0
        }
    };
    ch.iter()
        .map(|c| (c.voltage, scale(c.flow_l_min)))
        .collect()
}

/// Festo's published points of the characteristic on both branches (V, %).
fn festo_points() -> Vec<(f64, f64)> {
    FESTO_FLOW_CHARACTERISTIC
        .iter()
        .flat_map(|&(u, q)| [(u, q), (10.0 - u, -q)])
        .collect()
}

fn draw_flow(
    img: &ImageArgs,
    title: &str,
    x: (f64, f64),
    [g, kv]: [Vec<Series>; 2],
    characteristic: &[Series],
) -> Result<(), PlotError> {
    let (root, body) = canvas(img, title)?;
    let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 * 11 / 20);
    let panels = top.split_evenly((1, 2));
    let axes = |y_desc| Axes {
        x,
        x_desc: Some("spool position x / mm"),
        y_desc,
        legend: SeriesLabelPosition::UpperLeft,
    };
    panel(&panels[0], &axes("mass flow G / g/s"), &g)?;
    panel(&panels[1], &axes("k_v = Q / x / (l/s)/mm"), &kv)?;
    let axes = Axes {
        x: (0.0, 10.0),
        x_desc: Some("setpoint / V   (flow characteristic, 6 -> 5 bar gauge; dots: Festo)"),
        y_desc: "flow / % of max",
        legend: SeriesLabelPosition::UpperLeft,
    };
    let mut chart = panel(&bottom, &axes, characteristic)?;
    chart.draw_series(
        festo_points()
            .into_iter()
            .map(|p| Circle::new(p, 5, BLACK.filled())),
    )?;
    root.present()
}
