//! The node's ROS parameters: one per model parameter ([`crate::model::param_specs`]) plus the
//! node's own settings (preset, clock mode, watchdog, recording), declared once in a table like
//! the model's. Typed and validated here, once: a value is either applied completely or rejected
//! with a [`ParamError`] naming the parameter, the value and what is allowed, and nothing changes.

use ros2_client::{parameters::ParameterType, ros2::LogLevel, ParameterValue};
use strum::VariantNames;
use thiserror::Error;

use crate::model::actuator::table::{
    self as joints, ActuatorParam, DEFAULT_MUSCLE_PRESET, KINDS, MUSCLE_PRESETS,
};
use crate::model::spec::{is_name_token, resolve_joints};
use crate::model::{
    param_spec, param_specs, Actuator, ActuatorError, BankSpec, ConfigError, JointDraft, JointSpec,
    ParamKind, ParamSpec, ParamValue, SpecError, ValveParams, ValveSpec, DEFAULT_PRESET, PRESETS,
};

use super::ros_args::{Origin, ParamAssignment};
pub use super::rt::core::ClockMode;
use super::rt::core::{Settings, Update, Watchdog};

/// Largest `cpu_dma_latency_us`: one second (the kernel's own default is 2000 s, "no limit").
pub const MAX_CPU_DMA_LATENCY_US: i64 = 1_000_000;

/// Settings of the node shell that hold for the whole node (not of a valve). Defaults: the
/// `NODE_PARAMS` table.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeSettings {
    pub clock_mode: ClockMode,
    /// `sim` mode: simulated seconds per wall second; 0 = as fast as possible.
    pub real_time_factor: f64,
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
    /// Terminal mode: rate of each valve's own topics (`name/state`, ...), Hz; 0 = off. The
    /// terminal-wide `states` carries every valve at every tick.
    pub per_valve_rate_hz: f64,
}

/// The shell's settings of one valve (preset and watchdog). Defaults: the `VALVE_SHELL_PARAMS`
/// table.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ValveSettings {
    pub preset: String,
    /// Watchdog: seconds (simulated) without a command before the fail-safe setpoint; 0 = off.
    pub command_timeout: f64,
    /// Watchdog fail-safe setpoint, V.
    pub failsafe_voltage: f64,
}

/// One valve of the node: its name (empty for the single valve), settings and model.
#[derive(Debug, Clone, PartialEq)]
pub struct ValveConfig {
    pub name: String,
    pub settings: ValveSettings,
    pub params: ValveParams,
}

/// A configuration and the changes that made it, as applied ([`Config::with_all`]).
pub type Applied = (Config, Vec<(String, ParameterValue)>);

/// The whole configuration: node settings and the bank of valves.
///
/// Single-valve mode (`valves` absent or empty): one valve with an empty name, its parameters
/// unprefixed as always. Terminal mode (`valves:=[flexor, extensor]`): every valve parameter
/// is prefixed by its valve's name (`flexor.supply_pressure`, `flexor.preset`,
/// `flexor.command_timeout`); `rate_hz` and `substeps` stay unprefixed and hold for every
/// valve (one loop); unprefixed `preset`, `command_timeout` and `failsafe_voltage` are the
/// start-up defaults of every valve (read-only while running).
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub node: NodeSettings,
    /// Terminal mode: what each valve starts from; single-valve mode: unused (the valve's own).
    pub defaults: ValveSettings,
    /// At least one.
    pub valves: Vec<ValveConfig>,
    /// The joints and their actuators ([`crate::model::actuator::table`]); single-valve mode:
    /// exactly one, whose actuator may be `fixed` (then there is no joint).
    pub joints: Vec<JointSpec>,
}

/// The parameter naming the valves of a terminal.
pub const VALVES: &str = "valves";
/// The parameter naming the joints of a terminal.
pub const JOINTS: &str = "joints";
/// A single muscle's size (joint parameter, prefixed in a terminal).
const MUSCLE_PRESET: &str = joints::MUSCLE_PRESET_PARAM;
/// Model parameters that hold for the whole terminal (one loop): never prefixed.
const TERMINAL_WIDE: [&str; 2] = ["rate_hz", "substeps"];
pub use crate::model::MAX_VALVES;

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

/// A field of the settings `S` and its default.
struct Field<S, T> {
    default: T,
    get: fn(&S) -> T,
    set: fn(&mut S, T),
}

impl<S, T: Copy> Clone for Field<S, T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<S, T: Copy> Copy for Field<S, T> {}

/// The type, allowed values, default and field of one shell parameter over settings `S`.
enum Kind<S> {
    Double {
        min: f64,
        max: f64,
        field: Field<S, f64>,
    },
    Integer {
        min: i64,
        max: i64,
        field: Field<S, i64>,
    },
    Bool(Field<S, bool>),
    /// A non-empty string, one of `choices` unless that is empty; `set` refuses (false) what
    /// it cannot take.
    Text {
        choices: &'static [&'static str],
        default: &'static str,
        get: fn(&S) -> String,
        set: fn(&mut S, &str) -> bool,
    },
}

impl<S> Clone for Kind<S> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<S> Copy for Kind<S> {}

/// One of the shell's own parameters (names not in the model's registry).
struct NodeParam<S> {
    name: &'static str,
    kind: Kind<S>,
    /// Can change while running (applied at the next tick).
    runtime: bool,
    description: &'static str,
}

/// The node's own parameters, one value for the whole node.
#[rustfmt::skip]
const NODE_PARAMS: &[NodeParam<NodeSettings>] = &[
    NodeParam { name: "clock_mode", runtime: false,
        kind: Kind::Text { choices: ClockMode::VARIANTS, default: "wall", get: |s| s.clock_mode.to_string(), set: |s, v| v.parse().map(|m| s.clock_mode = m).is_ok() },
        description: "wall: real-time loop on the system clock; sim: the node publishes /clock and runs at real_time_factor; lockstep: advances only through the ~/step service" },
    NodeParam { name: "real_time_factor", runtime: true,
        kind: Kind::Double { min: 0.0, max: 1000.0, field: Field { default: 1.0, get: |s| s.real_time_factor, set: |s, x| s.real_time_factor = x } },
        description: "sim mode: simulated seconds per wall-clock second (0 = as fast as possible), 1" },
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
    NodeParam { name: "per_valve_rate_hz", runtime: false,
        kind: Kind::Double { min: 0.0, max: 100_000.0, field: Field { default: 10.0, get: |s| s.per_valve_rate_hz, set: |s, x| s.per_valve_rate_hz = x } },
        description: "terminal mode (valves set): rate of each valve's own topics (name/state, name/spool_position, name/mass_flow, name/chamber_pressure), every round(rate_hz / this) ticks; 0 = off, rate_hz or more = every tick. The terminal-wide states topic has every valve at every tick. Single-valve mode publishes every tick and ignores this, Hz" },
];

/// Each valve's shell parameters (prefixed by the valve's name in terminal mode).
#[rustfmt::skip]
const VALVE_SHELL_PARAMS: &[NodeParam<ValveSettings>] = &[
    NodeParam { name: "preset", runtime: false,
        kind: Kind::Text { choices: PRESETS, default: DEFAULT_PRESET, get: |s| s.preset.clone(), set: |s, v| { s.preset = v.to_string(); true } },
        description: "valve preset the model parameters start from" },
    NodeParam { name: "command_timeout", runtime: true,
        kind: Kind::Double { min: 0.0, max: 3600.0, field: Field { default: 0.0, get: |s| s.command_timeout, set: |s, x| s.command_timeout = x } },
        description: "watchdog: after this long without a command (simulated time) the setpoint goes to failsafe_voltage (0 disables), s" },
    NodeParam { name: "failsafe_voltage", runtime: true,
        kind: Kind::Double { min: 0.0, max: 10.0, field: Field { default: 5.0, get: |s| s.failsafe_voltage, set: |s, x| s.failsafe_voltage = x } },
        description: "watchdog fail-safe setpoint (5 V = closed centre), V" },
];

fn node_param(name: &str) -> Option<&'static NodeParam<NodeSettings>> {
    NODE_PARAMS.iter().find(|p| p.name == name)
}

fn shell_param(name: &str) -> Option<&'static NodeParam<ValveSettings>> {
    VALVE_SHELL_PARAMS.iter().find(|p| p.name == name)
}

impl<S> Kind<S> {
    fn ptype(&self) -> ParameterType {
        match self {
            Kind::Double { .. } => ParameterType::Double,
            Kind::Integer { .. } => ParameterType::Integer,
            Kind::Bool(_) => ParameterType::Bool,
            Kind::Text { .. } => ParameterType::String,
        }
    }

    fn get(&self, s: &S) -> ParameterValue {
        match self {
            Kind::Double { field, .. } => ParameterValue::Double((field.get)(s)),
            Kind::Integer { field, .. } => ParameterValue::Integer((field.get)(s)),
            Kind::Bool(field) => ParameterValue::Boolean((field.get)(s)),
            Kind::Text { get, .. } => ParameterValue::String(get(s)),
        }
    }

    fn set_default(&self, s: &mut S) {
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
    fn set(&self, name: &str, s: &mut S, v: &ParameterValue) -> Result<(), ParamError> {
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

impl<S> NodeParam<S> {
    /// The descriptor under the parameter's full (possibly prefixed) `name`.
    fn descriptor(&self, name: &str) -> Descriptor {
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
            name: name.to_string(),
            ptype: self.kind.ptype(),
            description: with_mutability(description, self.runtime),
            additional_constraints: String::new(),
            read_only: !self.runtime,
            float_range,
            int_range,
        }
    }
}

/// The defaults of a table of shell parameters.
fn defaults<S: Default>(table: &[NodeParam<S>]) -> S {
    let mut s = S::default();
    for p in table {
        p.kind.set_default(&mut s);
    }
    s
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

/// `v` as a value of model parameter `spec`, named `name` (doubles accept integers).
fn model_value(name: &str, spec: &ParamSpec, v: &ParameterValue) -> Result<ParamValue, ParamError> {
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

/// The descriptor of model parameter `spec` under its full (possibly prefixed) `name`.
fn model_descriptor(name: &str, spec: &ParamSpec) -> Descriptor {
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
        name: name.to_string(),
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

/// The model's error about valve `valve` of a terminal, naming its prefixed parameters.
fn in_valve(e: ConfigError, valve: &str) -> ConfigError {
    let full = |name: String| format!("{valve}.{name}");
    match e {
        ConfigError::OutOfRange {
            name,
            value,
            allowed,
        } => ConfigError::OutOfRange {
            name: full(name),
            value,
            allowed,
        },
        ConfigError::WrongType {
            name,
            expected,
            got,
        } => ConfigError::WrongType {
            name: full(name),
            expected,
            got,
        },
        ConfigError::Parse {
            name,
            value,
            expected,
        } => ConfigError::Parse {
            name: full(name),
            value,
            expected,
        },
        ConfigError::Unknown(name) => ConfigError::Unknown(full(name)),
        ConfigError::Unstable(why) => ConfigError::Unstable(format!("valve `{valve}`: {why}")),
        e @ ConfigError::UnknownPreset(..) => e,
    }
}

/// Which valves a valve parameter addresses.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Valves {
    One(usize),
    /// `rate_hz` and `substeps` of a terminal.
    All,
}

/// What a parameter name denotes in a configuration.
#[derive(Clone, Copy)]
enum Target {
    /// The `valves` list.
    Valves,
    Node(&'static NodeParam<NodeSettings>),
    /// Terminal mode: the start-up default of every valve's shell parameter.
    Default(&'static NodeParam<ValveSettings>),
    Shell(usize, &'static NodeParam<ValveSettings>),
    Model(Valves, &'static ParamSpec),
    /// The `joints` list of a terminal.
    Joints,
    /// Single-valve mode: the joint's name.
    JointName,
    /// A joint's `actuator`.
    Kind(usize),
    /// A terminal joint's `valves`.
    JointValves(usize),
    /// A single muscle's `muscle_preset`.
    MusclePreset(usize),
    Actuator(usize, &'static ActuatorParam),
}

/// The names of the last assignment to the list `list` (none: an empty list), validated.
fn name_list(assignments: &[ParamAssignment], list: &str) -> Result<Vec<String>, ParamError> {
    let Some(a) = assignments.iter().rev().find(|a| a.name == list) else {
        return Ok(Vec::new());
    };
    let bad = |why| ParamError::At {
        origin: a.origin.clone(),
        source: Box::new(ParamError::BadList {
            name: list.to_string(),
            value: a.value.clone(),
            why,
        }),
    };
    let names = match &a.value {
        ParameterValue::StringArray(names) => names.clone(),
        ParameterValue::BooleanArray(v) if v.is_empty() => Vec::new(),
        _ => return Err(bad("not a list of strings")),
    };
    if names.len() > MAX_VALVES {
        return Err(bad("too many valves"));
    }
    if !names.iter().all(|n| is_name_token(n)) {
        return Err(bad("a name is not a valid ROS name token"));
    }
    let mut sorted = names.clone();
    sorted.sort();
    sorted.dedup();
    if sorted.len() != names.len() {
        return Err(bad("a name appears twice"));
    }
    Ok(names)
}

/// The string of the last assignment named `name` (a preset, an actuator), if any.
fn string_of(assignments: &[ParamAssignment], name: &str) -> Result<Option<String>, ParamError> {
    match assignments.iter().rev().find(|a| a.name == name) {
        None => Ok(None),
        Some(ParamAssignment {
            value: ParameterValue::String(p),
            ..
        }) => Ok(Some(p.clone())),
        Some(a) => Err(ParamError::PresetNotString {
            name: name.to_string(),
            origin: a.origin.clone(),
            value: a.value.clone(),
        }),
    }
}

/// The joints of the configuration's valves (see [`crate::model::actuator::table`]), actuators
/// at their presets, their valves by the bank's rules ([`resolve_joints`]).
fn joint_configs(
    assignments: &[ParamAssignment],
    config: &Config,
) -> Result<Vec<JointSpec>, ParamError> {
    // The actuator `{prefix}actuator` names, a single muscle of its `{prefix}muscle_preset`.
    let kind = |prefix: &str, default: Option<&str>| -> Result<_, ParamError> {
        let name = format!("{prefix}actuator");
        let kind = string_of(assignments, &name)?.or(default.map(str::to_string));
        let choices = if default.is_some() {
            KINDS
        } else {
            &KINDS[1..]
        };
        let actuator = kind
            .as_deref()
            .filter(|k| choices.contains(k))
            .and_then(joints::actuator_of)
            .ok_or_else(|| ParamError::NotAChoice {
                name,
                value: kind.clone().unwrap_or_default(),
                choices,
            })?;
        if !matches!(actuator, Actuator::Muscle(_)) {
            return Ok(actuator);
        }
        let name = format!("{prefix}{MUSCLE_PRESET}");
        let preset = string_of(assignments, &name)?.unwrap_or(DEFAULT_MUSCLE_PRESET.to_string());
        joints::muscle_of(&preset).ok_or(ParamError::NotAChoice {
            name,
            value: preset,
            choices: MUSCLE_PRESETS,
        })
    };
    if !config.terminal() {
        let actuator = kind("", Some("fixed"))?;
        // The joint is named after its actuator unless `joint` says otherwise.
        let name = string_of(assignments, "joint")?.unwrap_or(actuator.name().to_string());
        return Ok(vec![JointSpec {
            name,
            valves: vec![0],
            actuator,
        }]);
    }
    let names = name_list(assignments, JOINTS)?;
    let mut lists = Vec::with_capacity(names.len());
    let mut actuators = Vec::with_capacity(names.len());
    for name in &names {
        actuators.push(kind(&format!("{name}."), None)?);
        lists.push(name_list(assignments, &format!("{name}.valves"))?);
    }
    let valves: Vec<&str> = config.valves.iter().map(|v| v.name.as_str()).collect();
    let drafts = names
        .iter()
        .map(String::as_str)
        .zip(lists.iter().map(Vec::as_slice));
    let indices = resolve_joints(&valves, drafts).map_err(|e| {
        let why = e.rule();
        match e {
            SpecError::UnknownValve { joint, name } | SpecError::SharedValve { joint, name } => {
                ParamError::BadList {
                    name: format!("{}.valves", names[joint]),
                    value: ParameterValue::String(name),
                    why,
                }
            }
            _ => ParamError::BadList {
                name: JOINTS.to_string(),
                value: ParameterValue::StringArray(names.clone()),
                why,
            },
        }
    })?;
    let joints = names.iter().zip(actuators).zip(indices);
    Ok(joints
        .map(|((name, actuator), valves)| JointSpec {
            name: name.clone(),
            valves,
            actuator,
        })
        .collect())
}

/// The descriptor of a joint parameter.
fn joint_descriptor(name: &str, target: Target) -> Descriptor {
    let (ptype, description, runtime) = match target {
        Target::Joints => (
            ParameterType::StringArray,
            "the joints of a terminal (joint_states names): each has JOINT.actuator \
             (cylinder | muscle | muscle_pair), JOINT.valves (its valves; a muscle pair's flexor first) \
             and its parameters prefixed (JOINT.pulley_radius)"
                .to_string(),
            false,
        ),
        Target::JointName => (
            ParameterType::String,
            "name of the actuator's joint on joint_states".to_string(),
            false,
        ),
        Target::Kind(_) => (
            ParameterType::String,
            format!(
                "what the valve(s) drive: fixed (fixed chambers volume_a/volume_b, no joint), \
                 cylinder (DSNU-25 preset, port A piston side), muscle (one DMSP muscle on port \
                 A lifting a load, muscle_preset), muscle_pair (two DMSP-20 on a pulley); one \
                 of: {}",
                KINDS.join(", ")
            ),
            false,
        ),
        Target::JointValves(_) => (
            ParameterType::StringArray,
            "the valves driving the joint: one for a cylinder or a muscle, flexor then \
             extensor for a muscle pair"
                .to_string(),
            false,
        ),
        Target::MusclePreset(_) => (
            ParameterType::String,
            format!(
                "size of the muscle (Festo DMSP-10/-20/-40: 630/1500/6000 N at 6 bar, 25 % \
                 maximum contraction); one of: {}",
                MUSCLE_PRESETS.join(", ")
            ),
            false,
        ),
        Target::Actuator(_, p) => (ParameterType::Double, p.description.to_string(), p.runtime),
        _ => unreachable!("not a joint parameter"),
    };
    Descriptor {
        name: name.to_string(),
        ptype,
        description: with_mutability(description, runtime),
        additional_constraints: String::new(),
        read_only: !runtime,
        float_range: None,
        int_range: None,
    }
}

impl ValveConfig {
    /// Valve `name` with `settings`, its model parameters from `settings.preset`.
    fn new(name: &str, settings: ValveSettings) -> Result<Self, ParamError> {
        let key = if name.is_empty() {
            "preset".to_string()
        } else {
            format!("{name}.preset")
        };
        let params = ValveParams::preset(&settings.preset)
            .map_err(|source| ParamError::Preset { name: key, source })?;
        Ok(ValveConfig {
            name: name.to_string(),
            settings,
            params,
        })
    }
}

impl Config {
    /// The start-up configuration. The `valves` list first (the last one given); then each
    /// valve's preset (the last `name.preset`, else the last `preset`, else
    /// [`DEFAULT_PRESET`]); in terminal mode the unprefixed `command_timeout` and
    /// `failsafe_voltage`, in order, as every valve's defaults; then every other assignment in
    /// order. Names this node does not have are errors, except from wildcard params-file
    /// sections (shared by many nodes), which are returned as skipped.
    pub fn from_assignments(
        assignments: &[ParamAssignment],
    ) -> Result<(Self, Vec<ParamAssignment>), ParamError> {
        let names = name_list(assignments, VALVES)?;
        let mut config = Config::start(assignments, &names)?;
        config.joints = joint_configs(assignments, &config)?;
        let mut skipped = Vec::new();
        for a in assignments {
            match config.target(&a.name) {
                None if matches!(a.origin, Origin::WildcardFile(_)) => {
                    skipped.push(a.clone());
                    continue;
                }
                // Applied by `start`.
                Some(
                    Target::Valves
                    | Target::Default(_)
                    | Target::Joints
                    | Target::JointName
                    | Target::Kind(_)
                    | Target::JointValves(_)
                    | Target::MusclePreset(_),
                ) => continue,
                Some(Target::Shell(_, p)) if p.name == "preset" => continue,
                _ => {}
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

    /// The bank of valves `names` (none: the single valve) from their presets and defaults.
    fn start(assignments: &[ParamAssignment], names: &[String]) -> Result<Self, ParamError> {
        let preset = string_of(assignments, "preset")?.unwrap_or(DEFAULT_PRESET.to_string());
        let mut defaults = ValveSettings {
            preset,
            ..self::defaults(VALVE_SHELL_PARAMS)
        };
        if names.is_empty() {
            let valve = ValveConfig::new("", defaults.clone())?;
            return Ok(Config {
                node: self::defaults(NODE_PARAMS),
                defaults,
                valves: vec![valve],
                joints: Vec::new(),
            });
        }
        for a in assignments.iter().filter(|a| a.name != "preset") {
            if let Some(p) = shell_param(&a.name) {
                p.kind
                    .set(&a.name, &mut defaults, &a.value)
                    .map_err(|e| ParamError::At {
                        origin: a.origin.clone(),
                        source: Box::new(e),
                    })?;
            }
        }
        let valves = names
            .iter()
            .map(|name| {
                let preset = string_of(assignments, &format!("{name}.preset"))?;
                let settings = ValveSettings {
                    preset: preset.unwrap_or(defaults.preset.clone()),
                    ..defaults.clone()
                };
                ValveConfig::new(name, settings)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Config {
            node: self::defaults(NODE_PARAMS),
            defaults,
            valves,
            joints: Vec::new(),
        })
    }

    /// Whether this is a terminal (a `valves` list), with prefixed valve parameters.
    pub fn terminal(&self) -> bool {
        !self.valves[0].name.is_empty()
    }

    /// The output tick rate of the whole node, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.valves[0].params.rate_hz
    }

    /// RK4 steps per output tick of the whole node.
    pub fn substeps(&self) -> i64 {
        self.valves[0].params.substeps
    }

    fn target(&self, name: &str) -> Option<Target> {
        if name == VALVES {
            return Some(Target::Valves);
        }
        if let Some(p) = node_param(name) {
            return Some(Target::Node(p));
        }
        let valve_param = |i: usize, name: &str| {
            shell_param(name).map(|p| Target::Shell(i, p)).or_else(|| {
                param_spec(name)
                    .ok()
                    .map(|s| Target::Model(Valves::One(i), s))
            })
        };
        if !self.terminal() {
            return valve_param(0, name).or_else(|| self.joint_target(0, name));
        }
        if name == JOINTS {
            return Some(Target::Joints);
        }
        if TERMINAL_WIDE.contains(&name) {
            return param_spec(name).ok().map(|s| Target::Model(Valves::All, s));
        }
        if let Some(p) = shell_param(name) {
            return Some(Target::Default(p));
        }
        let (valve, rest) = name.split_once('.')?;
        if let Some(j) = self.joints.iter().position(|j| j.name == valve) {
            return self.joint_target(j, rest);
        }
        let i = self.valves.iter().position(|v| v.name == valve)?;
        valve_param(i, rest).filter(|_| !TERMINAL_WIDE.contains(&rest))
    }

    /// What `name` (without the joint's prefix) denotes of joint `j`.
    fn joint_target(&self, j: usize, name: &str) -> Option<Target> {
        let terminal = self.terminal();
        match name {
            "actuator" => Some(Target::Kind(j)),
            "joint" if !terminal => Some(Target::JointName),
            "valves" if terminal => Some(Target::JointValves(j)),
            MUSCLE_PRESET => joints::muscle_preset(&self.joints.get(j)?.actuator)
                .map(|_| Target::MusclePreset(j)),
            _ => joints::param(&self.joints.get(j)?.actuator, name).map(|p| Target::Actuator(j, p)),
        }
    }

    /// Every joint parameter's name (prefixed in terminal mode).
    fn joint_names(&self) -> Vec<String> {
        let mut names = Vec::new();
        for j in &self.joints {
            let (prefix, own) = match self.terminal() {
                true => (format!("{}.", j.name), "valves"),
                false => (String::new(), "joint"),
            };
            let params = joints::params_of(&j.actuator).map(|p| p.name);
            let preset = joints::muscle_preset(&j.actuator).map(|_| MUSCLE_PRESET);
            let all = ["actuator", own].into_iter().chain(preset).chain(params);
            names.extend(all.map(|n| format!("{prefix}{n}")));
        }
        if self.terminal() {
            names.push(JOINTS.to_string());
        }
        names
    }

    /// Every parameter name, sorted.
    pub fn names(&self) -> Vec<String> {
        let own = VALVE_SHELL_PARAMS
            .iter()
            .map(|p| p.name)
            .chain(param_specs().iter().map(|s| s.name));
        let mut names: Vec<String> = NODE_PARAMS
            .iter()
            .map(|p| p.name)
            .chain([VALVES])
            .map(str::to_string)
            .collect();
        if self.terminal() {
            let shell = VALVE_SHELL_PARAMS.iter().map(|p| p.name);
            names.extend(TERMINAL_WIDE.into_iter().chain(shell).map(str::to_string));
            for v in &self.valves {
                let own = own.clone().filter(|n| !TERMINAL_WIDE.contains(n));
                names.extend(own.map(|n| format!("{}.{n}", v.name)));
            }
        } else {
            names.extend(own.map(str::to_string));
        }
        names.extend(self.joint_names());
        names.sort();
        names
    }

    pub fn has(&self, name: &str) -> bool {
        self.target(name).is_some()
    }

    /// The names of the valves (empty in single-valve mode).
    pub fn valve_names(&self) -> Vec<String> {
        match self.terminal() {
            true => self.valves.iter().map(|v| v.name.clone()).collect(),
            false => Vec::new(),
        }
    }

    pub fn get(&self, name: &str) -> Option<ParameterValue> {
        Some(match self.target(name)? {
            Target::Valves => ParameterValue::StringArray(self.valve_names()),
            Target::Node(p) => p.kind.get(&self.node),
            Target::Default(p) => p.kind.get(&self.defaults),
            Target::Shell(i, p) => p.kind.get(&self.valves[i].settings),
            Target::Model(sel, spec) => {
                let i = if let Valves::One(i) = sel { i } else { 0 };
                to_ros_value(self.valves[i].params.get(spec.name).ok()?)
            }
            Target::Joints => {
                ParameterValue::StringArray(self.joints.iter().map(|j| j.name.clone()).collect())
            }
            Target::JointName => ParameterValue::String(self.joints[0].name.clone()),
            Target::Kind(j) => ParameterValue::String(self.joints[j].actuator.name().to_string()),
            Target::JointValves(j) => ParameterValue::StringArray(
                self.joints[j]
                    .valves
                    .iter()
                    .map(|&i| self.valves[i].name.clone())
                    .collect(),
            ),
            Target::MusclePreset(j) => {
                ParameterValue::String(joints::muscle_preset(&self.joints[j].actuator)?.to_string())
            }
            Target::Actuator(j, p) => ParameterValue::Double((p.get)(&self.joints[j].actuator)?),
        })
    }

    /// Every parameter and its value, sorted by name.
    pub fn values(&self) -> Vec<(String, ParameterValue)> {
        self.names()
            .into_iter()
            .filter_map(|n| self.get(&n).map(|v| (n, v)))
            .collect()
    }

    pub fn describe(&self, name: &str) -> Option<Descriptor> {
        Some(match self.target(name)? {
            Target::Valves => Descriptor {
                name: name.to_string(),
                ptype: ParameterType::StringArray,
                description: with_mutability(
                    "the valves of a terminal, one per name: their parameters are prefixed \
                     (name.supply_pressure), their topics under name/ (name/command_voltage); \
                     empty = one valve with unprefixed names"
                        .to_string(),
                    false,
                ),
                additional_constraints: format!(
                    "up to {MAX_VALVES} distinct names of letters, digits and _"
                ),
                read_only: true,
                float_range: None,
                int_range: None,
            },
            Target::Node(p) => p.descriptor(name),
            Target::Default(p) => Descriptor {
                description: with_mutability(
                    format!(
                        "terminal default of every valve's VALVE.{name} (a valve's own wins): {}",
                        p.description
                    ),
                    false,
                ),
                read_only: true,
                ..p.descriptor(name)
            },
            Target::Shell(_, p) => p.descriptor(name),
            Target::Model(_, spec) => model_descriptor(name, spec),
            t => joint_descriptor(name, t),
        })
    }

    /// A copy with `name` set to `value`, validated; `startup` allows read-only parameters.
    pub fn with(
        &self,
        name: &str,
        value: &ParameterValue,
        startup: bool,
    ) -> Result<Self, ParamError> {
        let target = self
            .target(name)
            .ok_or_else(|| ParamError::Unknown(name.to_string()))?;
        let read_only = self.describe(name).is_none_or(|d| d.read_only);
        if read_only && !startup {
            return Err(ParamError::ReadOnly(name.to_string()));
        }
        let mut next = self.clone();
        match target {
            // The list is taken before anything else (`from_assignments`).
            Target::Valves if Some(value) == self.get(name).as_ref() => {}
            Target::Valves => return Err(ParamError::ReadOnly(name.to_string())),
            // Taken by `joint_configs`, read-only.
            Target::Joints
            | Target::JointName
            | Target::Kind(_)
            | Target::JointValves(_)
            | Target::MusclePreset(_)
                if Some(value) == self.get(name).as_ref() => {}
            Target::Joints
            | Target::JointName
            | Target::Kind(_)
            | Target::JointValves(_)
            | Target::MusclePreset(_) => return Err(ParamError::ReadOnly(name.to_string())),
            Target::Actuator(j, p) => (p.set)(&mut next.joints[j].actuator, as_f64(name, value)?),
            Target::Node(p) => p.kind.set(name, &mut next.node, value)?,
            Target::Default(p) => p.kind.set(name, &mut next.defaults, value)?,
            Target::Shell(i, p) => p.kind.set(name, &mut next.valves[i].settings, value)?,
            Target::Model(sel, spec) => {
                let v = model_value(name, spec, value)?;
                for (i, valve) in next.valves.iter_mut().enumerate() {
                    if sel == Valves::One(i) || sel == Valves::All {
                        valve.params.set(spec.name, &v).map_err(|e| match sel {
                            Valves::One(_) if self.terminal() => in_valve(e, &valve.name),
                            _ => e,
                        })?;
                    }
                }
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

    /// The loop's settings: clock and each valve's watchdog.
    pub fn settings(&self) -> Settings {
        let watchdogs = (self.valves.iter())
            .map(|v| Watchdog {
                timeout_s: v.settings.command_timeout,
                failsafe_voltage: v.settings.failsafe_voltage,
            })
            .collect();
        Settings {
            clock_mode: self.node.clock_mode,
            real_time_factor: self.node.real_time_factor,
            watchdogs,
        }
    }

    /// The running loop's update from `old` to this configuration, which `changes` (as
    /// [`Config::with_all`] applied them) produced.
    pub fn update_from(&self, old: &Config, changes: &[(String, ParameterValue)]) -> Update {
        let announce = changes
            .iter()
            .filter_map(|(name, value)| Some((name.clone(), to_model_value(value)?)));
        Update {
            settings: self.settings(),
            plant: plant_changes(old, self),
            announce: announce.collect(),
        }
    }

    /// The model rejects parameter sets it cannot integrate stably; check before applying.
    pub fn check_integrable(&self) -> Result<(), ParamError> {
        self.bank_spec().map(drop)
    }

    /// The bank this configuration runs: its valves and actuated joints, checked by the rules
    /// of every bank ([`BankSpec::new`]); errors name the (prefixed) parameters.
    pub fn bank_spec(&self) -> Result<BankSpec, ParamError> {
        let valves = (self.valves.iter())
            .map(|v| ValveSpec {
                name: v.name.clone(),
                params: v.params.clone(),
            })
            .collect();
        let joints = (self.actuated())
            .map(|j| JointDraft {
                name: j.name.clone(),
                valves: j
                    .valves
                    .iter()
                    .map(|&v| self.valves[v].name.clone())
                    .collect(),
                actuator: j.actuator,
            })
            .collect();
        BankSpec::new(valves, joints).map_err(|e| match e {
            SpecError::Valve { valve, source } => match self.terminal() {
                true => in_valve(source, &self.valves[valve].name).into(),
                false => source.into(),
            },
            SpecError::Actuator { joint, source } => {
                let j = self.actuated().nth(joint).expect("a joint of the bank");
                self.in_joint(j, source)
            }
            e => unreachable!("the parameters' own checks hold every other rule: {e}"),
        })
    }

    /// The joints with an actuator (not `fixed`).
    pub fn actuated(&self) -> impl Iterator<Item = &JointSpec> {
        self.joints
            .iter()
            .filter(|j| j.actuator != crate::model::Actuator::Fixed)
    }

    /// The names of the actuated joints (as on `joint_states`).
    pub fn actuated_names(&self) -> Vec<String> {
        self.actuated().map(|j| j.name.clone()).collect()
    }

    /// The model parameters of joint `j`'s valves.
    pub fn joint_params(&self, j: &JointSpec) -> Vec<ValveParams> {
        j.valves
            .iter()
            .map(|&i| self.valves[i].params.clone())
            .collect()
    }

    /// `e` (named by the table's names) about joint `j`, naming its (prefixed) parameters.
    fn in_joint(&self, j: &JointSpec, e: ActuatorError) -> ParamError {
        let prefix = match self.terminal() {
            true => format!("{}.", j.name),
            false => String::new(),
        };
        match e {
            ActuatorError::OutOfRange {
                name,
                value,
                min,
                max,
            } => ParamError::OutOfRange {
                name: format!("{prefix}{name}"),
                value,
                min,
                max,
            },
            ActuatorError::Config(e) if !self.terminal() => ParamError::Model(e),
            source => ParamError::Actuator {
                joint: j.name.clone(),
                source,
            },
        }
    }
}

/// What differs between the plants of `old` and `new`, as the bank's changes (valve, name,
/// value): each model parameter of a valve, each actuator parameter of a joint (to its first
/// valve, [`crate::model::Change`]). Values compare by their bits.
fn plant_changes(old: &Config, new: &Config) -> Vec<(usize, &'static str, ParamValue)> {
    let same = |a: &ParamValue, b: &ParamValue| match (a, b) {
        (ParamValue::F64(x), ParamValue::F64(y)) => x.to_bits() == y.to_bits(),
        _ => a == b,
    };
    let mut out = Vec::new();
    for (valve, (a, b)) in old.valves.iter().zip(&new.valves).enumerate() {
        for spec in param_specs() {
            if let (Ok(x), Ok(y)) = (a.params.get(spec.name), b.params.get(spec.name)) {
                if !same(&x, &y) {
                    out.push((valve, spec.name, y));
                }
            }
        }
    }
    for (a, b) in old.actuated().zip(new.actuated()) {
        for p in joints::params_of(&b.actuator) {
            let (x, y) = ((p.get)(&a.actuator), (p.get)(&b.actuator));
            if let Some(y) = y.filter(|y| x.map(f64::to_bits) != Some(y.to_bits())) {
                out.push((b.valves[0], p.name, ParamValue::F64(y)));
            }
        }
    }
    out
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
        let names = Config::from_assignments(&[]).unwrap().0.names();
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
        assert_eq!(c.valves[0].settings.preset, DEFAULT_PRESET);
        for (name, value) in c.values() {
            let d = c.describe(&name).unwrap();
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
        assert_eq!(c.valves[0].params.supply_pressure, 6e5);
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
        assert_eq!(ok.valves[0].settings.command_timeout, 0.5);
        assert_eq!(c.valves[0].settings.command_timeout, 0.0);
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
        let d = c.describe(name).unwrap();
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
                clock_mode: ClockMode::Wall,
                real_time_factor: 1.0,
                record: true,
                record_dir: "recordings".into(),
                cpu_dma_latency_us: None,
                use_sim_time: false,
                per_valve_rate_hz: 10.0,
            }
        );
        assert_eq!(
            c.valves[0].settings,
            ValveSettings {
                preset: DEFAULT_PRESET.into(),
                command_timeout: 0.0,
                failsafe_voltage: 5.0,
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
        assert_eq!(next.valves[0].params.supply_pressure, 8e5);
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
        let d = c.describe("use_sim_time").unwrap();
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
        assert_eq!(debug.len(), c.names().len());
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
            Err(ParamError::Preset {
                source: ConfigError::UnknownPreset(..),
                ..
            })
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

    fn terminal(names: &[&str], more: &[ParamAssignment]) -> Result<Config, ParamError> {
        let names = names.iter().map(|n| n.to_string()).collect();
        let mut a = vec![cli(VALVES, ParameterValue::StringArray(names))];
        a.extend(more.iter().cloned());
        Config::from_assignments(&a).map(|(c, _)| c)
    }

    fn double(x: f64) -> ParameterValue {
        ParameterValue::Double(x)
    }

    #[test]
    fn no_or_an_empty_valves_list_is_exactly_the_single_valve() {
        let (single, _) = Config::from_assignments(&[]).unwrap();
        let empty = [cli(VALVES, ParameterValue::BooleanArray(vec![]))];
        assert_eq!(Config::from_assignments(&empty).unwrap().0, single);
        assert!(!single.terminal() && single.valves.len() == 1);
        assert_eq!(
            single.get(VALVES),
            Some(ParameterValue::StringArray(vec![]))
        );
        assert!(single.has("supply_pressure") && !single.has("a.supply_pressure"));
        let d = single.describe(VALVES).unwrap();
        assert!(d.read_only && d.ptype == ParameterType::StringArray);
    }

    #[test]
    fn a_terminal_prefixes_every_valve_parameter_and_keeps_the_node_wide_ones() {
        let c = terminal(&["flexor", "extensor"], &[]).unwrap();
        let names = c.names();
        let per_valve = VALVE_SHELL_PARAMS.len() + param_specs().len() - TERMINAL_WIDE.len();
        // `valves` and `joints` (empty) besides the tables.
        let node_wide = NODE_PARAMS.len() + 2 + TERMINAL_WIDE.len() + VALVE_SHELL_PARAMS.len();
        assert_eq!(names.len(), node_wide + 2 * per_valve);
        for n in [
            "flexor.supply_pressure",
            "extensor.flow_model",
            "flexor.preset",
            "extensor.command_timeout",
            "rate_hz",
            "substeps",
            "clock_mode",
            "per_valve_rate_hz",
            "preset",
        ] {
            assert!(names.contains(&n.to_string()), "{n}");
            assert!(
                c.get(n).is_some() && c.describe(n).unwrap().name == n,
                "{n}"
            );
        }
        for n in [
            "supply_pressure",
            "flexor.rate_hz",
            "wrist.supply_pressure",
            "flexor.",
        ] {
            assert!(!c.has(n), "{n}");
        }
        assert_eq!(
            c.get(VALVES),
            Some(ParameterValue::StringArray(vec![
                "flexor".into(),
                "extensor".into()
            ]))
        );
        // Every listed parameter round-trips and is described.
        for (name, value) in c.values() {
            assert_eq!(
                c.describe(&name).unwrap().ptype,
                value.to_parameter_type(),
                "{name}"
            );
            assert_eq!(c.with(&name, &value, true).unwrap(), c, "{name}");
        }
        assert!(c
            .describe("flexor.supply_pressure")
            .unwrap()
            .description
            .contains("Pa"));
        assert!(c.describe("preset").unwrap().read_only);
    }

    #[test]
    fn each_valve_s_preset_sets_its_defaults_then_the_node_wide_and_own_values_apply() {
        let c = terminal(
            &["a", "b", "c"],
            &[
                cli("preset", ParameterValue::String("paper".into())),
                cli("b.preset", ParameterValue::String("mpye_5_m5".into())),
                cli("b.supply_pressure", double(6e5)),
                cli("command_timeout", double(0.5)),
                cli("c.command_timeout", double(0.2)),
                cli("rate_hz", double(500.0)),
            ],
        )
        .unwrap();
        let presets: Vec<&str> = c
            .valves
            .iter()
            .map(|v| v.settings.preset.as_str())
            .collect();
        assert_eq!(presets, ["paper", "mpye_5_m5", "paper"]);
        assert_eq!(c.valves[0].params, {
            let mut p = ValveParams::preset("paper").unwrap();
            p.rate_hz = 500.0;
            p
        });
        assert_eq!(c.valves[1].params.supply_pressure, 6e5);
        let timeouts: Vec<f64> = c
            .valves
            .iter()
            .map(|v| v.settings.command_timeout)
            .collect();
        assert_eq!(timeouts, [0.5, 0.5, 0.2]);
        assert!(c.valves.iter().all(|v| v.params.rate_hz == 500.0));
        assert_eq!(c.rate_hz(), 500.0);
    }

    #[test]
    fn a_terminal_s_errors_name_the_prefixed_parameter() {
        let c = terminal(&["flexor", "extensor"], &[]).unwrap();
        for (name, value, text) in [
            (
                "flexor.supply_pressure",
                double(-1.0),
                "parameter `flexor.supply_pressure` = -1",
            ),
            (
                "extensor.failsafe_voltage",
                double(11.0),
                "parameter `extensor.failsafe_voltage` = 11",
            ),
            (
                "flexor.flow_model",
                ParameterValue::Integer(3),
                "parameter `flexor.flow_model`: integer 3",
            ),
            (
                "flexor.supply_pressure",
                ParameterValue::String("x".into()),
                "`flexor.supply_pressure`: string `x` is not a number",
            ),
            ("flexor.x_max", double(1.0), "flexor.x_max"),
            (
                "flexor.rate_hz",
                double(1.0),
                "unknown parameter `flexor.rate_hz`",
            ),
        ] {
            let e = c.with(name, &value, true).unwrap_err().to_string();
            assert!(e.contains(text), "{name}: {e}");
        }
        for name in ["flexor.flow_model", "preset", "command_timeout", VALVES] {
            let v = c.get(name).unwrap();
            let e = c.with(name, &v, false).unwrap_err();
            assert_eq!(e, ParamError::ReadOnly(name.into()), "{name}");
        }
        // Atomic: one bad value for one valve changes no valve.
        let r = c.with_all(&[
            ("flexor.supply_pressure".into(), double(6e5)),
            ("extensor.supply_pressure".into(), double(-6e5)),
        ]);
        assert!(r
            .unwrap_err()
            .to_string()
            .contains("extensor.supply_pressure"));
        let (ok, applied) = c
            .with_all(&[(
                "extensor.supply_pressure".into(),
                ParameterValue::Integer(600_000),
            )])
            .unwrap();
        assert_eq!(ok.valves[1].params.supply_pressure, 6e5);
        assert_eq!(ok.valves[0].params, c.valves[0].params);
        assert_eq!(applied, [("extensor.supply_pressure".into(), double(6e5))]);
    }

    fn muscle(more: &[ParamAssignment]) -> Result<Config, ParamError> {
        let mut a = vec![
            cli("actuator", ParameterValue::String("muscle".into())),
            cli("chambers", ParameterValue::Integer(1)),
            cli("substeps", ParameterValue::Integer(10)),
        ];
        a.extend_from_slice(more);
        Config::from_assignments(&a).map(|(c, _)| c)
    }

    #[test]
    fn a_single_muscle_has_its_preset_length_and_load_and_refuses_bad_ones() {
        let c = muscle(&[]).unwrap();
        let text = |v: &str| ParameterValue::String(v.into());
        for (name, value) in c.values() {
            let d = c.describe(&name).unwrap();
            assert_eq!(d.ptype, value.to_parameter_type(), "{name}");
            assert_eq!(c.with(&name, &value, true).unwrap(), c, "{name}");
        }
        assert_eq!(c.get("actuator"), Some(text("muscle")));
        assert_eq!(c.get("muscle_preset"), Some(text("dmsp_20")));
        assert_eq!(c.get("muscle_length"), Some(double(0.2)));
        assert_eq!(c.get("load_mass"), Some(double(5.0)));
        assert_eq!(c.get("load_force"), Some(double(200.0)));
        assert!(c.describe("muscle_preset").unwrap().read_only);
        assert!(!c.describe("load_force").unwrap().read_only);
        assert!(c.describe("load_torque").is_none() && c.describe("bore").is_none());
        // The load changes while running; the preset and the length do not.
        let (loaded, _) = c.with_all(&[("load_force".into(), double(50.0))]).unwrap();
        assert_eq!(loaded.get("load_force"), Some(double(50.0)));
        let e = c
            .with("muscle_preset", &text("dmsp_40"), false)
            .unwrap_err();
        assert!(matches!(e, ParamError::ReadOnly(_)), "{e}");
        // The preset sets the size (DMSP-40: r0 = 20 mm), the length applies on top.
        let big = muscle(&[
            cli("muscle_preset", text("dmsp_40")),
            cli("muscle_length", double(0.5)),
        ])
        .unwrap();
        let Actuator::Muscle(m) = big.joints[0].actuator else {
            panic!("{:?}", big.joints[0].actuator)
        };
        assert_eq!((m.muscle.radius, m.muscle.length), (0.02, 0.5));
        assert_eq!(big.get("muscle_preset"), Some(text("dmsp_40")));
        let e = muscle(&[cli("muscle_preset", text("dmsp_30"))]).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("`muscle_preset` = `dmsp_30`")
                && msg.contains("dmsp_10, dmsp_20, dmsp_40"),
            "{msg}"
        );
        let e = muscle(&[cli("muscle_length", double(50.0))]).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("`muscle_length` = 50") && msg.contains("allowed [0.01, 10]"),
            "{msg}"
        );
        let e = muscle(&[cli("load_mass", double(0.0))]).unwrap_err();
        assert!(e.to_string().contains("`load_mass` = 0"), "{e}");
        // On two chambers the muscle (port A only) is refused, naming what it needs.
        let e = muscle(&[cli("chambers", ParameterValue::Integer(2))]).unwrap_err();
        assert!(
            e.to_string()
                .contains("muscle actuator needs 1 valve(s) with `chambers` = 1"),
            "{e}"
        );
        // In a terminal: prefixed by the joint.
        let strings =
            |v: &[&str]| ParameterValue::StringArray(v.iter().map(|s| s.to_string()).collect());
        let t = terminal(
            &["lift"],
            &[
                cli("joints", strings(&["arm"])),
                cli("arm.actuator", text("muscle")),
                cli("arm.valves", strings(&["lift"])),
                cli("arm.muscle_preset", text("dmsp_10")),
                cli("lift.chambers", ParameterValue::Integer(1)),
                cli("substeps", ParameterValue::Integer(10)),
            ],
        )
        .unwrap();
        assert_eq!(t.get("arm.muscle_preset"), Some(text("dmsp_10")));
        assert!(t.names().contains(&"arm.load_mass".to_string()));
        let e = t
            .with_all(&[("arm.load_force".into(), double(-2e6))])
            .unwrap_err();
        assert!(e.to_string().contains("`arm.load_force` = -2000000"), "{e}");
    }

    #[test]
    fn bad_valves_lists_are_refused_naming_the_parameter() {
        let list = |names: &[&str]| names.iter().map(|n| n.to_string()).collect();
        for (value, why) in [
            (ParameterValue::StringArray(list(&["a", "a"])), "twice"),
            (ParameterValue::StringArray(list(&["a/b"])), "token"),
            (ParameterValue::StringArray(list(&["1a"])), "token"),
            (ParameterValue::StringArray(list(&[""])), "token"),
            (ParameterValue::String("a".into()), "not a list"),
            (ParameterValue::IntegerArray(vec![1]), "not a list"),
        ] {
            let e = Config::from_assignments(&[cli(VALVES, value)])
                .unwrap_err()
                .to_string();
            assert!(e.contains("parameter `valves`") && e.contains(why), "{e}");
        }
        let e = terminal(&["a"], &[cli("b.supply_pressure", double(6e5))]).unwrap_err();
        assert!(
            e.to_string()
                .contains("unknown parameter `b.supply_pressure`"),
            "{e}"
        );
        // A wildcard section's names for other valves (or none) are skipped, not errors.
        let shared = ParamAssignment {
            name: "b.supply_pressure".into(),
            value: double(6e5),
            origin: Origin::WildcardFile("x.yaml".into()),
        };
        let names = ParameterValue::StringArray(list(&["a"]));
        let (_, skipped) = Config::from_assignments(&[cli(VALVES, names), shared.clone()]).unwrap();
        assert_eq!(skipped, [shared]);
    }
}
