//! The shell's own parameters (node-wide settings and each valve's preset and watchdog),
//! declared once in a table like the model's, and every parameter's descriptor.

use ros2_client::{parameters::ParameterType, ParameterValue};

use crate::model::{ParamKind, ParamSpec};

use super::value::as_f64;
use super::value::{check_range, type_name, ParamError};
use strum::VariantNames;

use super::{ClockMode, NodeSettings, ValveSettings, MAX_CPU_DMA_LATENCY_US};
use crate::model::{DEFAULT_PRESET, PRESETS};
use crate::record::split::MAX_DURATION_S;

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
pub(super) struct Field<S, T> {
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
pub(super) enum ValueKind<S> {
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

impl<S> Clone for ValueKind<S> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<S> Copy for ValueKind<S> {}

/// One of the shell's own parameters (names not in the model's registry).
pub(super) struct NodeParam<S> {
    pub(super) name: &'static str,
    pub(super) kind: ValueKind<S>,
    /// Can change while running (applied at the next tick).
    pub(super) runtime: bool,
    pub(super) description: &'static str,
}

/// The node's own parameters, one value for the whole node.
#[rustfmt::skip]
pub(super) const NODE_PARAMS: &[NodeParam<NodeSettings>] = &[
    NodeParam { name: "clock_mode", runtime: false,
        kind: ValueKind::Text { choices: ClockMode::VARIANTS, default: "wall", get: |s| s.clock_mode.to_string(), set: |s, v| v.parse().map(|m| s.clock_mode = m).is_ok() },
        description: "wall: real-time loop on the system clock; sim: the node publishes /clock and runs at real_time_factor; lockstep: advances only through the ~/step service" },
    NodeParam { name: "real_time_factor", runtime: true,
        kind: ValueKind::Double { min: 0.0, max: 1000.0, field: Field { default: 1.0, get: |s| s.real_time_factor, set: |s, x| s.real_time_factor = x } },
        description: "sim mode: simulated seconds per wall-clock second (0 = as fast as possible), 1" },
    NodeParam { name: "record", runtime: false,
        kind: ValueKind::Bool(Field { default: true, get: |s| s.record, set: |s, b| s.record = b }),
        description: "record the run to MCAP" },
    NodeParam { name: "record_dir", runtime: false,
        kind: ValueKind::Text { choices: &[], default: "recordings", get: |s| s.record_dir.clone(), set: |s, v| { s.record_dir = v.to_string(); true } },
        description: "directory of the MCAP recordings" },
    NodeParam { name: "record_max_duration", runtime: false,
        kind: ValueKind::Double { min: 0.0, max: MAX_DURATION_S, field: Field { default: 0.0, get: |s| s.record_max_duration, set: |s, x| s.record_max_duration = x } },
        description: "split the recording into numbered files of at most this much of the run's time each (the stamps': simulated time in sim and lockstep modes), as rosbag2's --max-bag-duration; the files go to a directory named after the recording, each replayable on its own, valve_sim replay DIR checks them all and their seams (0 = one file), s" },
    NodeParam { name: "record_max_size", runtime: false,
        kind: ValueKind::Integer { min: 0, max: 1 << 40, field: Field { default: 0, get: |s| s.record_max_size, set: |s, i| s.record_max_size = i } },
        description: "split the recording into numbered files of at most about this many bytes each (checked as the file is flushed, every 0.5 s), as rosbag2's --max-bag-size; with record_max_duration, whichever comes first (0 = one file), bytes" },
    NodeParam { name: "cpu_dma_latency_us", runtime: false,
        kind: ValueKind::Integer { min: -1, max: MAX_CPU_DMA_LATENCY_US, field: Field { default: -1, get: |s| s.cpu_dma_latency_us.map_or(-1, i64::from), set: |s, i| s.cpu_dma_latency_us = u32::try_from(i).ok() } },
        description: "wall and sim modes: -1 (default) leaves the system's CPU power management alone (the loop wakes early and spins a learned margin before each deadline); 0 or more asks the kernel (PM QoS, /dev/cpu_dma_latency) while the loop runs to wake CPUs from idle within this many microseconds: 0 keeps idle CPUs polling instead of sleeping (lowest tick jitter, less CPU for the node, but idle CPUs burn power while it runs). Opt-in needs root; without it the node warns and runs on as with -1, us" },
    NodeParam { name: "use_sim_time", runtime: false,
        kind: ValueKind::Bool(Field { default: false, get: |s| s.use_sim_time, set: |s, b| s.use_sim_time = b }),
        description: "every ROS 2 node's parameter (launch files set it on all nodes): take time from /clock. This node is a time source itself and never follows another node's /clock: in sim and lockstep modes it publishes /clock and stamps in that simulated time whatever this says; in wall mode it keeps the system clock (said at INFO at start-up when this is true)" },
    NodeParam { name: "per_valve_rate_hz", runtime: false,
        kind: ValueKind::Double { min: 0.0, max: 100_000.0, field: Field { default: 10.0, get: |s| s.per_valve_rate_hz, set: |s, x| s.per_valve_rate_hz = x } },
        description: "terminal mode (valves set): rate of each valve's own topics (name/state, name/spool_position, name/mass_flow, name/chamber_pressure), every round(rate_hz / this) ticks; 0 = off, rate_hz or more = every tick. The terminal-wide states topic has every valve at every tick. Single-valve mode publishes every tick and ignores this, Hz" },
];

/// Each valve's shell parameters (prefixed by the valve's name in terminal mode).
#[rustfmt::skip]
pub(super) const VALVE_SHELL_PARAMS: &[NodeParam<ValveSettings>] = &[
    NodeParam { name: "preset", runtime: false,
        kind: ValueKind::Text { choices: PRESETS, default: DEFAULT_PRESET, get: |s| s.preset.clone(), set: |s, v| { s.preset = v.to_string(); true } },
        description: "valve preset the model parameters start from" },
    NodeParam { name: "command_timeout", runtime: true,
        kind: ValueKind::Double { min: 0.0, max: 3600.0, field: Field { default: 0.0, get: |s| s.command_timeout, set: |s, x| s.command_timeout = x } },
        description: "watchdog: after this long without a command (simulated time) the setpoint goes to failsafe_voltage (0 disables), s" },
    NodeParam { name: "failsafe_voltage", runtime: true,
        kind: ValueKind::Double { min: 0.0, max: 10.0, field: Field { default: 5.0, get: |s| s.failsafe_voltage, set: |s, x| s.failsafe_voltage = x } },
        description: "watchdog fail-safe setpoint (5 V = closed centre), V" },
];

pub(super) fn node_param(name: &str) -> Option<&'static NodeParam<NodeSettings>> {
    NODE_PARAMS.iter().find(|p| p.name == name)
}

pub(super) fn shell_param(name: &str) -> Option<&'static NodeParam<ValveSettings>> {
    VALVE_SHELL_PARAMS.iter().find(|p| p.name == name)
}

impl<S> ValueKind<S> {
    pub(super) fn ptype(&self) -> ParameterType {
        match self {
            ValueKind::Double { .. } => ParameterType::Double,
            ValueKind::Integer { .. } => ParameterType::Integer,
            ValueKind::Bool(_) => ParameterType::Bool,
            ValueKind::Text { .. } => ParameterType::String,
        }
    }

    pub(super) fn get(&self, s: &S) -> ParameterValue {
        match self {
            ValueKind::Double { field, .. } => ParameterValue::Double((field.get)(s)),
            ValueKind::Integer { field, .. } => ParameterValue::Integer((field.get)(s)),
            ValueKind::Bool(field) => ParameterValue::Boolean((field.get)(s)),
            ValueKind::Text { get, .. } => ParameterValue::String(get(s)),
        }
    }

    pub(super) fn set_default(&self, s: &mut S) {
        match *self {
            ValueKind::Double { field, .. } => (field.set)(s, field.default),
            ValueKind::Integer { field, .. } => (field.set)(s, field.default),
            ValueKind::Bool(field) => (field.set)(s, field.default),
            ValueKind::Text { default, set, .. } => {
                set(s, default);
            }
        }
    }

    /// Validates `v` and stores it; on error `s` is unchanged.
    pub(super) fn set(&self, name: &str, s: &mut S, v: &ParameterValue) -> Result<(), ParamError> {
        let wrong_type = || ParamError::WrongType {
            name: name.to_string(),
            value: v.clone(),
            expected: type_name(self.ptype()),
        };
        match (*self, v) {
            (ValueKind::Double { min, max, field }, v) => {
                let x = as_f64(name, v)?;
                check_range(name, x, min, max)?;
                (field.set)(s, x);
            }
            (ValueKind::Integer { min, max, field }, ParameterValue::Integer(i)) => {
                check_range(name, *i as f64, min as f64, max as f64)?;
                (field.set)(s, *i);
            }
            (ValueKind::Bool(field), ParameterValue::Boolean(b)) => (field.set)(s, *b),
            (ValueKind::Text { choices, set, .. }, ParameterValue::String(t)) => {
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
    pub(super) fn descriptor(&self, name: &str) -> Descriptor {
        let (float_range, int_range) = match self.kind {
            ValueKind::Double { min, max, .. } => (Some((min, max)), None),
            ValueKind::Integer { min, max, .. } => (None, Some((min, max))),
            ValueKind::Bool(_) | ValueKind::Text { .. } => (None, None),
        };
        Descriptor {
            name: name.to_string(),
            ptype: self.kind.ptype(),
            description: with_mutability(self.text(), self.runtime),
            additional_constraints: String::new(),
            read_only: !self.runtime,
            float_range,
            int_range,
        }
    }

    /// The meaning and unit with the allowed values: a range or the choices.
    pub(super) fn text(&self) -> String {
        let allowed = match self.kind {
            ValueKind::Double { min, max, .. } => format!("; range [{min}, {max}]"),
            ValueKind::Integer { min, max, .. } => format!("; range [{min}, {max}]"),
            ValueKind::Text { choices, .. } if !choices.is_empty() => {
                format!("; one of: {}", choices.join(", "))
            }
            ValueKind::Bool(_) | ValueKind::Text { .. } => String::new(),
        };
        format!("{}{allowed}", self.description)
    }
}

/// The defaults of a table of shell parameters.
pub(super) fn defaults<S: Default>(table: &[NodeParam<S>]) -> S {
    let mut s = S::default();
    for p in table {
        p.kind.set_default(&mut s);
    }
    s
}

/// The descriptor of model parameter `spec` under its full (possibly prefixed) `name`.
pub(super) fn model_descriptor(name: &str, spec: &ParamSpec) -> Descriptor {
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

pub(super) fn with_mutability(description: String, runtime: bool) -> String {
    if runtime {
        format!("{description}. Can change while running (applied at the next tick).")
    } else {
        format!("{description}. Read-only while running: set at start-up.")
    }
}
