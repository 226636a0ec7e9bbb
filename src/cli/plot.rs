//! `valve_sim plot`: PNG plots of a step response (setpoint, spool position, mass flow, chamber
//! pressure, one panel each over a shared time axis) and of the steady-state flow curves G(x)
//! and k_v(x) of the three flow models side by side (the paper's Fig. 5/6), above the valve's
//! flow characteristic (normalised flow vs setpoint at 6 -> 5 bar gauge) with Festo's
//! published points. `plot cylinder` and `plot bode` are in their own modules.
//!
//! Text is rendered in pure Rust (plotters' `ab_glyph` feature) with DejaVu Sans embedded in the
//! binary (crate `dejavu`), registered as `"sans-serif"`: no system font, fontconfig or FreeType,
//! and the same pixels on every machine.

use std::fs::OpenOptions;
use std::io;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;

use crate::cli::profile::Profile;
use crate::cli::simulate::{self, run_ticks, tick_count, ProfileCommand, TickSink, ValveArgs};
use crate::cli::{plot_bode, plot_cylinder};
use crate::model::analysis::{self, NOMINAL_INLET, NOMINAL_OUTLET, PAPER_INLET, PAPER_OUTLET};
use crate::model::linear::LinearError;
use crate::model::{
    ActuatorError, FlowModel, Output, Valve, ValveParams, FESTO_FLOW_CHARACTERISTIC,
};
use crate::ExitStatus;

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
    Cylinder(plot_cylinder::CylinderArgs),
    /// Bode plot of the linearised valve: setpoint -> spool position and -> mass flow, with
    /// the limit frequency as Festo defines it.
    Bode(plot_bode::BodeArgs),
}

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
    #[error("small-signal model: {0}")]
    Linear(#[from] LinearError),
    #[error("cannot write `{path}`: {source}")]
    Write { path: PathBuf, source: io::Error },
    #[error("cannot draw `{path}`: {source}")]
    Draw { path: PathBuf, source: PlotError },
}

/// An error of plotters' bitmap backend.
pub type PlotError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

impl ExitStatus for Error {
    fn exit_code(&self) -> u8 {
        match self {
            Error::Sim(e) => e.exit_code(),
            Error::Pressures { .. }
            | Error::Frequencies { .. }
            | Error::Linear(_)
            | Error::Actuator(_) => 2,
            Error::Write { .. } | Error::Draw { .. } => 1,
        }
    }
}

pub fn run(args: Args) -> Result<ExitCode, Error> {
    match args.plot {
        Plot::Step(a) => step(&a)?,
        Plot::Flow(a) => flow(&a)?,
        Plot::Cylinder(a) => plot_cylinder::cylinder(&a)?,
        Plot::Bode(a) => plot_bode::bode(&a)?,
    }
    Ok(ExitCode::SUCCESS)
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

fn step(a: &StepArgs) -> Result<(), Error> {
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
    render(&a.image, |img| draw_step(img, &title, &run))
}

/// Draws a plot into `--out`. Opens the file first, so that an I/O error is reported with its
/// cause (plotters writes it only at the end); if drawing fails, a file that did not exist
/// before is removed again.
pub(crate) fn render(
    img: &ImageArgs,
    draw: impl FnOnce(&ImageArgs) -> Result<(), PlotError>,
) -> Result<(), Error> {
    let path = &img.out;
    let existed = path.exists();
    OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .map_err(|source| Error::Write {
            path: path.clone(),
            source,
        })?;
    draw(img).map_err(|source| {
        if !existed {
            // The drawing error is the one to report; a leftover empty file is harmless.
            std::fs::remove_file(path).ok();
        }
        Error::Draw {
            path: path.clone(),
            source,
        }
    })
}

/// Points per flow curve.
const CURVE_POINTS: usize = 201;

fn flow(a: &FlowArgs) -> Result<(), Error> {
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
    render(&a.image, |img| {
        draw_flow(img, &title, (0.0, x_mm), [g, kv], &characteristic)
    })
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

pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// A white image with a title: the whole image (to present) and the area below the title.
pub(crate) fn canvas<'a>(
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
pub(crate) type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

pub(crate) const BLUE_: RGBColor = RGBColor(31, 119, 180);
pub(crate) const ORANGE_: RGBColor = RGBColor(255, 127, 14);
pub(crate) const GREEN_: RGBColor = RGBColor(44, 160, 44);
pub(crate) const RED_: RGBColor = RGBColor(214, 39, 40);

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

/// Panels stacked over a shared time axis from 0 to `t_end` ms, one per `(y label, lines)`.
pub(crate) fn time_panels(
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
struct Axes<'a> {
    x: (f64, f64),
    /// Axis label under the x axis (only the bottom panel of a column has one).
    x_desc: Option<&'a str>,
    y_desc: &'a str,
    legend: SeriesLabelPosition,
}

/// A panel's chart (to draw more into).
type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One panel: axes with labels, mesh, lines and a legend.
fn panel<'a, 'b>(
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
