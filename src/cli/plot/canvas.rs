//! The drawing toolkit the plots share: the output file and its size ([`ImageArgs`]), writing
//! a PNG (`render`), a titled white canvas, panels of lines with axes and a legend, panels
//! stacked over a shared time axis, and the colours. It knows no plot and no model.

use std::fs::OpenOptions;
use std::io;
use std::path::PathBuf;
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;

/// Output file and size of a plot.
#[derive(Debug, clap::Args)]
pub struct ImageArgs {
    /// PNG output file.
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
    /// Image width, px.
    #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(MIN_PX..=MAX_PX))]
    pub width: u32,
    /// Image height, px.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(MIN_PX..=MAX_PX))]
    pub height: u32,
}

const MIN_PX: i64 = 300;
const MAX_PX: i64 = 8000;

/// An error of plotters' bitmap backend.
pub type PlotError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// Why a plot was not written.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("cannot write `{path}`: {source}")]
    Write { path: PathBuf, source: io::Error },
    #[error("cannot draw `{path}`: {source}")]
    Draw { path: PathBuf, source: PlotError },
}

/// Draws a plot into `--out`. Opens the file first, so that an I/O error is reported with its
/// cause (plotters writes it only at the end); if drawing fails, a file that did not exist
/// before is removed again.
pub(super) fn render(
    img: &ImageArgs,
    draw: impl FnOnce(&ImageArgs) -> Result<(), PlotError>,
) -> Result<(), ImageError> {
    let path = &img.out;
    let existed = path.exists();
    OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .map_err(|source| ImageError::Write {
            path: path.clone(),
            source,
        })?;
    draw(img).map_err(|source| {
        if !existed {
            // The drawing error is the one to report; a leftover empty file is harmless.
            std::fs::remove_file(path).ok();
        }
        ImageError::Draw {
            path: path.clone(),
            source,
        }
    })
}

pub(super) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// A white image with a title: the whole image (to present) and the area below the title.
pub(super) fn canvas<'a>(
    img: &'a ImageArgs,
    title: &str,
) -> Result<(Area<'a>, Area<'a>), PlotError> {
    register_font();
    let root = BitMapBackend::new(&img.out, (img.width, img.height)).into_drawing_area();
    root.fill(&WHITE)?;
    let body = root.titled(title, ("sans-serif", 22))?;
    Ok((root, body))
}

/// Registers the embedded DejaVu Sans as plotters' `"sans-serif"` (once per process).
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let font = dejavu::sans::regular();
        if plotters::style::register_font("sans-serif", FontStyle::Normal, font).is_err() {
            panic!("the embedded DejaVu Sans is not a font ab_glyph reads");
        }
    });
}

/// One line of a panel: label, colour, points.
pub(super) type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

pub(super) const BLUE_: RGBColor = RGBColor(31, 119, 180);
pub(super) const ORANGE_: RGBColor = RGBColor(255, 127, 14);
pub(super) const GREEN_: RGBColor = RGBColor(44, 160, 44);
pub(super) const RED_: RGBColor = RGBColor(214, 39, 40);
pub(super) const PURPLE_: RGBColor = RGBColor(148, 103, 189);
pub(super) const BROWN_: RGBColor = RGBColor(140, 86, 75);
/// The colours of a plot's n-th line, in turn (they repeat after six).
pub(super) const PALETTE: [RGBColor; 6] = [BLUE_, ORANGE_, GREEN_, RED_, PURPLE_, BROWN_];

/// Panels stacked over a shared time axis from 0 to `t_end` ms, one per `(y label, lines)`.
pub(super) fn time_panels(
    img: &ImageArgs,
    title: &str,
    t_end: f64,
    content: &[(&str, Vec<Series>)],
) -> Result<(), PlotError> {
    let (root, body) = canvas(img, title)?;
    let panels = body.split_evenly((content.len(), 1));
    let last = content.len() - 1;
    for (i, (area, (y_desc, lines))) in panels.iter().zip(content).enumerate() {
        let axes = Axes {
            x: (0.0, t_end),
            x_desc: (i == last).then_some("time / ms"),
            y_desc,
            legend: SeriesLabelPosition::LowerRight,
        };
        panel(area, &axes, lines)?;
    }
    root.present()
}

/// The y range of some series, padded by 8 % (and widened if flat).
fn y_range(lines: &[Series]) -> (f64, f64) {
    let (lo, hi) = lines
        .iter()
        .flat_map(|(_, _, pts)| pts.iter().map(|p| p.1))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        });
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9 + (hi.abs() + lo.abs()) * 1e-3);
    (lo - pad, hi + pad)
}

/// The axes of a panel.
pub(super) struct Axes<'a> {
    pub x: (f64, f64),
    /// Axis label under the x axis (only the bottom panel of a column has one).
    pub x_desc: Option<&'a str>,
    pub y_desc: &'a str,
    pub legend: SeriesLabelPosition,
}

/// A panel's chart (to draw more into).
pub(super) type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One panel: axes with labels, mesh, lines and a legend.
pub(super) fn panel<'a, 'b>(
    area: &'a Area<'b>,
    axes: &Axes,
    lines: &[Series],
) -> Result<Chart<'a, 'b>, PlotError> {
    let Axes {
        x, x_desc, y_desc, ..
    } = *axes;
    let (y0, y1) = y_range(lines);
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .margin_right(24)
        .x_label_area_size(if x_desc.is_some() { 48 } else { 28 })
        .y_label_area_size(80)
        .build_cartesian_2d(x.0..x.1, y0..y1)?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(y_desc)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235));
    if let Some(d) = x_desc {
        mesh.x_desc(d);
    }
    mesh.draw()?;
    for (label, color, pts) in lines {
        let color = *color;
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))?
            .label(*label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(axes.legend.clone())
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()?;
    Ok(chart)
}
