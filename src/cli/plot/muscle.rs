//! `valve_sim plot muscle`: the force map of a Festo DMSP fluidic muscle, the model's tension
//! F(p, eps) over the contraction at several pressures, and its volume V(eps) below
//! ([`crate::model::actuator::muscle`]): where a muscle lifting a load comes to rest (its
//! tension equals the load) and how much air a contraction takes.

use crate::model::actuator::muscle::{Muscle, CATALOGUE_GAUGE};
use crate::model::actuator::table::{self, DEFAULT_MUSCLE_PRESET, MUSCLE_PRESETS};
use crate::model::{param_spec, Actuator, ParamKind};

use plotters::prelude::SeriesLabelPosition;

use super::canvas::{canvas, panel, render, Axes, ImageArgs, PlotError, Series, PALETTE};
use super::Error;

/// Arguments of `valve_sim plot muscle`.
#[derive(Debug, clap::Args)]
pub struct MuscleArgs {
    /// Muscle size, as the node's `muscle_preset`.
    #[arg(long, value_name = "P", default_value = DEFAULT_MUSCLE_PRESET,
          value_parser = clap::builder::PossibleValuesParser::new(MUSCLE_PRESETS))]
    pub muscle_preset: String,
    /// Nominal (uncontracted) length, m, as the node's `muscle_length` (the volume scales
    /// with it; the tension at a contraction does not).
    #[arg(long, value_name = "M", default_value_t = 0.2)]
    pub muscle_length: f64,
    /// A pressure to draw the tension at, Pa absolute (repeatable; default 1, 2, 4 and 6 bar
    /// gauge, the last the catalogue's).
    #[arg(long = "pressure", value_name = "PA")]
    pub pressures: Vec<f64>,
    #[command(flatten)]
    pub image: ImageArgs,
}

/// Points per curve.
const POINTS: usize = 201;

/// The muscle of `a`, validated by the model's ranges.
fn muscle(a: &MuscleArgs) -> Result<Muscle, Error> {
    let built = table::build(
        "muscle",
        Some(&a.muscle_preset),
        [("muscle_length", a.muscle_length)],
    )
    .expect("a muscle preset of MUSCLE_PRESETS and a muscle's parameter");
    let (min, max) = built
        .range("muscle_length")
        .expect("a muscle's length has a range");
    if !(a.muscle_length.is_finite() && (min..=max).contains(&a.muscle_length)) {
        return Err(Error::OutOfRange {
            option: "--muscle-length",
            value: a.muscle_length,
            min,
            max,
        });
    }
    let Actuator::Muscle(m) = built else {
        unreachable!("`muscle` builds a muscle")
    };
    Ok(m.muscle)
}

/// The pressures of `a` (or the default ones), validated by the supply pressure's range.
fn pressures(a: &MuscleArgs, ambient: f64) -> Result<Vec<f64>, Error> {
    if a.pressures.is_empty() {
        return Ok([1e5, 2e5, 4e5, CATALOGUE_GAUGE]
            .map(|g| ambient + g)
            .to_vec());
    }
    let spec = param_spec("supply_pressure").expect("the supply pressure is a parameter");
    let ParamKind::Float { min, max } = spec.kind else {
        unreachable!("a pressure is a float")
    };
    for &p in &a.pressures {
        if !(p.is_finite() && (min..=max).contains(&p)) {
            return Err(Error::OutOfRange {
                option: "--pressure",
                value: p,
                min,
                max,
            });
        }
    }
    Ok(a.pressures.clone())
}

/// Computes the force map and draws it into `--out`.
pub(super) fn muscle_plot(a: &MuscleArgs) -> Result<(), Error> {
    let m = muscle(a)?;
    let pressures = pressures(a, m.ambient_pressure)?;
    let eps: Vec<f64> = (0..POINTS)
        .map(|i| m.max_contraction * i as f64 / (POINTS - 1) as f64)
        .collect();
    let labels: Vec<String> = (pressures.iter())
        .map(|p| format!("{:.1} bar gauge", (p - m.ambient_pressure) * 1e-5))
        .collect();
    let forces: Vec<Series> = (pressures.iter().zip(&labels).enumerate())
        .map(|(i, (&p, label))| {
            let pts = eps.iter().map(|&e| (e * 100.0, m.force(p, e))).collect();
            (label.as_str(), PALETTE[i % PALETTE.len()], pts)
        })
        .collect();
    let volume: Vec<Series> = vec![(
        "volume",
        PALETTE[0],
        eps.iter()
            .map(|&e| (e * 100.0, m.volume(e) * 1e6))
            .collect(),
    )];
    let title = format!(
        "{} muscle, {} mm long: tension and volume over the contraction",
        a.muscle_preset.replace("dmsp_", "DMSP-"),
        a.muscle_length * 1e3
    );
    let x = (0.0, m.max_contraction * 100.0);
    Ok(render(&a.image, |img| {
        draw(img, &title, x, &forces, &volume)
    })?)
}

fn draw(
    img: &ImageArgs,
    title: &str,
    x: (f64, f64),
    forces: &[Series],
    volume: &[Series],
) -> Result<(), PlotError> {
    let (root, body) = canvas(img, title)?;
    let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 * 2 / 3);
    let axes = |x_desc, y_desc, legend| Axes {
        x,
        x_desc,
        y_desc,
        legend,
    };
    let upper = SeriesLabelPosition::UpperRight;
    panel(&top, &axes(None, "tension / N", upper), forces)?;
    let x_desc = Some("contraction / % of the nominal length");
    let lower = SeriesLabelPosition::LowerRight;
    panel(&bottom, &axes(x_desc, "volume / cm³", lower), volume)?;
    root.present()
}
