//! Typed, validated valve parameters and the by-name registry used by `--set`, ROS parameters
//! and the MCAP metadata. PLACEHOLDER: the model work (issue 2) owns and extends this file.

use thiserror::Error;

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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlowModel {
    Simple,
    Series,
    Iso6358,
}

impl FlowModel {
    pub const NAMES: &'static [&'static str] = &["simple", "series", "iso6358"];
    pub fn name(self) -> &'static str {
        match self {
            FlowModel::Simple => "simple",
            FlowModel::Series => "series",
            FlowModel::Iso6358 => "iso6358",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "simple" => Some(FlowModel::Simple),
            "series" => Some(FlowModel::Series),
            "iso6358" => Some(FlowModel::Iso6358),
            _ => None,
        }
    }
}

/// A parameter value as seen from outside (ROS parameter, `--set`, metadata).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    F64(f64),
    I64(i64),
    Str(String),
}

/// The kind and allowed range of a parameter.
#[derive(Debug, Clone, Copy)]
pub enum ParamKind {
    Float { min: f64, max: f64 },
    Int { min: i64, max: i64 },
    Choice(&'static [&'static str]),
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

/// All valve model parameters, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct ValveParams {
    pub preset: String,
    pub flow_model: FlowModel,
    pub rate_hz: f64,
    pub substeps: i64,
    pub supply_pressure: f64,
    pub exhaust_pressure: f64,
    pub volume_a: f64,
    pub x_max: f64,
    pub natural_frequency_hz: f64,
    pub damping: f64,
    pub orifice_width: f64,
}

const SPECS: &[ParamSpec] = &[
    ParamSpec {
        name: "flow_model",
        unit: "",
        kind: ParamKind::Choice(FlowModel::NAMES),
        description: "flow model per metering edge",
        runtime: false,
    },
    ParamSpec {
        name: "rate_hz",
        unit: "Hz",
        kind: ParamKind::Float {
            min: 1.0,
            max: 100_000.0,
        },
        description: "output tick rate",
        runtime: false,
    },
    ParamSpec {
        name: "substeps",
        unit: "",
        kind: ParamKind::Int { min: 1, max: 1000 },
        description: "integrator steps per output tick",
        runtime: false,
    },
    ParamSpec {
        name: "supply_pressure",
        unit: "Pa",
        kind: ParamKind::Float {
            min: 1.0e4,
            max: 1.2e6,
        },
        description: "supply pressure, absolute",
        runtime: true,
    },
    ParamSpec {
        name: "exhaust_pressure",
        unit: "Pa",
        kind: ParamKind::Float {
            min: 1.0e4,
            max: 1.2e6,
        },
        description: "exhaust pressure, absolute",
        runtime: true,
    },
    ParamSpec {
        name: "volume_a",
        unit: "m^3",
        kind: ParamKind::Float {
            min: 1.0e-8,
            max: 1.0,
        },
        description: "chamber A volume incl. dead volume",
        runtime: true,
    },
    ParamSpec {
        name: "x_max",
        unit: "m",
        kind: ParamKind::Float {
            min: 1.0e-5,
            max: 0.01,
        },
        description: "spool travel to the end stop",
        runtime: false,
    },
    ParamSpec {
        name: "natural_frequency_hz",
        unit: "Hz",
        kind: ParamKind::Float {
            min: 1.0,
            max: 1000.0,
        },
        description: "spool natural frequency",
        runtime: false,
    },
    ParamSpec {
        name: "damping",
        unit: "",
        kind: ParamKind::Float {
            min: 0.05,
            max: 5.0,
        },
        description: "spool damping ratio",
        runtime: false,
    },
    ParamSpec {
        name: "orifice_width",
        unit: "m",
        kind: ParamKind::Float {
            min: 1.0e-4,
            max: 0.1,
        },
        description: "metering edge width b",
        runtime: false,
    },
];

/// The registry of every parameter settable by name.
pub fn param_specs() -> &'static [ParamSpec] {
    SPECS
}

pub const PRESETS: &[&str] = &["mpye_5_1_8_hf"];

impl ValveParams {
    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        match name {
            "mpye_5_1_8_hf" => Ok(ValveParams {
                preset: name.to_string(),
                flow_model: FlowModel::Simple,
                rate_hz: 1000.0,
                substeps: 10,
                supply_pressure: 7.0e5,
                exhaust_pressure: 1.01325e5,
                volume_a: 5.0e-5,
                x_max: 1.0e-3,
                natural_frequency_hz: 100.0,
                damping: 0.7,
                orifice_width: 0.01,
            }),
            _ => Err(ConfigError::UnknownPreset(
                name.to_string(),
                PRESETS.join(", "),
            )),
        }
    }

    pub fn get(&self, name: &str) -> Result<ParamValue, ConfigError> {
        Ok(match name {
            "flow_model" => ParamValue::Str(self.flow_model.name().to_string()),
            "rate_hz" => ParamValue::F64(self.rate_hz),
            "substeps" => ParamValue::I64(self.substeps),
            "supply_pressure" => ParamValue::F64(self.supply_pressure),
            "exhaust_pressure" => ParamValue::F64(self.exhaust_pressure),
            "volume_a" => ParamValue::F64(self.volume_a),
            "x_max" => ParamValue::F64(self.x_max),
            "natural_frequency_hz" => ParamValue::F64(self.natural_frequency_hz),
            "damping" => ParamValue::F64(self.damping),
            "orifice_width" => ParamValue::F64(self.orifice_width),
            _ => return Err(ConfigError::Unknown(name.to_string())),
        })
    }

    /// Set one parameter, validated against its spec; on error nothing changes.
    pub fn set(&mut self, name: &str, value: &ParamValue) -> Result<(), ConfigError> {
        let spec = SPECS
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| ConfigError::Unknown(name.to_string()))?;
        let mut next = self.clone();
        match (spec.kind, value) {
            (ParamKind::Choice(c), ParamValue::Str(s)) if c.contains(&s.as_str()) => {
                next.flow_model = FlowModel::parse(s).expect("choice list matches parse");
            }
            (ParamKind::Int { min, max }, ParamValue::I64(v)) if (min..=max).contains(v) => {
                next.substeps = *v
            }
            (ParamKind::Float { min, max }, ParamValue::F64(v))
                if v.is_finite() && (min..=max).contains(v) =>
            {
                let f = match name {
                    "rate_hz" => &mut next.rate_hz,
                    "supply_pressure" => &mut next.supply_pressure,
                    "exhaust_pressure" => &mut next.exhaust_pressure,
                    "volume_a" => &mut next.volume_a,
                    "x_max" => &mut next.x_max,
                    "natural_frequency_hz" => &mut next.natural_frequency_hz,
                    "damping" => &mut next.damping,
                    _ => &mut next.orifice_width,
                };
                *f = *v;
            }
            (kind, v) => {
                return Err(ConfigError::OutOfRange {
                    name: name.to_string(),
                    value: format!("{v:?}"),
                    allowed: format!("{kind:?}"),
                })
            }
        }
        next.validate()?;
        *self = next;
        Ok(())
    }

    /// Cross-field validation.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.exhaust_pressure > self.supply_pressure {
            return Err(ConfigError::OutOfRange {
                name: "exhaust_pressure".into(),
                value: self.exhaust_pressure.to_string(),
                allowed: format!("<= supply_pressure ({})", self.supply_pressure),
            });
        }
        Ok(())
    }
}
