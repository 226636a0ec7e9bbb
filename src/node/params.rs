//! The node's ROS parameters: one per model parameter ([`crate::model::param_specs`]) plus the
//! node's own settings (preset, clock mode, watchdog, recording), declared once in a table like
//! the model's. Typed and validated here, once: a value is either applied completely or rejected
//! with a [`ParamError`] naming the parameter, the value and what is allowed, and nothing changes.

use ros2_client::{parameters::ParameterType, ros2::LogLevel, ParameterValue};
use strum::{Display, EnumString, IntoStaticStr, VariantNames};
use thiserror::Error;

use crate::model::{
    param_spec, param_specs, ConfigError, ParamKind, ParamSpec, ParamValue, Valve, ValveParams,
    DEFAULT_PRESET, PRESETS,
};

use super::ros_args::{Origin, ParamAssignment};

/// How the node's time advances.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, Display,
)]
#[strum(serialize_all = "snake_case")]
pub enum ClockMode {
    /// Real-time loop on the system clock; stamps are system time.
    #[default]
    Wall,
    /// The node is the time source: publishes `/clock`, runs at `real_time_factor`.
    Sim,
    /// Advances only when a client calls `~/step`; deterministic.
    Lockstep,
}

/// Largest `cpu_dma_latency_us`: one second (the kernel's own default is 2000 s, "no limit").
pub const MAX_CPU_DMA_LATENCY_US: i64 = 1_000_000;

/// Settings of the node shell (not of the valve model). Defaults: the `NODE_PARAMS` table.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeSettings {
    pub preset: String,
    pub clock_mode: ClockMode,
    /// `sim` mode: simulated seconds per wall second; 0 = as fast as possible.
    pub real_time_factor: f64,
    /// Watchdog: seconds (simulated) without a command before the fail-safe setpoint; 0 = off.
    pub command_timeout: f64,
    /// Watchdog fail-safe setpoint, V.
    pub failsafe_voltage: f64,
    /// Record the run to MCAP.
    pub record: bool,
    /// Directory for recordings (relative to the working directory).
    pub record_dir: String,
    /// PM QoS CPU wake-up latency the timed loop requests while it runs, µs; `None` = leave
    /// the system's setting alone (parameter value -1). See [`super::rt`].
    pub cpu_dma_latency_us: Option<u32>,
    /// rcl's `use_sim_time`. This node is a time source itself and never follows another
    /// node's `/clock`; see [`Config::startup_log`].
    pub use_sim_time: bool,
}

/// A configuration and the changes that made it, as applied ([`Config::with_all`]).
pub type Applied = (Config, Vec<(String, ParameterValue)>);

/// The whole configuration: valve model parameters and node settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub valve: ValveParams,
    pub node: NodeSettings,
}

/// A rejected parameter value or assignment.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    #[error("unknown parameter `{0}`")]
    Unknown(String),
    #[error(
        "parameter `{0}` is read-only while running; set it at start-up \
         (-p {0}:=VALUE or --params-file)"
    )]
    ReadOnly(String),
    #[error("parameter `{name}`: {} is not a number", show(.value))]
    NotANumber { name: String, value: ParameterValue },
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
    #[error("parameter `preset` ({origin}): {} is not a string", show(.value))]
    PresetNotString {
        origin: Origin,
        value: ParameterValue,
    },
    #[error("parameter `preset`: {0}")]
    Preset(#[source] ConfigError),
    /// The model's own validation (its range, cross-field rules, stability).
    #[error(transparent)]
    Model(#[from] ConfigError),
    /// A start-up assignment, with where it came from.
    #[error("{source} ({origin})")]
    At {
        origin: Origin,
        #[source]
        source: Box<ParamError>,
    },
}

/// What a parameter is, for `describe_parameters`.
#[derive(Debug, Clone, PartialEq)]
pub struct Descriptor {
    pub name: String,
    pub ptype: ParameterType,
    /// Unit, meaning, range and whether it can change at run time.
    pub description: String,
    pub additional_constraints: String,
    pub read_only: bool,
    pub float_range: Option<(f64, f64)>,
    pub int_range: Option<(i64, i64)>,
}

/// A field of [`NodeSettings`] and its default.
#[derive(Clone, Copy)]
struct Field<T> {
    default: T,
    get: fn(&NodeSettings) -> T,
    set: fn(&mut NodeSettings, T),
}

/// The type, allowed values, default and field of one node parameter.
#[derive(Clone, Copy)]
enum Kind {
    Double {
        min: f64,
        max: f64,
        field: Field<f64>,
    },
    Integer {
        min: i64,
        max: i64,
        field: Field<i64>,
    },
    Bool(Field<bool>),
    /// A non-empty string, one of `choices` unless that is empty; `set` refuses (false) what
    /// it cannot take.
    Text {
        choices: &'static [&'static str],
        default: &'static str,
        get: fn(&NodeSettings) -> String,
        set: fn(&mut NodeSettings, &str) -> bool,
    },
}

/// One of the node's own parameters.
struct NodeParam {
    name: &'static str,
    kind: Kind,
    /// Can change while running (applied at the next tick).
    runtime: bool,
    description: &'static str,
}

/// The node's own parameters (names not in the model's registry).
#[rustfmt::skip]
const NODE_PARAMS: &[NodeParam] = &[
    NodeParam { name: "preset", runtime: false,
        kind: Kind::Text { choices: PRESETS, default: DEFAULT_PRESET, get: |s| s.preset.clone(), set: |s, v| { s.preset = v.to_string(); true } },
        description: "valve preset the model parameters start from" },
    NodeParam { name: "clock_mode", runtime: false,
        kind: Kind::Text { choices: ClockMode::VARIANTS, default: "wall", get: |s| s.clock_mode.to_string(), set: |s, v| v.parse().map(|m| s.clock_mode = m).is_ok() },
        description: "wall: real-time loop on the system clock; sim: the node publishes /clock and runs at real_time_factor; lockstep: advances only through the ~/step service" },
    NodeParam { name: "real_time_factor", runtime: true,
        kind: Kind::Double { min: 0.0, max: 1000.0, field: Field { default: 1.0, get: |s| s.real_time_factor, set: |s, x| s.real_time_factor = x } },
        description: "sim mode: simulated seconds per wall-clock second (0 = as fast as possible), 1" },
    NodeParam { name: "command_timeout", runtime: true,
        kind: Kind::Double { min: 0.0, max: 3600.0, field: Field { default: 0.0, get: |s| s.command_timeout, set: |s, x| s.command_timeout = x } },
        description: "watchdog: after this long without a command (simulated time) the setpoint goes to failsafe_voltage (0 disables), s" },
    NodeParam { name: "failsafe_voltage", runtime: true,
        kind: Kind::Double { min: 0.0, max: 10.0, field: Field { default: 5.0, get: |s| s.failsafe_voltage, set: |s, x| s.failsafe_voltage = x } },
        description: "watchdog fail-safe setpoint (5 V = closed centre), V" },
    NodeParam { name: "record", runtime: false,
        kind: Kind::Bool(Field { default: true, get: |s| s.record, set: |s, b| s.record = b }),
        description: "record the run to MCAP" },
    NodeParam { name: "record_dir", runtime: false,
        kind: Kind::Text { choices: &[], default: "recordings", get: |s| s.record_dir.clone(), set: |s, v| { s.record_dir = v.to_string(); true } },
        description: "directory of the MCAP recordings" },
    NodeParam { name: "cpu_dma_latency_us", runtime: false,
        kind: Kind::Integer { min: -1, max: MAX_CPU_DMA_LATENCY_US, field: Field { default: -1, get: |s| s.cpu_dma_latency_us.map_or(-1, i64::from), set: |s, i| s.cpu_dma_latency_us = u32::try_from(i).ok() } },
        description: "wall and sim modes: -1 (default) leaves the system's CPU power management alone (the loop wakes early and spins a learned margin before each deadline); 0 or more asks the kernel (PM QoS, /dev/cpu_dma_latency) while the loop runs to wake CPUs from idle within this many microseconds: 0 keeps idle CPUs polling instead of sleeping (lowest tick jitter, less CPU for the node, but idle CPUs burn power while it runs). Opt-in needs root; without it the node warns and runs on as with -1, us" },
    NodeParam { name: "use_sim_time", runtime: false,
        kind: Kind::Bool(Field { default: false, get: |s| s.use_sim_time, set: |s, b| s.use_sim_time = b }),
        description: "every ROS 2 node's parameter (launch files set it on all nodes): take time from /clock. This node is a time source itself and never follows another node's /clock: in sim and lockstep modes it publishes /clock and stamps in that simulated time whatever this says; in wall mode it keeps the system clock (said at INFO at start-up when this is true)" },
];

fn node_param(name: &str) -> Option<&'static NodeParam> {
    NODE_PARAMS.iter().find(|p| p.name == name)
}

impl Kind {
    fn ptype(&self) -> ParameterType {
        match self {
            Kind::Double { .. } => ParameterType::Double,
            Kind::Integer { .. } => ParameterType::Integer,
            Kind::Bool(_) => ParameterType::Bool,
            Kind::Text { .. } => ParameterType::String,
        }
    }

    fn get(&self, s: &NodeSettings) -> ParameterValue {
        match self {
            Kind::Double { field, .. } => ParameterValue::Double((field.get)(s)),
            Kind::Integer { field, .. } => ParameterValue::Integer((field.get)(s)),
            Kind::Bool(field) => ParameterValue::Boolean((field.get)(s)),
            Kind::Text { get, .. } => ParameterValue::String(get(s)),
        }
    }

    fn set_default(&self, s: &mut NodeSettings) {
        match *self {
            Kind::Double { field, .. } => (field.set)(s, field.default),
            Kind::Integer { field, .. } => (field.set)(s, field.default),
            Kind::Bool(field) => (field.set)(s, field.default),
            Kind::Text { default, set, .. } => {
                set(s, default);
            }
        }
    }

    /// Validates `v` and stores it; on error `s` is unchanged.
    fn set(&self, name: &str, s: &mut NodeSettings, v: &ParameterValue) -> Result<(), ParamError> {
        let wrong_type = || ParamError::WrongType {
            name: name.to_string(),
            value: v.clone(),
            expected: type_name(self.ptype()),
        };
        match (*self, v) {
            (Kind::Double { min, max, field }, v) => {
                let x = as_f64(name, v)?;
                check_range(name, x, min, max)?;
                (field.set)(s, x);
            }
            (Kind::Integer { min, max, field }, ParameterValue::Integer(i)) => {
                check_range(name, *i as f64, min as f64, max as f64)?;
                (field.set)(s, *i);
            }
            (Kind::Bool(field), ParameterValue::Boolean(b)) => (field.set)(s, *b),
            (Kind::Text { choices, set, .. }, ParameterValue::String(t)) => {
                let allowed = if choices.is_empty() {
                    !t.is_empty()
                } else {
                    choices.contains(&t.as_str())
                };
                if !(allowed && set(s, t)) {
                    return Err(if choices.is_empty() {
                        wrong_type()
                    } else {
                        ParamError::NotAChoice {
                            name: name.to_string(),
                            value: t.clone(),
                            choices,
                        }
                    });
                }
            }
            _ => return Err(wrong_type()),
        }
        Ok(())
    }
}

impl NodeParam {
    fn descriptor(&self) -> Descriptor {
        let mut description = self.description.to_string();
        let (mut float_range, mut int_range) = (None, None);
        match self.kind {
            Kind::Double { min, max, .. } => float_range = Some((min, max)),
            Kind::Integer { min, max, .. } => int_range = Some((min, max)),
            Kind::Text { choices, .. } if !choices.is_empty() => {
                description.push_str(&format!("; one of: {}", choices.join(", ")))
            }
            Kind::Bool(_) | Kind::Text { .. } => {}
        }
        Descriptor {
            name: self.name.to_string(),
            ptype: self.kind.ptype(),
            description: with_mutability(description, self.runtime),
            additional_constraints: String::new(),
            read_only: !self.runtime,
            float_range,
            int_range,
        }
    }
}

impl NodeSettings {
    /// The defaults of [`NODE_PARAMS`].
    fn defaults() -> Self {
        let mut s = NodeSettings::default();
        for p in NODE_PARAMS {
            p.kind.set_default(&mut s);
        }
        s
    }
}

fn type_name(t: ParameterType) -> &'static str {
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
fn show(v: &ParameterValue) -> String {
    match v {
        ParameterValue::String(s) => format!("string `{s}`"),
        v => format!("{} {}", type_name(v.to_parameter_type()), show_value(v)),
    }
}

/// A ROS parameter value as the model's: integers, doubles and strings keep their type, a bool
/// becomes the string `true`/`false`; arrays and unset values have no model counterpart.
pub(crate) fn to_model_value(v: &ParameterValue) -> Option<ParamValue> {
    Some(match v {
        ParameterValue::Integer(i) => ParamValue::I64(*i),
        ParameterValue::Double(x) => ParamValue::F64(*x),
        ParameterValue::String(s) => ParamValue::Str(s.clone()),
        ParameterValue::Boolean(b) => ParamValue::Str(b.to_string()),
        _ => return None,
    })
}

/// The inverse of [`to_model_value`] (for the model's values, which are never bools).
fn to_ros_value(v: ParamValue) -> ParameterValue {
    match v {
        ParamValue::F64(x) => ParameterValue::Double(x),
        ParamValue::I64(i) => ParameterValue::Integer(i),
        ParamValue::Str(s) => ParameterValue::String(s),
    }
}

/// Doubles accept integers (`ros2 param set ... 600000` sends an integer).
fn as_f64(name: &str, v: &ParameterValue) -> Result<f64, ParamError> {
    match to_model_value(v) {
        Some(ParamValue::F64(x)) => Ok(x),
        Some(ParamValue::I64(i)) => Ok(i as f64),
        _ => Err(ParamError::NotANumber {
            name: name.to_string(),
            value: v.clone(),
        }),
    }
}

fn check_range(name: &str, x: f64, min: f64, max: f64) -> Result<(), ParamError> {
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

/// `v` as a value of model parameter `spec` (doubles accept integers).
fn model_value(spec: &ParamSpec, v: &ParameterValue) -> Result<ParamValue, ParamError> {
    let expected = match spec.kind {
        ParamKind::Float { .. } => return as_f64(spec.name, v).map(ParamValue::F64),
        ParamKind::Int { .. } => ParameterType::Integer,
        ParamKind::Choice(_) => ParameterType::String,
    };
    to_model_value(v)
        .filter(|_| v.to_parameter_type() == expected)
        .ok_or_else(|| ParamError::DoesNotFit {
            name: spec.name.to_string(),
            value: v.clone(),
            allowed: spec.kind.to_string(),
        })
}

fn model_descriptor(spec: &ParamSpec) -> Descriptor {
    let unit = if spec.unit.is_empty() {
        String::new()
    } else {
        format!(", {}", spec.unit)
    };
    let (ptype, float_range, int_range, range_text) = match spec.kind {
        ParamKind::Float { min, max } => (
            ParameterType::Double,
            Some((min, max)),
            None,
            format!("range [{min}, {max}]"),
        ),
        ParamKind::Int { min, max } => (
            ParameterType::Integer,
            None,
            Some((min, max)),
            format!("range [{min}, {max}]"),
        ),
        ParamKind::Choice(c) => (
            ParameterType::String,
            None,
            None,
            format!("one of: {}", c.join(", ")),
        ),
    };
    Descriptor {
        name: spec.name.to_string(),
        ptype,
        description: with_mutability(
            format!("{}{unit}; {range_text}", spec.description),
            spec.runtime,
        ),
        additional_constraints: String::new(),
        read_only: !spec.runtime,
        float_range,
        int_range,
    }
}

impl Config {
    /// The start-up configuration: the preset named by the last `preset` assignment (default
    /// [`DEFAULT_PRESET`]), then every other assignment in order. Names this node does not have
    /// are errors, except from wildcard params-file sections (shared by many nodes), which are
    /// returned as skipped.
    pub fn from_assignments(
        assignments: &[ParamAssignment],
    ) -> Result<(Self, Vec<ParamAssignment>), ParamError> {
        let preset = match assignments.iter().rev().find(|a| a.name == "preset") {
            None => DEFAULT_PRESET.to_string(),
            Some(ParamAssignment {
                value: ParameterValue::String(p),
                ..
            }) => p.clone(),
            Some(a) => {
                return Err(ParamError::PresetNotString {
                    origin: a.origin.clone(),
                    value: a.value.clone(),
                })
            }
        };
        let mut config = Config {
            valve: ValveParams::preset(&preset).map_err(ParamError::Preset)?,
            node: NodeSettings {
                preset,
                ..NodeSettings::defaults()
            },
        };
        let mut skipped = Vec::new();
        for a in assignments.iter().filter(|a| a.name != "preset") {
            if !Self::has(&a.name) && matches!(a.origin, Origin::WildcardFile(_)) {
                skipped.push(a.clone());
                continue;
            }
            config = config
                .with(&a.name, &a.value, true)
                .map_err(|e| ParamError::At {
                    origin: a.origin.clone(),
                    source: Box::new(e),
                })?;
        }
        config.check_integrable()?;
        Ok((config, skipped))
    }

    /// Every parameter name, sorted.
    pub fn names() -> Vec<String> {
        let mut names: Vec<String> = param_specs()
            .iter()
            .map(|s| s.name)
            .chain(NODE_PARAMS.iter().map(|p| p.name))
            .map(str::to_string)
            .collect();
        names.sort();
        names
    }

    pub fn has(name: &str) -> bool {
        node_param(name).is_some() || param_spec(name).is_ok()
    }

    pub fn get(&self, name: &str) -> Option<ParameterValue> {
        match node_param(name) {
            Some(p) => Some(p.kind.get(&self.node)),
            None => self.valve.get(name).ok().map(to_ros_value),
        }
    }

    /// Every parameter and its value, sorted by name.
    pub fn values(&self) -> Vec<(String, ParameterValue)> {
        Self::names()
            .into_iter()
            .filter_map(|n| self.get(&n).map(|v| (n, v)))
            .collect()
    }

    pub fn describe(name: &str) -> Option<Descriptor> {
        match node_param(name) {
            Some(p) => Some(p.descriptor()),
            None => param_spec(name).ok().map(model_descriptor),
        }
    }

    /// A copy with `name` set to `value`, validated; `startup` allows read-only parameters.
    pub fn with(
        &self,
        name: &str,
        value: &ParameterValue,
        startup: bool,
    ) -> Result<Self, ParamError> {
        let d = Self::describe(name).ok_or_else(|| ParamError::Unknown(name.to_string()))?;
        if d.read_only && !startup {
            return Err(ParamError::ReadOnly(name.to_string()));
        }
        let mut next = self.clone();
        match node_param(name) {
            Some(p) => p.kind.set(name, &mut next.node, value)?,
            None => {
                let v = model_value(param_spec(name)?, value)?;
                next.valve.set(name, &v)?;
            }
        }
        Ok(next)
    }

    /// A copy with every assignment applied (all or nothing), checked for integrability, and
    /// each change as applied: in the parameter's own type (an integer given for a double is
    /// that double), which is what the loop, `/parameter_events` and a recording get, so that a
    /// replay sets exactly what the node did.
    pub fn with_all(&self, changes: &[(String, ParameterValue)]) -> Result<Applied, ParamError> {
        let mut next = self.clone();
        let mut applied = Vec::with_capacity(changes.len());
        for (name, value) in changes {
            next = next.with(name, value, false)?;
            let value = next.get(name).expect("a parameter just set has a value");
            applied.push((name.clone(), value));
        }
        next.check_integrable()?;
        Ok((next, applied))
    }

    /// Start-up lines beyond the start-up message: what `use_sim_time` means here (INFO, when
    /// true) and every parameter's value (DEBUG).
    pub fn startup_log(&self) -> Vec<(LogLevel, String)> {
        let mut lines = Vec::new();
        if self.node.use_sim_time {
            let what = match self.node.clock_mode {
                ClockMode::Wall => {
                    "clock_mode wall keeps the system clock; this node does not follow /clock \
                     (clock_mode sim or lockstep makes it the /clock source)"
                }
                ClockMode::Sim | ClockMode::Lockstep => {
                    "this node is the time source: it publishes /clock and stamps in that \
                     simulated time"
                }
            };
            lines.push((LogLevel::Info, format!("use_sim_time is true: {what}")));
        }
        lines.extend(self.values().into_iter().map(|(name, value)| {
            let line = format!("parameter {name} = {}", show_value(&value));
            (LogLevel::Debug, line)
        }));
        lines
    }

    /// The model rejects parameter sets it cannot integrate stably; check before applying.
    pub fn check_integrable(&self) -> Result<(), ParamError> {
        Valve::new(self.valve.clone()).map(|_| ())?;
        Ok(())
    }
}

fn with_mutability(description: String, runtime: bool) -> String {
    if runtime {
        format!("{description}. Can change while running (applied at the next tick).")
    } else {
        format!("{description}. Read-only while running: set at start-up.")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cli(name: &str, value: ParameterValue) -> ParamAssignment {
        ParamAssignment {
            name: name.into(),
            value,
            origin: Origin::CommandLine,
        }
    }

    #[test]
    fn node_and_model_names_do_not_collide() {
        let names = Config::names();
        let mut dedup = names.clone();
        dedup.dedup();
        assert_eq!(names, dedup);
        for spec in param_specs() {
            assert!(names.contains(&spec.name.to_string()));
        }
    }

    #[test]
    fn every_parameter_round_trips_and_is_described() {
        let (c, _) = Config::from_assignments(&[]).unwrap();
        assert_eq!(c.node.preset, DEFAULT_PRESET);
        for (name, value) in c.values() {
            let d = Config::describe(&name).unwrap();
            assert_eq!(d.ptype, value.to_parameter_type(), "{name}");
            assert!(d.description.len() > 20, "{name}: {}", d.description);
            // Setting a parameter to its own value at start-up changes nothing.
            assert_eq!(c.with(&name, &value, true).unwrap(), c, "{name}");
        }
    }

    #[test]
    fn start_up_order_preset_first_then_overrides() {
        let (c, _) = Config::from_assignments(&[
            cli("supply_pressure", ParameterValue::Integer(600_000)),
            cli("preset", ParameterValue::String(DEFAULT_PRESET.into())),
            cli("clock_mode", ParameterValue::String("lockstep".into())),
        ])
        .unwrap();
        assert_eq!(c.valve.supply_pressure, 6e5);
        assert_eq!(c.node.clock_mode, ClockMode::Lockstep);
    }

    #[test]
    fn bad_values_are_rejected_with_a_reason() {
        let (c, _) = Config::from_assignments(&[]).unwrap();
        for (name, v, needle) in [
            (
                "supply_pressure",
                ParameterValue::Double(-1.0),
                "supply_pressure",
            ),
            (
                "supply_pressure",
                ParameterValue::String("x".into()),
                "not a number",
            ),
            ("failsafe_voltage", ParameterValue::Double(11.0), "[0, 10]"),
            (
                "failsafe_voltage",
                ParameterValue::Double(f64::NAN),
                "out of range",
            ),
            (
                "clock_mode",
                ParameterValue::String("fast".into()),
                "wall, sim, lockstep",
            ),
            ("record", ParameterValue::Integer(1), "record"),
            (
                "cpu_dma_latency_us",
                ParameterValue::Integer(-2),
                "allowed [-1, 1000000]",
            ),
            (
                "cpu_dma_latency_us",
                ParameterValue::Double(0.0),
                "not a valid integer",
            ),
            ("nonexistent", ParameterValue::Integer(1), "unknown"),
        ] {
            let e = c.with(name, &v, true).unwrap_err().to_string();
            assert!(e.contains(needle), "{name}: {e}");
        }
        let e = c.with("clock_mode", &ParameterValue::String("sim".into()), false);
        assert!(e.unwrap_err().to_string().contains("read-only"));
        let e = Config::from_assignments(&[cli("bogus", ParameterValue::Integer(1))]);
        assert!(e.unwrap_err().to_string().contains("bogus"));
    }

    #[test]
    fn atomic_set_is_all_or_nothing() {
        let (c, _) = Config::from_assignments(&[]).unwrap();
        let r = c.with_all(&[
            ("failsafe_voltage".into(), ParameterValue::Double(4.0)),
            ("failsafe_voltage".into(), ParameterValue::Double(40.0)),
        ]);
        assert!(r.is_err());
        let (ok, _) = c
            .with_all(&[("command_timeout".into(), ParameterValue::Double(0.5))])
            .unwrap();
        assert_eq!(ok.node.command_timeout, 0.5);
        assert_eq!(c.node.command_timeout, 0.0);
    }

    #[test]
    fn cpu_dma_latency_defaults_to_minus_one_leaving_the_system_alone_and_zero_opts_in() {
        let (c, _) = Config::from_assignments(&[]).unwrap();
        assert_eq!(c.node.cpu_dma_latency_us, None);
        let name = "cpu_dma_latency_us";
        assert_eq!(c.get(name), Some(ParameterValue::Integer(-1)));
        let on = c.with(name, &ParameterValue::Integer(0), true).unwrap();
        assert_eq!(on.node.cpu_dma_latency_us, Some(0));
        assert_eq!(on.get(name), Some(ParameterValue::Integer(0)));
        let d = Config::describe(name).unwrap();
        assert!(d.read_only && d.int_range == Some((-1, MAX_CPU_DMA_LATENCY_US)));
        assert!(c
            .with(name, &ParameterValue::Integer(10), false)
            .unwrap_err()
            .to_string()
            .contains("read-only"));
    }

    #[test]
    fn wildcard_unknowns_are_skipped() {
        let a = ParamAssignment {
            name: "another_nodes_parameter".into(),
            value: ParameterValue::Boolean(false),
            origin: Origin::WildcardFile("x.yaml".into()),
        };
        let (_, skipped) = Config::from_assignments(std::slice::from_ref(&a)).unwrap();
        assert_eq!(skipped, vec![a]);
    }

    #[test]
    fn node_defaults_are_the_documented_ones() {
        let (c, _) = Config::from_assignments(&[]).unwrap();
        assert_eq!(
            c.node,
            NodeSettings {
                preset: DEFAULT_PRESET.into(),
                clock_mode: ClockMode::Wall,
                real_time_factor: 1.0,
                command_timeout: 0.0,
                failsafe_voltage: 5.0,
                record: true,
                record_dir: "recordings".into(),
                cpu_dma_latency_us: None,
                use_sim_time: false,
            }
        );
    }

    #[test]
    fn integer_set_on_a_float_parameter_is_applied_and_reported_as_the_double() {
        // `ros2 param set /valve_sim supply_pressure 800000` sends an integer: the loop and the
        // recording get the double the node applied, or a replay refuses the integer.
        let (c, _) = Config::from_assignments(&[]).unwrap();
        let set = [("supply_pressure".into(), ParameterValue::Integer(800_000))];
        let (next, applied) = c.with_all(&set).unwrap();
        assert_eq!(next.valve.supply_pressure, 8e5);
        assert_eq!(
            applied,
            [("supply_pressure".into(), ParameterValue::Double(8e5))]
        );
        let set = [("failsafe_voltage".into(), ParameterValue::Integer(4))];
        let applied = c.with_all(&set).unwrap().1;
        assert_eq!(
            applied,
            [("failsafe_voltage".into(), ParameterValue::Double(4.0))]
        );
    }

    #[test]
    fn use_sim_time_is_accepted_and_says_what_it_does_here() {
        let on = |mode: &str| {
            Config::from_assignments(&[
                cli("use_sim_time", ParameterValue::Boolean(true)),
                cli("clock_mode", ParameterValue::String(mode.into())),
            ])
            .unwrap()
            .0
        };
        let c = on("wall");
        assert!(c.node.use_sim_time);
        assert_eq!(c.get("use_sim_time"), Some(ParameterValue::Boolean(true)));
        let d = Config::describe("use_sim_time").unwrap();
        assert!(d.ptype == ParameterType::Bool && d.read_only);
        assert!(d.description.contains("/clock"), "{}", d.description);
        let info = |c: &Config| {
            c.startup_log()
                .into_iter()
                .filter(|(l, _)| *l == LogLevel::Info)
                .map(|(_, m)| m)
                .collect::<Vec<_>>()
        };
        assert!(
            info(&c)[0].contains("keeps the system clock"),
            "{:?}",
            info(&c)
        );
        assert!(info(&on("sim"))[0].contains("publishes /clock"));
        let (off, _) = Config::from_assignments(&[]).unwrap();
        assert!(info(&off).is_empty());
    }

    #[test]
    fn startup_log_has_every_parameter_at_debug() {
        let (c, _) = Config::from_assignments(&[]).unwrap();
        let debug: Vec<String> = c
            .startup_log()
            .into_iter()
            .filter(|(l, _)| *l == LogLevel::Debug)
            .map(|(_, m)| m)
            .collect();
        assert_eq!(debug.len(), Config::names().len());
        assert!(debug.contains(&"parameter failsafe_voltage = 5".to_string()));
    }

    #[test]
    fn start_up_errors_name_parameter_value_allowed_and_origin() {
        let allowed = |name| param_spec(name).unwrap().kind.to_string();
        for (name, value, text) in [
            (
                "supply_pressure",
                ParameterValue::String("lots".into()),
                "parameter `supply_pressure`: string `lots` is not a number (-p)".to_string(),
            ),
            (
                "substeps",
                ParameterValue::Double(2.5),
                format!(
                    "parameter `substeps`: double 2.5 does not fit {} (-p)",
                    allowed("substeps")
                ),
            ),
            (
                "flow_model",
                ParameterValue::Integer(3),
                format!(
                    "parameter `flow_model`: integer 3 does not fit {} (-p)",
                    allowed("flow_model")
                ),
            ),
            (
                "clock_mode",
                ParameterValue::String("fast".into()),
                "parameter `clock_mode` = `fast` is not one of wall, sim, lockstep (-p)"
                    .to_string(),
            ),
            (
                "record_dir",
                ParameterValue::String(String::new()),
                "parameter `record_dir`: string `` is not a valid string (-p)".to_string(),
            ),
            (
                "no_such_parameter",
                ParameterValue::Integer(1),
                "unknown parameter `no_such_parameter` (-p)".to_string(),
            ),
            (
                "preset",
                ParameterValue::Integer(3),
                "parameter `preset` (-p): integer 3 is not a string".to_string(),
            ),
        ] {
            let e = Config::from_assignments(&[cli(name, value)]).unwrap_err();
            assert_eq!(e.to_string(), text);
        }
        let e = Config::from_assignments(&[cli("preset", ParameterValue::String("x".into()))]);
        assert!(matches!(
            e,
            Err(ParamError::Preset(ConfigError::UnknownPreset(..)))
        ));
    }

    #[test]
    fn ros_values_convert_to_the_models_and_back() {
        for (ros, model) in [
            (ParameterValue::Double(4.5), ParamValue::F64(4.5)),
            (ParameterValue::Integer(7), ParamValue::I64(7)),
            (
                ParameterValue::String("series".into()),
                ParamValue::Str("series".into()),
            ),
        ] {
            assert_eq!(to_model_value(&ros), Some(model.clone()));
            assert_eq!(to_ros_value(model), ros);
        }
        assert_eq!(
            to_model_value(&ParameterValue::Boolean(true)),
            Some(ParamValue::Str("true".into()))
        );
        assert_eq!(to_model_value(&ParameterValue::IntegerArray(vec![1])), None);
        assert_eq!(
            show_value(&ParameterValue::IntegerArray(vec![1, 2])),
            "[1, 2]"
        );
    }
}
