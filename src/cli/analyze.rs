//! `valve_sim analyze`: the transfer-function view (Table 1), the steady-state flow curves of
//! all three flow models, the catalogue figures of a preset and the small-signal view (poles,
//! spool mode; [`super::small_signal`]), as text or one JSON object.

use std::fmt::{self, Write as _};
use std::process::ExitCode;

use serde::{Serialize, Serializer};

use super::small_signal::SmallSignal;
use crate::model::analysis::{
    self, CharacteristicPoint, CurvePoint, Datasheet, Table1, NOMINAL_INLET, NOMINAL_OUTLET,
    PAPER_INLET, PAPER_OUTLET,
};
use crate::model::linear::{LinearError, OperatingPoint};
use crate::model::{
    catalogue, check_stability, Catalogue, ConfigError, FlowModel, ParamValue, ValveParams,
};

/// Arguments of `valve_sim analyze`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub valve: super::simulate::ValveArgs,
    /// Inlet pressure of the flow curves, Pa absolute (default 5 bar, the paper's Fig. 5/6).
    #[arg(long, default_value_t = PAPER_INLET)]
    pub inlet_pressure: f64,
    /// Outlet pressure of the flow curves, Pa absolute (default 3 bar).
    #[arg(long, default_value_t = PAPER_OUTLET)]
    pub outlet_pressure: f64,
    #[command(flatten)]
    pub point: super::small_signal::PointArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Text,
    Json,
}

/// Errors of `valve_sim analyze`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Valve(#[from] super::simulate::Error),
    #[error("{0}")]
    Config(#[from] ConfigError),
    #[error("small-signal analysis: {0}")]
    Linear(#[from] LinearError),
    #[error(
        "--inlet-pressure {inlet} Pa must be finite, positive and >= --outlet-pressure {outlet} Pa"
    )]
    Pressures { inlet: f64, outlet: f64 },
    #[error("writing the analysis to standard output: {0}")]
    Stdout(#[source] std::io::Error),
}

impl crate::ExitStatus for Error {
    fn exit_code(&self) -> u8 {
        match self {
            Error::Stdout(_) => 1,
            _ => 2,
        }
    }
}

pub fn run(args: Args) -> Result<ExitCode, Error> {
    let p = args.valve.params()?;
    check_stability(&p)?;
    let (p_in, p_out) = (args.inlet_pressure, args.outlet_pressure);
    if !(p_in.is_finite() && p_out.is_finite() && p_out > 0.0 && p_in >= p_out) {
        return Err(Error::Pressures {
            inlet: p_in,
            outlet: p_out,
        });
    }
    let a = Analysis::of(&p, p_in, p_out, args.point.point(&p))?;
    let text = match args.format {
        // Through a `Value`: its objects keep their keys sorted.
        Format::Json => format!(
            "{}\n",
            serde_json::to_value(&a).expect("an analysis serializes")
        ),
        Format::Text => {
            let mut o = String::new();
            a.print(&mut o).expect("writing to a String cannot fail");
            o
        }
    };
    super::print(&text).map_err(Error::Stdout)?;
    Ok(ExitCode::SUCCESS)
}

/// Everything `analyze` reports; serialized, it is the JSON output.
#[derive(Debug, Serialize)]
struct Analysis<'a> {
    preset: &'a str,
    flow_model: &'static str,
    table1: Table1,
    #[serde(flatten)]
    datasheet: Datasheet,
    catalogue: Option<&'static Catalogue>,
    flow_curves: FlowCurves,
    flow_characteristic: Vec<CharacteristicPoint>,
    small_signal: SmallSignal,
    #[serde(serialize_with = "as_map")]
    parameters: Vec<(&'static str, ParamValue)>,
    #[serde(skip)]
    supply_pressure: f64,
}

/// The steady-state flow of one edge per flow model, between two fixed pressures.
#[derive(Debug, Serialize)]
struct FlowCurves {
    inlet_pressure_pa: f64,
    outlet_pressure_pa: f64,
    /// Per flow model, in [`FlowModel::ALL`] order.
    #[serde(serialize_with = "as_map")]
    models: Vec<(&'static str, Vec<CurvePoint>)>,
}

/// Serializes pairs as a map.
fn as_map<K: Serialize, V: Serialize, S: Serializer>(
    pairs: &[(K, V)],
    s: S,
) -> Result<S::Ok, S::Error> {
    s.collect_map(pairs.iter().map(|(k, v)| (k, v)))
}

impl<'a> Analysis<'a> {
    fn of(p: &'a ValveParams, p_in: f64, p_out: f64, point: OperatingPoint) -> Result<Self, Error> {
        Ok(Analysis {
            preset: &p.preset,
            flow_model: p.flow_model.into(),
            table1: analysis::table1(p, p_in, p_out),
            datasheet: analysis::datasheet(p)?,
            catalogue: catalogue(&p.preset),
            flow_curves: FlowCurves {
                inlet_pressure_pa: p_in,
                outlet_pressure_pa: p_out,
                models: FlowModel::ALL
                    .iter()
                    .map(|&m| (m.into(), analysis::flow_curve(p, m, p_in, p_out, 11)))
                    .collect(),
            },
            flow_characteristic: analysis::flow_characteristic(
                p,
                p.flow_model,
                NOMINAL_INLET,
                NOMINAL_OUTLET,
            ),
            small_signal: SmallSignal::of(p, point)?,
            parameters: p.values(),
            supply_pressure: p.supply_pressure,
        })
    }

    /// The text report.
    fn print(&self, o: &mut String) -> fmt::Result {
        writeln!(o, "preset {}  flow model {}", self.preset, self.flow_model)?;
        self.print_table1(o)?;
        self.print_curves(o)?;
        self.print_catalogue(o)?;
        writeln!(
            o,
            "\nFlow characteristic (6 -> 5 bar gauge), standard l/min, supply -> A positive"
        )?;
        for c in self.flow_characteristic.iter().step_by(5) {
            writeln!(o, "  {:5.1} V  {:9.1}", c.voltage, c.flow_l_min)?;
        }
        let t = &self.table1;
        self.small_signal
            .print(o, [t.t_m_s, t.xi, t.t_m_gd_s, t.xi_gd])
    }

    fn print_table1(&self, o: &mut String) -> fmt::Result {
        let t = &self.table1;
        let (p_in, p_out) = (
            self.flow_curves.inlet_pressure_pa,
            self.flow_curves.outlet_pressure_pa,
        );
        writeln!(
            o,
            "\nTransfer function (Table 1; xi as in T_m^2 s^2 + xi T_m s + 1, zeta = xi/2)"
        )?;
        writeln!(o, "  k_em {:.6e} N/V   T_em {:.6e} s", t.k_em, t.t_em)?;
        writeln!(
            o,
            "  c_gd {:.6e} N/m   k_in {:.6e} N s/m   (eq. 12, 13 at choked flow, {:.0} Pa)",
            t.c_gd, t.k_in, self.supply_pressure
        )?;
        writeln!(
            o,
            "  k_v  {:.6e} m^3/(s m) at full opening, {:.0} -> {:.0} Pa",
            t.k_v, p_in, p_out
        )?;
        writeln!(
            o,
            "                                  T_m, s        xi       zeta"
        )?;
        writeln!(
            o,
            "  with gas-dynamic forces     {:.5e}   {:.4}   {:.4}",
            t.t_m_gd_s, t.xi_gd, t.zeta_gd
        )?;
        writeln!(
            o,
            "  without gas-dynamic forces  {:.5e}   {:.4}   {:.4}",
            t.t_m_s, t.xi, t.zeta
        )?;
        Ok(())
    }

    fn print_curves(&self, o: &mut String) -> fmt::Result {
        let FlowCurves {
            inlet_pressure_pa: p_in,
            outlet_pressure_pa: p_out,
            models: curves,
        } = &self.flow_curves;
        writeln!(
            o,
            "\nSteady-state flow of one edge, {p_in:.0} -> {p_out:.0} Pa: G in g/s, k_v in m^3/(s m)"
        )?;
        write!(o, "  x/x_max")?;
        for (m, _) in curves {
            write!(o, "  {m:>9} G  {m:>9} k_v")?;
        }
        writeln!(o)?;
        for i in 0..curves[0].1.len() {
            write!(o, "  {:7.2}", curves[0].1[i].opening)?;
            for (_, c) in curves {
                write!(o, "  {:11.4}  {:13.4e}", c[i].mass_flow * 1e3, c[i].k_v)?;
            }
            writeln!(o)?;
        }
        Ok(())
    }

    fn print_catalogue(&self, o: &mut String) -> fmt::Result {
        writeln!(
            o,
            "\nCatalogue figures (6 -> 5 bar gauge, DIN 1343)       model     catalogue"
        )?;
        let d = &self.datasheet;
        type Row = (
            &'static str,
            f64,
            usize,
            fn(&Catalogue) -> f64,
            &'static str,
        );
        let rows: [Row; 4] = [
            (
                "nominal flow, l/min",
                d.nominal_flow_l_min,
                1,
                |c| c.nominal_flow_l_min,
                "",
            ),
            (
                "limit frequency (-3 dB, full stroke), Hz",
                d.limit_frequency_hz,
                1,
                |c| c.limit_frequency_hz,
                "",
            ),
            (
                "mid-position leakage, l/min",
                d.leakage_l_min,
                2,
                |c| c.max_leakage_l_min,
                "< ",
            ),
            (
                "hysteresis, % of stroke",
                d.hysteresis_percent,
                3,
                |c| c.max_hysteresis_percent,
                "< ",
            ),
        ];
        for (name, value, digits, catalogue_value, relation) in rows {
            let reference = self.catalogue.map_or("-".to_string(), |c| {
                format!("{relation}{}", catalogue_value(c))
            });
            writeln!(o, "  {name:<45}  {value:9.digits$}  {reference}")?;
        }
        Ok(())
    }
}
