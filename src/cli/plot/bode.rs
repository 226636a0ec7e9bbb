//! `valve_sim plot bode`: magnitude and phase of the linearised valve ([`crate::model::linear`])
//! from the setpoint to the spool position and to the mass flow into A, over a logarithmic
//! frequency axis. Magnitudes are in dB relative to their value at 2 Hz (the reference of the
//! catalogue's limit frequency, [`crate::model::analysis::limit_frequency_hz`]), with the
//! -3 dB line.
//!
//! The limit frequency is marked as Festo defines it: -3 dB of the spool position at the
//! maximum spool stroke, i.e. for a full-stroke sine 5 +/- 5 V, which the linear model cannot
//! give (a large-signal figure); it is simulated with the full model (red line). The
//! small-signal -3 dB of the position (green) and, for an MPYE preset, the catalogue's figure
//! (wide black, under the red) are marked beside it.

use plotters::prelude::*;

use crate::cli::simulate::{self, ValveArgs};
use crate::cli::small_signal::PointArgs;
use crate::model::analysis;
use crate::model::catalogue;
use crate::model::linear::{linearise, Linear, OUTPUTS, OUT_MASS_FLOW, OUT_POSITION, REFERENCE_HZ};

use super::canvas::{canvas, render, Area, ImageArgs, PlotError, BLUE_, GREEN_, RED_};
use super::Error;

/// Arguments of `valve_sim plot bode`.
#[derive(Debug, clap::Args)]
pub struct BodeArgs {
    #[command(flatten)]
    pub valve: ValveArgs,
    #[command(flatten)]
    pub point: PointArgs,
    /// Lowest frequency, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 1.0)]
    pub min_freq: f64,
    /// Highest frequency, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 2000.0)]
    pub max_freq: f64,
    #[command(flatten)]
    pub image: ImageArgs,
}

/// Points of each curve, log-spaced.
const POINTS: usize = 400;

/// A marked frequency: label, colour, line width (px), Hz.
type Mark = (String, RGBColor, u32, f64);

/// Linearises, computes the curves and the marks, and draws them into `--out`.
pub(super) fn bode(a: &BodeArgs) -> Result<(), Error> {
    let p = a.valve.params()?;
    let (f0, f1) = (a.min_freq, a.max_freq);
    if !(f0.is_finite() && f1.is_finite() && f0 > 0.0 && f1 > f0) {
        return Err(Error::Frequencies { min: f0, max: f1 });
    }
    let point = a.point.point(&p);
    let l = linearise(&p, point)?;
    let full_stroke = analysis::limit_frequency_hz(&p).map_err(simulate::Error::from)?;
    // the catalogue's figure first, wide, so that the model's on top of it stays visible
    let mut marks: Vec<Mark> = catalogue(&p.preset)
        .map(|c| {
            let f = c.limit_frequency_hz;
            (format!("catalogue limit frequency {f} Hz"), BLACK, 6, f)
        })
        .into_iter()
        .collect();
    marks.push((
        format!("limit frequency (Festo: -3 dB, full stroke), model {full_stroke:.1} Hz"),
        RED_,
        2,
        full_stroke,
    ));
    if let Some(f) = l.minus_3db_hz(OUT_POSITION) {
        marks.push((format!("small-signal -3 dB of x {f:.1} Hz"), GREEN_, 2, f));
    }
    let curves = curves(&l, f0, f1);
    let title = format!(
        "Bode, linearised at {} V, chambers {:.2} bar abs: preset {}, flow model {}",
        point.setpoint_v,
        point.pressure_a_pa * 1e-5,
        p.preset,
        p.flow_model
    );
    Ok(render(&a.image, |img| {
        draw(img, &title, (f0, f1), &curves, &marks)
    })?)
}

/// Per output: (Hz, dB re 2 Hz) and (Hz, unwrapped phase in degrees).
type Curves = [[Vec<(f64, f64)>; 2]; OUTPUTS];

fn curves(l: &Linear, f0: f64, f1: f64) -> Curves {
    let reference = l.frequency_response(REFERENCE_HZ);
    std::array::from_fn(|out| {
        let (mut mag, mut phase) = (Vec::new(), Vec::new());
        let mut last = 0.0_f64;
        for i in 0..POINTS {
            let f = f0 * (f1 / f0).powf(i as f64 / (POINTS - 1) as f64);
            let (Some(g), Some(r)) = (l.frequency_response(f), reference) else {
                continue;
            };
            let ratio = g[out] / r[out];
            mag.push((f, 20.0 * ratio.norm().log10()));
            // unwrap: the step to the previous point is at most half a turn
            let mut deg = g[out].arg().to_degrees();
            deg -= 360.0 * ((deg - last) / 360.0).round();
            last = deg;
            phase.push((f, deg));
        }
        [mag, phase]
    })
}

fn draw(
    img: &ImageArgs,
    title: &str,
    f: (f64, f64),
    curves: &Curves,
    marks: &[Mark],
) -> Result<(), PlotError> {
    let (root, body) = canvas(img, title)?;
    let panels = body.split_evenly((2, 2));
    let names = [
        (OUT_POSITION, "setpoint -> spool position x"),
        (OUT_MASS_FLOW, "setpoint -> mass flow into A"),
    ];
    for (col, (out, name)) in names.into_iter().enumerate() {
        for row in 0..2 {
            // the marks' legend once, in the top left panel
            let legend = row == 0 && col == 0;
            let caption = if row == 0 { name } else { "" };
            bode_panel(
                &panels[2 * row + col],
                f,
                caption,
                row,
                &curves[out][row],
                marks,
                legend,
            )?;
        }
    }
    root.present()
}

/// One panel: magnitude (`row` 0, with the -3 dB line) or phase (1) over log frequency, the
/// marked frequencies as vertical lines.
fn bode_panel(
    area: &Area,
    (f0, f1): (f64, f64),
    caption: &str,
    row: usize,
    pts: &[(f64, f64)],
    marks: &[Mark],
    legend: bool,
) -> Result<(), PlotError> {
    let (lo, hi) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    let (lo, hi) = if lo.is_finite() {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    };
    let pad = 0.06 * (hi - lo).max(1.0);
    let (y0, y1) = (lo - pad, hi + pad);
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .margin_right(24)
        .caption(caption, ("sans-serif", 18))
        .x_label_area_size(48)
        .y_label_area_size(70)
        .build_cartesian_2d((f0..f1).log_scale(), y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("frequency / Hz")
        .y_desc(["magnitude / dB re 2 Hz", "phase / deg"][row])
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let key = |color: RGBColor| {
        move |(x, y): (i32, i32)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
    };
    chart
        .draw_series(LineSeries::new(pts.iter().copied(), BLUE_.stroke_width(2)))?
        .label("linearised model")
        .legend(key(BLUE_));
    if row == 0 {
        let grey = RGBColor(150, 150, 150);
        chart
            .draw_series(LineSeries::new(
                [(f0, -3.0), (f1, -3.0)],
                grey.stroke_width(2),
            ))?
            .label("-3 dB")
            .legend(key(grey));
    }
    for (label, color, width, f) in marks.iter().filter(|m| (f0..=f1).contains(&m.3)) {
        let line = [(*f, y0), (*f, y1)];
        let series = chart.draw_series(LineSeries::new(line, color.stroke_width(*width)))?;
        if legend {
            series.label(label.as_str()).legend(key(*color));
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}
