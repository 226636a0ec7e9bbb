//! Typed, validated valve parameters, the by-name registry used by `--set`, ROS parameters and
//! the MCAP metadata, and the presets.
//!
//! All values are SI (Pa absolute, K, m, kg, s). Every parameter appears in [`param_specs`]
//! with unit, allowed range and whether it may change while the model runs. `set` validates
//! the single value against its spec and the whole set against the cross-field rules; on error
//! nothing changes. Whether a set can be integrated stably at its `rate_hz`/`substeps` is
//! checked by [`super::Valve::new`] / [`super::Valve::update_params`] (see
//! [`super::valve::check_stability`]).
//!
//! Preset calibration is documented in [`super::presets`].

use strum::VariantNames;
use thiserror::Error;

use super::gas::{ThermoProcess, KAPPA};

/// Configuration error: always names the field, the value and the allowed range.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    #[error("parameter `{name}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        name: String,
        value: String,
        allowed: String,
    },
    #[error("unknown parameter `{0}`")]
    Unknown(String),
    #[error("parameter `{name}`: cannot parse `{value}` as {expected}")]
    Parse {
        name: String,
        value: String,
        expected: String,
    },
    #[error("unknown preset `{0}`: allowed {1}")]
    UnknownPreset(String, String),
    #[error("parameter set cannot be integrated stably: {0}")]
    Unstable(String),
}

/// Flow model per metering edge.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
    strum::Display,
)]
#[strum(serialize_all = "snake_case")]
pub enum FlowModel {
    Simple,
    Series,
    Iso6358,
}

impl FlowModel {
    pub const ALL: [FlowModel; 3] = [FlowModel::Simple, FlowModel::Series, FlowModel::Iso6358];
}

/// Dry friction of the spool (the paper neglects it; it produces the datasheet hysteresis).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
    strum::Display,
)]
#[strum(serialize_all = "snake_case")]
pub enum FrictionModel {
    None,
    /// Coulomb friction while sliding, stiction up to `static_friction` (Karnopp stick zone).
    Karnopp,
    /// Karnopp stick zone with the Stribeck curve while sliding.
    Stribeck,
}

const ON_OFF: &[&str] = &["on", "off"];

/// A parameter value as seen from outside (ROS parameter, `--set`, metadata).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    F64(f64),
    I64(i64),
    Str(String),
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamValue::F64(v) => write!(f, "{v}"),
            ParamValue::I64(v) => write!(f, "{v}"),
            ParamValue::Str(v) => write!(f, "{v}"),
        }
    }
}

/// The kind and allowed range of a parameter.
#[derive(Debug, Clone, Copy)]
pub enum ParamKind {
    Float { min: f64, max: f64 },
    Int { min: i64, max: i64 },
    Choice(&'static [&'static str]),
}

impl std::fmt::Display for ParamKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamKind::Float { min, max } => write!(f, "[{min:e}, {max:e}]"),
            ParamKind::Int { min, max } => write!(f, "[{min}, {max}] (integer)"),
            ParamKind::Choice(c) => write!(f, "one of {}", c.join(", ")),
        }
    }
}

/// One entry of the registry.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    pub name: &'static str,
    pub unit: &'static str,
    pub kind: ParamKind,
    pub description: &'static str,
    /// Can change while the simulation runs (takes effect at the next tick).
    pub runtime: bool,
}

/// All valve model parameters, SI units. Field meanings and ranges: [`param_specs`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValveParams {
    pub preset: String,
    pub flow_model: FlowModel,
    pub thermo_process: ThermoProcess,
    pub friction_model: FrictionModel,
    pub gas_dynamic_forces: bool,
    pub chambers: i64,
    pub rate_hz: f64,
    pub substeps: i64,
    pub supply_pressure: f64,
    pub exhaust_pressure: f64,
    pub supply_temperature: f64,
    pub ambient_temperature: f64,
    pub volume_a: f64,
    pub volume_b: f64,
    pub dead_volume_a: f64,
    pub dead_volume_b: f64,
    pub polytropic_exponent: f64,
    pub k_em: f64,
    pub t_em: f64,
    pub spool_mass: f64,
    pub spring_stiffness: f64,
    pub viscous_friction: f64,
    pub coulomb_friction: f64,
    pub static_friction: f64,
    pub stribeck_velocity: f64,
    pub stick_velocity: f64,
    pub x_max: f64,
    pub overlap: f64,
    pub leak_opening: f64,
    pub seal_length: f64,
    pub port_width: f64,
    pub mu: f64,
    pub mu1_closed: f64,
    pub mu1_open: f64,
    pub mu2: f64,
    pub channel_loss: f64,
    pub channel_area: f64,
    pub sonic_conductance: f64,
    pub critical_ratio: f64,
    pub iso_exponent: f64,
    pub laminar_ratio: f64,
    pub jet_angle_deg: f64,
    pub momentum_coefficient: f64,
    pub jet_length: f64,
}

const fn float(
    name: &'static str,
    unit: &'static str,
    min: f64,
    max: f64,
    runtime: bool,
    description: &'static str,
) -> ParamSpec {
    ParamSpec {
        name,
        unit,
        kind: ParamKind::Float { min, max },
        description,
        runtime,
    }
}

const fn choice(
    name: &'static str,
    c: &'static [&'static str],
    runtime: bool,
    description: &'static str,
) -> ParamSpec {
    ParamSpec {
        name,
        unit: "",
        kind: ParamKind::Choice(c),
        description,
        runtime,
    }
}

const fn int(name: &'static str, min: i64, max: i64, description: &'static str) -> ParamSpec {
    ParamSpec {
        name,
        unit: "",
        kind: ParamKind::Int { min, max },
        description,
        runtime: false,
    }
}

const SPECS: &[ParamSpec] = &[
    choice("flow_model", FlowModel::VARIANTS, false, "flow model of every metering edge: simple eq. (3)-(5), series eq. (6)-(7), iso6358 (ISO 6358-1:2013)"),
    choice("thermo_process", ThermoProcess::VARIANTS, false, "thermodynamic process of the chamber gas"),
    choice("friction_model", FrictionModel::VARIANTS, false, "dry friction of the spool"),
    choice("gas_dynamic_forces", ON_OFF, false, "gas-dynamic (flow) forces on the spool, eq. (9)-(13)"),
    int("chambers", 1, 2, "working chambers: 1 (port A, B plugged) or 2 (A and B)"),
    float("rate_hz", "Hz", 1.0, 100_000.0, false, "output tick rate"),
    int("substeps", 1, 10_000, "RK4 steps per output tick"),
    float("supply_pressure", "Pa", 1.0e4, 1.2e6, true, "supply pressure (port 1), absolute"),
    float("exhaust_pressure", "Pa", 1.0e4, 1.2e6, true, "exhaust pressure (ports 3, 5), absolute, <= supply"),
    float("supply_temperature", "K", 200.0, 400.0, true, "temperature of the supply air"),
    float("ambient_temperature", "K", 200.0, 400.0, true, "ambient temperature: isothermal chamber temperature, initial temperature, exhaust air"),
    float("volume_a", "m^3", 1.0e-8, 1.0, true, "working volume of chamber A"),
    float("volume_b", "m^3", 1.0e-8, 1.0, true, "working volume of chamber B (2 chambers)"),
    float("dead_volume_a", "m^3", 0.0, 1.0, true, "dead volume of chamber A (port, tubing)"),
    float("dead_volume_b", "m^3", 0.0, 1.0, true, "dead volume of chamber B (port, tubing)"),
    float("polytropic_exponent", "", 1.0, KAPPA, false, "exponent n of the polytropic process"),
    float("k_em", "N/V", 1.0e-6, 1.0e6, false, "transfer coefficient of the electromagnetic part, eq. (1): force per volt from 5 V"),
    float("t_em", "s", 0.0, 1.0, false, "time constant of the electromagnetic part, eq. (1); 0 = no lag"),
    float("spool_mass", "kg", 1.0e-5, 100.0, false, "(effective) moving mass of the spool m_v, eq. (8)"),
    float("spring_stiffness", "N/m", 1.0e-3, 1.0e9, false, "(effective) restoring stiffness k_sp, eq. (14)"),
    float("viscous_friction", "N s/m", 0.0, 1.0e6, false, "viscous friction coefficient f_fr, eq. (14)"),
    float("coulomb_friction", "N", 0.0, 1.0e3, false, "Coulomb (sliding) dry friction force"),
    float("static_friction", "N", 0.0, 1.0e3, false, "static (breakaway) friction force, >= coulomb_friction"),
    float("stribeck_velocity", "m/s", 1.0e-7, 10.0, false, "Stribeck velocity of the stribeck friction model"),
    float("stick_velocity", "m/s", 0.0, 1.0, false, "Karnopp stick-zone half width"),
    float("x_max", "m", 1.0e-5, 0.05, false, "spool travel from the centre to the end stop"),
    float("overlap", "m", 0.0, 0.05, false, "overlap of every metering edge at the centre (< x_max)"),
    float("leak_opening", "m", 0.0, 1.0e-3, false, "equivalent opening of the sealing clearance at an edge (mid-position leakage)"),
    float("seal_length", "m", 1.0e-6, 0.05, false, "sealing length over which the leakage opening halves"),
    float("port_width", "m", 1.0e-5, 1.0, false, "width b of every metering edge (port circumference)"),
    float("mu", "", 0.05, 1.0, false, "flow coefficient mu of the simple model, eq. (5)"),
    float("mu1_closed", "", 0.05, 1.0, false, "series model: flow coefficient mu1 of the metering edge near closed"),
    float("mu1_open", "", 0.05, 1.0, false, "series model: flow coefficient mu1 of the metering edge fully open"),
    float("mu2", "", 0.05, 1.0, false, "series model: flow coefficient mu2 of the fully open throttle 2"),
    float("channel_loss", "", 0.0, 100.0, false, "series model: local resistance coefficient xi of the channel, eq. (6)"),
    float("channel_area", "m^2", 1.0e-9, 1.0e-2, false, "series model: channel cross-section A_ch, eq. (6)"),
    float("sonic_conductance", "m^3/(s Pa)", 1.0e-12, 1.0e-5, false, "iso6358: sonic conductance C at full opening (ANR)"),
    float("critical_ratio", "", 0.05, 0.95, false, "iso6358: critical pressure ratio b"),
    float("iso_exponent", "", 0.1, 1.0, false, "iso6358: subsonic index m"),
    float("laminar_ratio", "", 0.9, 0.99999, false, "pressure ratio above which flow is laminar (linear), all models"),
    float("jet_angle_deg", "deg", 0.0, 90.0, false, "jet angle theta of eq. (9) (Kirchhoff: 69)"),
    float("momentum_coefficient", "", 0.0, 2.0, false, "coefficient n_c of eq. (10)"),
    float("jet_length", "m", 0.0, 1.0, false, "distance L between edge and aperture centre, eq. (13)"),
];

/// The registry of every parameter settable by name.
pub fn param_specs() -> &'static [ParamSpec] {
    SPECS
}

/// Looks up a spec by name.
pub fn param_spec(name: &str) -> Result<&'static ParamSpec, ConfigError> {
    SPECS
        .iter()
        .find(|s| s.name == name)
        .ok_or_else(|| ConfigError::Unknown(name.to_string()))
}

pub use super::presets::PRESETS;

fn on_off(b: bool) -> &'static str {
    if b {
        "on"
    } else {
        "off"
    }
}

impl ValveParams {
    /// A preset by name (see [`super::presets`]).
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        super::presets::preset(name)
    }

    /// The float field of that name.
    fn float_slot(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "rate_hz" => &mut self.rate_hz,
            "supply_pressure" => &mut self.supply_pressure,
            "exhaust_pressure" => &mut self.exhaust_pressure,
            "supply_temperature" => &mut self.supply_temperature,
            "ambient_temperature" => &mut self.ambient_temperature,
            "volume_a" => &mut self.volume_a,
            "volume_b" => &mut self.volume_b,
            "dead_volume_a" => &mut self.dead_volume_a,
            "dead_volume_b" => &mut self.dead_volume_b,
            "polytropic_exponent" => &mut self.polytropic_exponent,
            "k_em" => &mut self.k_em,
            "t_em" => &mut self.t_em,
            "spool_mass" => &mut self.spool_mass,
            "spring_stiffness" => &mut self.spring_stiffness,
            "viscous_friction" => &mut self.viscous_friction,
            "coulomb_friction" => &mut self.coulomb_friction,
            "static_friction" => &mut self.static_friction,
            "stribeck_velocity" => &mut self.stribeck_velocity,
            "stick_velocity" => &mut self.stick_velocity,
            "x_max" => &mut self.x_max,
            "overlap" => &mut self.overlap,
            "leak_opening" => &mut self.leak_opening,
            "seal_length" => &mut self.seal_length,
            "port_width" => &mut self.port_width,
            "mu" => &mut self.mu,
            "mu1_closed" => &mut self.mu1_closed,
            "mu1_open" => &mut self.mu1_open,
            "mu2" => &mut self.mu2,
            "channel_loss" => &mut self.channel_loss,
            "channel_area" => &mut self.channel_area,
            "sonic_conductance" => &mut self.sonic_conductance,
            "critical_ratio" => &mut self.critical_ratio,
            "iso_exponent" => &mut self.iso_exponent,
            "laminar_ratio" => &mut self.laminar_ratio,
            "jet_angle_deg" => &mut self.jet_angle_deg,
            "momentum_coefficient" => &mut self.momentum_coefficient,
            "jet_length" => &mut self.jet_length,
            _ => return None,
        })
    }

    /// The current value of one parameter.
    pub fn get(&self, name: &str) -> Result<ParamValue, ConfigError> {
        let spec = param_spec(name)?;
        Ok(match (spec.kind, name) {
            (ParamKind::Choice(_), _) => ParamValue::Str(
                match name {
                    "flow_model" => self.flow_model.into(),
                    "thermo_process" => self.thermo_process.into(),
                    "friction_model" => self.friction_model.into(),
                    _ => on_off(self.gas_dynamic_forces),
                }
                .to_string(),
            ),
            (ParamKind::Int { .. }, "chambers") => ParamValue::I64(self.chambers),
            (ParamKind::Int { .. }, _) => ParamValue::I64(self.substeps),
            (ParamKind::Float { .. }, _) => {
                let mut copy = self.clone();
                ParamValue::F64(*copy.float_slot(name).expect("every float spec has a slot"))
            }
        })
    }

    /// Every parameter of [`param_specs`] with its current value, in registry order.
    pub fn values(&self) -> Vec<(&'static str, ParamValue)> {
        SPECS
            .iter()
            .map(|s| (s.name, self.get(s.name).expect("every spec has a value")))
            .collect()
    }

    /// Set one parameter, validated against its spec and the cross-field rules; on error
    /// nothing changes.
    pub fn set(&mut self, name: &str, value: &ParamValue) -> Result<(), ConfigError> {
        let spec = param_spec(name)?;
        let out_of_range = || ConfigError::OutOfRange {
            name: name.to_string(),
            value: value.to_string(),
            allowed: spec.kind.to_string(),
        };
        let mut next = self.clone();
        match (spec.kind, value) {
            (ParamKind::Choice(c), ParamValue::Str(s)) if c.contains(&s.as_str()) => match name {
                "flow_model" => next.flow_model = s.parse().map_err(|_| out_of_range())?,
                "thermo_process" => next.thermo_process = s.parse().map_err(|_| out_of_range())?,
                "friction_model" => next.friction_model = s.parse().map_err(|_| out_of_range())?,
                _ => next.gas_dynamic_forces = s == "on",
            },
            (ParamKind::Int { min, max }, ParamValue::I64(v)) if (min..=max).contains(v) => {
                if name == "chambers" {
                    next.chambers = *v
                } else {
                    next.substeps = *v
                }
            }
            (ParamKind::Float { min, max }, ParamValue::F64(v))
                if v.is_finite() && (min..=max).contains(v) =>
            {
                *next.float_slot(name).ok_or_else(out_of_range)? = *v;
            }
            _ => return Err(out_of_range()),
        }
        next.validate()?;
        *self = next;
        Ok(())
    }

    /// Parses `value` according to the kind of parameter `name` (as given to `--set
    /// name=value` or a ROS parameter string) and sets it.
    pub fn set_str(&mut self, name: &str, value: &str) -> Result<(), ConfigError> {
        let spec = param_spec(name)?;
        let v = value.trim();
        let parse_err = |expected: &str| ConfigError::Parse {
            name: name.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        };
        let parsed = match spec.kind {
            ParamKind::Float { .. } => {
                ParamValue::F64(v.parse::<f64>().map_err(|_| parse_err("a number"))?)
            }
            ParamKind::Int { .. } => {
                ParamValue::I64(v.parse::<i64>().map_err(|_| parse_err("an integer"))?)
            }
            ParamKind::Choice(_) => ParamValue::Str(v.to_string()),
        };
        self.set(name, &parsed)
    }

    /// Parses and applies `name=value`.
    pub fn set_assignment(&mut self, assignment: &str) -> Result<(), ConfigError> {
        let (name, value) = assignment
            .split_once('=')
            .ok_or_else(|| ConfigError::Parse {
                name: assignment.to_string(),
                value: String::new(),
                expected: "name=value".to_string(),
            })?;
        self.set_str(name.trim(), value)
    }

    /// Range of every field and the cross-field rules.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, value) in self.values() {
            let spec = param_spec(name)?;
            let ok = match (&spec.kind, &value) {
                (ParamKind::Float { min, max }, ParamValue::F64(v)) => {
                    v.is_finite() && (*min..=*max).contains(v)
                }
                (ParamKind::Int { min, max }, ParamValue::I64(v)) => (*min..=*max).contains(v),
                (ParamKind::Choice(c), ParamValue::Str(s)) => c.contains(&s.as_str()),
                _ => false,
            };
            if !ok {
                return Err(ConfigError::OutOfRange {
                    name: name.to_string(),
                    value: value.to_string(),
                    allowed: spec.kind.to_string(),
                });
            }
        }
        let rule = |ok: bool, name: &str, value: f64, allowed: String| {
            if ok {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange {
                    name: name.to_string(),
                    value: value.to_string(),
                    allowed,
                })
            }
        };
        rule(
            self.exhaust_pressure <= self.supply_pressure,
            "exhaust_pressure",
            self.exhaust_pressure,
            format!("<= supply_pressure ({})", self.supply_pressure),
        )?;
        rule(
            self.overlap < self.x_max,
            "overlap",
            self.overlap,
            format!("< x_max ({})", self.x_max),
        )?;
        rule(
            self.static_friction >= self.coulomb_friction,
            "static_friction",
            self.static_friction,
            format!(">= coulomb_friction ({})", self.coulomb_friction),
        )?;
        rule(
            self.laminar_ratio > self.critical_ratio.max(0.5),
            "laminar_ratio",
            self.laminar_ratio,
            format!(
                "> critical_ratio and > 0.5 ({})",
                self.critical_ratio.max(0.5)
            ),
        )?;
        Ok(())
    }

    /// Integrator step, s.
    pub fn step_size(&self) -> f64 {
        1.0 / (self.rate_hz * self.substeps as f64)
    }

    /// Total volume of chamber A / B, m^3.
    pub fn chamber_volume(&self, b: bool) -> f64 {
        if b {
            self.volume_b + self.dead_volume_b
        } else {
            self.volume_a + self.dead_volume_a
        }
    }
}
