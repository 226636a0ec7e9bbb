//! ROS parameter values: how they show, convert to and from the model's, and the errors
//! about a rejected value or assignment ([`ParamError`]).

use ros2_client::{parameters::ParameterType, ParameterValue};
use thiserror::Error;

use crate::model::{ActuatorError, ConfigError, ParamKind, ParamSpec, ParamValue, MAX_VALVES};

use super::super::ros_args::Origin;

/// A rejected parameter value or assignment.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    #[error("unknown parameter `{0}`")]
    Unknown(String),
    /// A name of the other mode: a terminal's on one valve, or one valve's on a terminal.
    #[error("unknown parameter `{name}`: {hint}")]
    OtherMode { name: String, hint: &'static str },
    #[error(
        "parameter `{0}` is read-only while running; set it at start-up \
         (-p {0}:=VALUE or --params-file)"
    )]
    ReadOnly(String),
    #[error("parameter `{name}`: {} is not a number", show(.value))]
    NotANumber { name: String, value: ParameterValue },
    /// A number that YAML (`ros2 param set`, a params file) read as a string: `6e5` has no
    /// dot, so YAML 1.1 does not take it for a float.
    #[error(
        "parameter `{name}`: string `{text}` is not a number: YAML reads `{text}` as a string; \
         write `{yaml}` or `{plain}`"
    )]
    NumberAsString {
        name: String,
        text: String,
        /// The value as a YAML float in exponent form (`6.0e+5`) and without an exponent.
        yaml: String,
        plain: String,
    },
    #[error("parameter `{name}`: {} is not a valid {expected}", show(.value))]
    WrongType {
        name: String,
        value: ParameterValue,
        expected: &'static str,
    },
    /// A model parameter given a value of the wrong type.
    #[error("parameter `{name}`: {} does not fit {allowed}", show(.value))]
    DoesNotFit {
        name: String,
        value: ParameterValue,
        allowed: String,
    },
    #[error("parameter `{name}` = {value} is out of range: allowed [{min}, {max}]")]
    OutOfRange {
        name: String,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("parameter `{name}` = `{value}` is not one of {}", .choices.join(", "))]
    NotAChoice {
        name: String,
        value: String,
        choices: &'static [&'static str],
    },
    #[error("parameter `{name}` ({origin}): {} is not a string", show(.value))]
    PresetNotString {
        name: String,
        origin: Origin,
        value: ParameterValue,
    },
    #[error("parameter `{name}`: {source}")]
    Preset {
        name: String,
        #[source]
        source: ConfigError,
    },
    #[error(
        "parameter `{name}` = {}: {why}; allowed: up to {MAX_VALVES} distinct names of \
         letters, digits and `_`, not starting with a digit",
        show(.value)
    )]
    BadList {
        name: String,
        value: ParameterValue,
        why: &'static str,
    },
    /// A control mode its valve or joint cannot take (`control`, `JOINT.control`).
    #[error("parameter `{name}` = `{value}`: {why}; allowed: {allowed}")]
    Control {
        name: String,
        value: String,
        why: &'static str,
        allowed: String,
    },
    /// An actuator that does not fit its valves (count, `chambers`, step).
    #[error("joint `{joint}`: {source}")]
    Actuator {
        joint: String,
        #[source]
        source: ActuatorError,
    },
    /// The model's own validation (its range, cross-field rules, stability).
    #[error(transparent)]
    Model(#[from] ConfigError),
    /// The model's validation of one valve of a terminal.
    #[error("valve `{valve}`: {source}")]
    InValve {
        valve: String,
        #[source]
        source: ConfigError,
    },
    /// A start-up assignment, with where it came from.
    #[error("{source} ({origin})")]
    At {
        origin: Origin,
        #[source]
        source: Box<ParamError>,
    },
}

pub(super) fn type_name(t: ParameterType) -> &'static str {
    match t {
        ParameterType::NotSet => "unset value",
        ParameterType::Bool => "bool",
        ParameterType::Integer => "integer",
        ParameterType::Double => "double",
        ParameterType::String => "string",
        ParameterType::ByteArray => "byte array",
        ParameterType::BoolArray => "bool array",
        ParameterType::IntegerArray => "integer array",
        ParameterType::DoubleArray => "double array",
        ParameterType::StringArray => "string array",
    }
}

/// A parameter value as a user would type it: `4.5`, `true`, `series`, `[1, 2]`.
pub fn show_value(v: &ParameterValue) -> String {
    fn list<T: std::fmt::Display>(items: &[T]) -> String {
        let items: Vec<String> = items.iter().map(T::to_string).collect();
        format!("[{}]", items.join(", "))
    }
    match v {
        ParameterValue::NotSet => "(not set)".to_string(),
        ParameterValue::Boolean(b) => b.to_string(),
        ParameterValue::Integer(i) => i.to_string(),
        ParameterValue::Double(d) => d.to_string(),
        ParameterValue::String(s) => s.clone(),
        ParameterValue::ByteArray(a) => list(a),
        ParameterValue::BooleanArray(a) => list(a),
        ParameterValue::IntegerArray(a) => list(a),
        ParameterValue::DoubleArray(a) => list(a),
        ParameterValue::StringArray(a) => list(a),
    }
}

/// A value with its type, for error messages: ``string `high` ``, `double 4.5`.
pub(super) fn show(v: &ParameterValue) -> String {
    match v {
        ParameterValue::String(s) => format!("string `{s}`"),
        v => format!("{} {}", type_name(v.to_parameter_type()), show_value(v)),
    }
}

/// A ROS parameter value as the model's: integers, doubles and strings keep their type, a bool
/// becomes the string `true`/`false`; arrays and unset values have no model counterpart.
pub fn to_model_value(v: &ParameterValue) -> Option<ParamValue> {
    Some(match v {
        ParameterValue::Integer(i) => ParamValue::I64(*i),
        ParameterValue::Double(x) => ParamValue::F64(*x),
        ParameterValue::String(s) => ParamValue::Str(s.clone()),
        ParameterValue::Boolean(b) => ParamValue::Str(b.to_string()),
        _ => return None,
    })
}

/// The inverse of [`to_model_value`] (for the model's values, which are never bools).
pub(super) fn to_ros_value(v: ParamValue) -> ParameterValue {
    match v {
        ParamValue::F64(x) => ParameterValue::Double(x),
        ParamValue::I64(i) => ParameterValue::Integer(i),
        ParamValue::Str(s) => ParameterValue::String(s),
    }
}

/// Doubles accept integers (`ros2 param set ... 600000` sends an integer). A string that reads
/// as a number is refused with how to write it so that YAML reads a float.
pub(super) fn as_f64(name: &str, v: &ParameterValue) -> Result<f64, ParamError> {
    match to_model_value(v) {
        Some(ParamValue::F64(x)) => Ok(x),
        Some(ParamValue::I64(i)) => Ok(i as f64),
        _ => Err(match v {
            ParameterValue::String(text) => match text.trim().parse::<f64>() {
                Ok(x) if x.is_finite() => ParamError::NumberAsString {
                    name: name.to_string(),
                    text: text.clone(),
                    yaml: yaml_exponent(x),
                    plain: format!("{x:?}"),
                },
                _ => ParamError::NotANumber {
                    name: name.to_string(),
                    value: v.clone(),
                },
            },
            _ => ParamError::NotANumber {
                name: name.to_string(),
                value: v.clone(),
            },
        }),
    }
}

/// `x` in the exponent form YAML 1.1 reads as a float: a dot in the mantissa and a signed
/// exponent (`6.0e+5`, `2.5e-3`).
fn yaml_exponent(x: f64) -> String {
    let text = format!("{x:e}");
    let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
    let dot = if mantissa.contains('.') { "" } else { ".0" };
    let sign = if exponent.starts_with('-') { "" } else { "+" };
    format!("{mantissa}{dot}e{sign}{exponent}")
}

pub(super) fn check_range(name: &str, x: f64, min: f64, max: f64) -> Result<(), ParamError> {
    if x.is_finite() && (min..=max).contains(&x) {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            name: name.to_string(),
            value: x,
            min,
            max,
        })
    }
}

/// `v` as a value of model parameter `spec`, named `name` (doubles accept integers).
pub(super) fn model_value(
    name: &str,
    spec: &ParamSpec,
    v: &ParameterValue,
) -> Result<ParamValue, ParamError> {
    let expected = match spec.kind {
        ParamKind::Float { .. } => return as_f64(name, v).map(ParamValue::F64),
        ParamKind::Int { .. } => ParameterType::Integer,
        ParamKind::Choice(_) => ParameterType::String,
    };
    to_model_value(v)
        .filter(|_| v.to_parameter_type() == expected)
        .ok_or_else(|| ParamError::DoesNotFit {
            name: name.to_string(),
            value: v.clone(),
            allowed: spec.kind.to_string(),
        })
}
