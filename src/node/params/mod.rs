//! The node's ROS parameters: one per model parameter ([`crate::model::param_specs`]) plus the
//! node's own settings (preset, clock mode, watchdog, recording), declared once in a table like
//! the model's. Typed and validated here, once: a value is either applied completely or rejected
//! with a [`ParamError`] naming the parameter, the value and what is allowed, and nothing changes.
//!
//! - this module: the configuration ([`Config`]), assembled from the start-up assignments and
//!   changed all or nothing while running, and what the loop gets of it ([`Config::bank_spec`],
//!   [`Config::settings`], [`Config::update_from`]);
//! - `table`: the shell's own parameters and every parameter's descriptor;
//! - `value`: ROS values, their conversions to the model's and [`ParamError`];
//! - `target`: what a parameter name denotes (name routing, terminal prefixes);
//! - `joint_config`: the joints from the start-up assignments.

use ros2_client::{parameters::ParameterType, ros2::LogLevel, ParameterValue};
use strum::VariantNames;

use crate::model::actuator::table as joints;
use crate::model::{
    param_specs, ActuatorError, BankSpec, ConfigError, ControlMode, JointDraft, JointSpec,
    ParamValue, SpecError, ValveParams, ValveSpec, DEFAULT_PRESET,
};

mod joint_config;
mod table;
mod target;
#[cfg(test)]
mod tests;
mod value;

pub use table::Descriptor;
pub use value::{show_value, to_model_value, ParamError};

use joint_config::{joint_configs, joint_descriptor, name_list, string_of};
use table::{
    defaults, model_descriptor, shell_param, with_mutability, NODE_PARAMS, VALVE_SHELL_PARAMS,
};
use target::{Target, Valves};
use value::{as_f64, model_value, to_ros_value};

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
    /// Split the recording into files of at most this much of the run's time, s (0: never).
    pub record_max_duration: f64,
    /// Split the recording into files of at most about this many bytes (0: never).
    pub record_max_size: i64,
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

/// The values of a terminal joint's `control`: `valves` (each valve's own `control`, the
/// default) or `position` (its position servo drives them: sets each one's `control` to
/// `position` at start-up).
pub const JOINT_CONTROLS: &[&str] = &["valves", "position"];
pub use crate::model::MAX_VALVES;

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
                    | Target::ActuatorKind(_)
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
            let control = self.terminal().then_some("control");
            let all = ["actuator", own].into_iter().chain(control).chain(preset);
            names.extend(all.chain(params).map(|n| format!("{prefix}{n}")));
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
            Target::ActuatorKind(j) => {
                ParameterValue::String(self.joints[j].actuator.name().to_string())
            }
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
            Target::ActuatorParam(j, p) => {
                ParameterValue::Double((p.get)(&self.joints[j].actuator)?)
            }
            Target::JointControl(j) => ParameterValue::String(self.joint_control(j).to_string()),
        })
    }

    /// Joint `j`'s `control` ([`JOINT_CONTROLS`]): `position` when its valves are all in
    /// `position` mode.
    fn joint_control(&self, j: usize) -> &'static str {
        let position = (self.joints[j].valves.iter())
            .all(|&v| self.valves[v].params.control == ControlMode::Position);
        JOINT_CONTROLS[usize::from(position)]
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
                        p.text()
                    ),
                    false,
                ),
                read_only: true,
                ..p.descriptor(name)
            },
            Target::Shell(_, p) => p.descriptor(name),
            Target::Model(_, spec) => model_descriptor(name, spec),
            t => joint_descriptor(name, t, &self.joints),
        })
    }

    /// The error for `name`, which is not a parameter here: with a hint when it is one of the
    /// other mode's (a terminal's `joints` on one valve; one valve's joint on a terminal).
    fn unknown(&self, name: &str) -> ParamError {
        let hint = match (self.terminal(), name) {
            (false, JOINTS) => {
                "joints are a valve terminal's: `-p valves:=[flexor, extensor]` makes the node \
                 a terminal, then `joints:=[elbow]`, `elbow.actuator`, `elbow.valves`; one \
                 valve drives a cylinder or a muscle with `actuator:=cylinder` (`joint:=NAME`)"
            }
            (true, "actuator" | "joint") => {
                "a terminal's actuators belong to its joints: `joints:=[elbow]`, \
                 `elbow.actuator`, `elbow.valves`"
            }
            _ => return ParamError::Unknown(name.to_string()),
        };
        ParamError::OtherMode {
            name: name.to_string(),
            hint,
        }
    }

    /// A copy with `name` set to `value`, validated; `startup` allows read-only parameters.
    pub fn with(
        &self,
        name: &str,
        value: &ParameterValue,
        startup: bool,
    ) -> Result<Self, ParamError> {
        let target = self.target(name).ok_or_else(|| self.unknown(name))?;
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
            | Target::ActuatorKind(_)
            | Target::JointValves(_)
            | Target::MusclePreset(_)
                if Some(value) == self.get(name).as_ref() => {}
            Target::Joints
            | Target::JointName
            | Target::ActuatorKind(_)
            | Target::JointValves(_)
            | Target::MusclePreset(_) => return Err(ParamError::ReadOnly(name.to_string())),
            Target::ActuatorParam(j, p) => {
                (p.set)(&mut next.joints[j].actuator, as_f64(name, value)?)
            }
            Target::JointControl(j) => next.set_joint_control(name, j, value)?,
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

    /// Start-up: `JOINT.control` = `value`; `position` puts each of joint `j`'s valves in
    /// `position` mode, `valves` leaves them as they are.
    fn set_joint_control(
        &mut self,
        name: &str,
        j: usize,
        value: &ParameterValue,
    ) -> Result<(), ParamError> {
        let not_a_choice = |value: String| ParamError::NotAChoice {
            name: name.to_string(),
            value,
            choices: JOINT_CONTROLS,
        };
        let ParameterValue::String(v) = value else {
            return Err(not_a_choice(show_value(value)));
        };
        match v.as_str() {
            "valves" => return Ok(()),
            "position" => {}
            _ => return Err(not_a_choice(v.clone())),
        }
        let joint = &self.joints[j];
        if !joint.actuator.has_servo() {
            return Err(ParamError::Control {
                name: name.to_string(),
                value: v.clone(),
                why: "a single muscle has no position servo (put its valve in pressure mode)",
                allowed: "valves".to_string(),
            });
        }
        for &valve in &joint.valves.clone() {
            let control = ParamValue::Str("position".to_string());
            self.valves[valve].params.set("control", &control)?;
        }
        Ok(())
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
            SpecError::Control { valve, why } => {
                let v = &self.valves[valve];
                let name = match self.terminal() {
                    true => format!("{}.control", v.name),
                    false => "control".to_string(),
                };
                ParamError::Control {
                    name,
                    value: v.params.control.to_string(),
                    why,
                    allowed: format!(
                        "{} (position: a valve of a cylinder or muscle pair, all of whose \
                         valves are in position mode)",
                        ControlMode::VARIANTS.join(", ")
                    ),
                }
            }
            e => unreachable!("the parameters' own checks hold every other rule: {e}"),
        })
    }

    /// Whether a loop drives a valve (its `control` is not `voltage`).
    pub fn has_loops(&self) -> bool {
        (self.valves.iter()).any(|v| v.params.control != ControlMode::Voltage)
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
