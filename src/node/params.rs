//! The node's ROS parameters: one per model parameter ([`crate::model::param_specs`]) plus the
//! node's own settings (preset, clock mode, watchdog, recording). Typed and validated here, once:
//! a value is either applied completely or rejected with a reason, and nothing changes.

use ros2_client::{parameters::ParameterType, ParameterValue};
use strum::VariantNames;

use crate::model::{param_specs, ParamValue, Valve, ValveParams};
use crate::model::{ParamKind, PRESETS};

use super::ros_args::{Origin, ParamAssignment};

/// The preset `cargo run` starts on.
pub const DEFAULT_PRESET: &str = "mpye_5_1_8_hf";

/// How the node's time advances.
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
pub enum ClockMode {
    /// Real-time loop on the system clock; stamps are system time.
    Wall,
    /// The node is the time source: publishes `/clock`, runs at `real_time_factor`.
    Sim,
    /// Advances only when a client calls `~/step`; deterministic.
    Lockstep,
}

/// Largest `cpu_dma_latency_us`: one second (the kernel's own default is 2000 s, "no limit").
pub const MAX_CPU_DMA_LATENCY_US: i64 = 1_000_000;

/// Settings of the node shell (not of the valve model).
#[derive(Debug, Clone, PartialEq)]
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
}

/// The whole configuration: valve model parameters and node settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub valve: ValveParams,
    pub node: NodeSettings,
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

/// The node's own parameters (names not in the model's registry).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum NodeParam {
    Preset,
    ClockMode,
    RealTimeFactor,
    CommandTimeout,
    FailsafeVoltage,
    Record,
    RecordDir,
    CpuDmaLatency,
}

impl NodeParam {
    const ALL: [NodeParam; 8] = [
        NodeParam::Preset,
        NodeParam::ClockMode,
        NodeParam::RealTimeFactor,
        NodeParam::CommandTimeout,
        NodeParam::FailsafeVoltage,
        NodeParam::Record,
        NodeParam::RecordDir,
        NodeParam::CpuDmaLatency,
    ];

    fn name(self) -> &'static str {
        match self {
            NodeParam::Preset => "preset",
            NodeParam::ClockMode => "clock_mode",
            NodeParam::RealTimeFactor => "real_time_factor",
            NodeParam::CommandTimeout => "command_timeout",
            NodeParam::FailsafeVoltage => "failsafe_voltage",
            NodeParam::Record => "record",
            NodeParam::RecordDir => "record_dir",
            NodeParam::CpuDmaLatency => "cpu_dma_latency_us",
        }
    }

    fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    fn runtime(self) -> bool {
        matches!(
            self,
            NodeParam::RealTimeFactor | NodeParam::CommandTimeout | NodeParam::FailsafeVoltage
        )
    }

    fn float_range(self) -> Option<(f64, f64)> {
        match self {
            NodeParam::RealTimeFactor => Some((0.0, 1000.0)),
            NodeParam::CommandTimeout => Some((0.0, 3600.0)),
            NodeParam::FailsafeVoltage => Some((0.0, 10.0)),
            _ => None,
        }
    }

    fn int_range(self) -> Option<(i64, i64)> {
        match self {
            NodeParam::CpuDmaLatency => Some((-1, MAX_CPU_DMA_LATENCY_US)),
            _ => None,
        }
    }

    fn choices(self) -> Option<&'static [&'static str]> {
        match self {
            NodeParam::Preset => Some(PRESETS),
            NodeParam::ClockMode => Some(ClockMode::VARIANTS),
            _ => None,
        }
    }

    fn ptype(self) -> ParameterType {
        match self {
            NodeParam::Preset | NodeParam::ClockMode | NodeParam::RecordDir => {
                ParameterType::String
            }
            NodeParam::Record => ParameterType::Bool,
            NodeParam::CpuDmaLatency => ParameterType::Integer,
            _ => ParameterType::Double,
        }
    }

    fn description(self) -> &'static str {
        match self {
            NodeParam::Preset => "valve preset the model parameters start from",
            NodeParam::ClockMode => {
                "wall: real-time loop on the system clock; sim: the node publishes /clock and runs \
                 at real_time_factor; lockstep: advances only through the ~/step service"
            }
            NodeParam::RealTimeFactor => {
                "sim mode: simulated seconds per wall-clock second (0 = as fast as possible), 1"
            }
            NodeParam::CommandTimeout => {
                "watchdog: after this long without a command (simulated time) the setpoint goes \
                 to failsafe_voltage (0 disables), s"
            }
            NodeParam::FailsafeVoltage => "watchdog fail-safe setpoint (5 V = closed centre), V",
            NodeParam::Record => "record the run to MCAP",
            NodeParam::RecordDir => "directory of the MCAP recordings",
            NodeParam::CpuDmaLatency => {
                "wall and sim modes: while the loop runs, the node asks the kernel (PM QoS, \
                 /dev/cpu_dma_latency) to wake CPUs from idle within this many microseconds; \
                 0 keeps idle CPUs out of sleep states (lowest tick jitter, they poll instead), \
                 -1 leaves the system setting alone. Needs root; without it the node warns and \
                 runs on, with more jitter, us"
            }
        }
    }

    fn get(self, s: &NodeSettings) -> ParameterValue {
        match self {
            NodeParam::Preset => ParameterValue::String(s.preset.clone()),
            NodeParam::ClockMode => ParameterValue::String(s.clock_mode.to_string()),
            NodeParam::RealTimeFactor => ParameterValue::Double(s.real_time_factor),
            NodeParam::CommandTimeout => ParameterValue::Double(s.command_timeout),
            NodeParam::FailsafeVoltage => ParameterValue::Double(s.failsafe_voltage),
            NodeParam::Record => ParameterValue::Boolean(s.record),
            NodeParam::RecordDir => ParameterValue::String(s.record_dir.clone()),
            NodeParam::CpuDmaLatency => {
                ParameterValue::Integer(s.cpu_dma_latency_us.map_or(-1, i64::from))
            }
        }
    }

    fn set(self, s: &mut NodeSettings, v: &ParameterValue) -> Result<(), String> {
        let name = self.name();
        if let Some((lo, hi)) = self.float_range() {
            let x = as_f64(name, v)?;
            check_range(name, x, lo, hi)?;
            *match self {
                NodeParam::RealTimeFactor => &mut s.real_time_factor,
                NodeParam::CommandTimeout => &mut s.command_timeout,
                _ => &mut s.failsafe_voltage,
            } = x;
            return Ok(());
        }
        match (self, v) {
            (NodeParam::CpuDmaLatency, ParameterValue::Integer(i)) => {
                let (lo, hi) = self.int_range().unwrap_or_default();
                check_range(name, *i as f64, lo as f64, hi as f64)?;
                s.cpu_dma_latency_us = u32::try_from(*i).ok();
            }
            (NodeParam::Record, ParameterValue::Boolean(b)) => s.record = *b,
            (NodeParam::RecordDir, ParameterValue::String(d)) if !d.is_empty() => {
                s.record_dir = d.clone()
            }
            (NodeParam::ClockMode, ParameterValue::String(m)) => {
                s.clock_mode = m.parse().map_err(|_| not_a_choice(name, m, self))?
            }
            (NodeParam::Preset, ParameterValue::String(p)) => {
                if !PRESETS.contains(&p.as_str()) {
                    return Err(not_a_choice(name, p, self));
                }
                s.preset = p.clone()
            }
            _ => {
                return Err(format!(
                    "parameter `{name}`: {} is not a valid {}",
                    show(v),
                    type_name(self.ptype())
                ))
            }
        }
        Ok(())
    }
}

fn not_a_choice(name: &str, v: &str, p: NodeParam) -> String {
    format!(
        "parameter `{name}` = `{v}` is not one of {}",
        p.choices().unwrap_or_default().join(", ")
    )
}

fn type_name(t: ParameterType) -> &'static str {
    match t {
        ParameterType::Bool => "bool",
        ParameterType::Integer => "integer",
        ParameterType::Double => "double",
        ParameterType::String => "string",
        _ => "value",
    }
}

fn show(v: &ParameterValue) -> String {
    match v {
        ParameterValue::String(s) => format!("string `{s}`"),
        ParameterValue::Double(d) => format!("double {d}"),
        ParameterValue::Integer(i) => format!("integer {i}"),
        ParameterValue::Boolean(b) => format!("bool {b}"),
        other => format!("{other:?}"),
    }
}

/// Doubles accept integers (`ros2 param set ... 600000` sends an integer).
fn as_f64(name: &str, v: &ParameterValue) -> Result<f64, String> {
    match v {
        ParameterValue::Double(d) => Ok(*d),
        ParameterValue::Integer(i) => Ok(*i as f64),
        other => Err(format!(
            "parameter `{name}`: {} is not a number",
            show(other)
        )),
    }
}

fn check_range(name: &str, x: f64, lo: f64, hi: f64) -> Result<(), String> {
    if x.is_finite() && (lo..=hi).contains(&x) {
        Ok(())
    } else {
        Err(format!(
            "parameter `{name}` = {x} is out of range: allowed [{lo}, {hi}]"
        ))
    }
}

fn to_ros(v: ParamValue) -> ParameterValue {
    match v {
        ParamValue::F64(x) => ParameterValue::Double(x),
        ParamValue::I64(i) => ParameterValue::Integer(i),
        ParamValue::Str(s) => ParameterValue::String(s),
    }
}

/// Converts a ROS value to the model's type for parameter `kind`.
fn to_model(name: &str, kind: ParamKind, v: &ParameterValue) -> Result<ParamValue, String> {
    Ok(match (kind, v) {
        (ParamKind::Float { .. }, v) => ParamValue::F64(as_f64(name, v)?),
        (ParamKind::Int { .. }, ParameterValue::Integer(i)) => ParamValue::I64(*i),
        (ParamKind::Choice(_), ParameterValue::String(s)) => ParamValue::Str(s.clone()),
        (kind, v) => {
            return Err(format!(
                "parameter `{name}`: {} does not fit {kind:?}",
                show(v)
            ))
        }
    })
}

impl Config {
    /// The configuration of `preset` with the default node settings.
    fn from_preset(preset: &str) -> Result<Self, String> {
        Ok(Config {
            valve: ValveParams::preset(preset).map_err(|e| e.to_string())?,
            node: NodeSettings {
                preset: preset.to_string(),
                clock_mode: ClockMode::Wall,
                real_time_factor: 1.0,
                command_timeout: 0.0,
                failsafe_voltage: 5.0,
                record: true,
                record_dir: "recordings".to_string(),
                cpu_dma_latency_us: Some(0),
            },
        })
    }

    /// The start-up configuration: the preset named by the last `preset` assignment (default
    /// [`DEFAULT_PRESET`]), then every other assignment in order. Names this node does not have
    /// are errors, except from wildcard params-file sections (shared by many nodes), which are
    /// returned as skipped.
    pub fn from_assignments(
        assignments: &[ParamAssignment],
    ) -> Result<(Self, Vec<ParamAssignment>), String> {
        let preset = assignments
            .iter()
            .rev()
            .find(|a| a.name == NodeParam::Preset.name())
            .map(|a| match &a.value {
                ParameterValue::String(p) => Ok(p.clone()),
                v => Err(format!(
                    "parameter `preset` ({}): {} is not a string",
                    a.origin,
                    show(v)
                )),
            })
            .transpose()?
            .unwrap_or_else(|| DEFAULT_PRESET.to_string());
        let mut config =
            Self::from_preset(&preset).map_err(|e| format!("parameter `preset`: {e}"))?;
        let mut skipped = Vec::new();
        for a in assignments
            .iter()
            .filter(|a| a.name != NodeParam::Preset.name())
        {
            if !Self::has(&a.name) {
                if matches!(a.origin, Origin::WildcardFile(_)) {
                    skipped.push(a.clone());
                    continue;
                }
                return Err(format!("unknown parameter `{}` ({})", a.name, a.origin));
            }
            config = config
                .with(&a.name, &a.value, true)
                .map_err(|e| format!("{e} ({})", a.origin))?;
        }
        config.check_integrable()?;
        Ok((config, skipped))
    }

    /// Every parameter name, sorted.
    pub fn names() -> Vec<String> {
        let mut names: Vec<String> = param_specs()
            .iter()
            .map(|s| s.name.to_string())
            .chain(NodeParam::ALL.iter().map(|p| p.name().to_string()))
            .collect();
        names.sort();
        names
    }

    pub fn has(name: &str) -> bool {
        NodeParam::from_name(name).is_some() || param_specs().iter().any(|s| s.name == name)
    }

    pub fn get(&self, name: &str) -> Option<ParameterValue> {
        match NodeParam::from_name(name) {
            Some(p) => Some(p.get(&self.node)),
            None => self.valve.get(name).ok().map(to_ros),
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
        if let Some(p) = NodeParam::from_name(name) {
            let mut description = p.description().to_string();
            if let Some(c) = p.choices() {
                description.push_str(&format!("; one of: {}", c.join(", ")));
            }
            return Some(Descriptor {
                name: name.to_string(),
                ptype: p.ptype(),
                description: with_mutability(description, p.runtime()),
                additional_constraints: String::new(),
                read_only: !p.runtime(),
                float_range: p.float_range(),
                int_range: p.int_range(),
            });
        }
        let spec = param_specs().iter().find(|s| s.name == name)?;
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
        Some(Descriptor {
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
        })
    }

    /// A copy with `name` set to `value`, validated; `startup` allows read-only parameters.
    pub fn with(&self, name: &str, value: &ParameterValue, startup: bool) -> Result<Self, String> {
        let d = Self::describe(name).ok_or_else(|| format!("unknown parameter `{name}`"))?;
        if d.read_only && !startup {
            return Err(format!(
                "parameter `{name}` is read-only while running; set it at start-up \
                 (-p {name}:=VALUE or --params-file)"
            ));
        }
        let mut next = self.clone();
        match NodeParam::from_name(name) {
            Some(p) => p.set(&mut next.node, value)?,
            None => {
                let spec = param_specs()
                    .iter()
                    .find(|s| s.name == name)
                    .ok_or_else(|| format!("unknown parameter `{name}`"))?;
                let v = to_model(name, spec.kind, value)?;
                next.valve.set(name, &v).map_err(|e| e.to_string())?;
            }
        }
        Ok(next)
    }

    /// A copy with every assignment applied (all or nothing), checked for integrability.
    pub fn with_all(&self, changes: &[(String, ParameterValue)]) -> Result<Self, String> {
        let mut next = self.clone();
        for (name, value) in changes {
            next = next.with(name, value, false)?;
        }
        next.check_integrable()?;
        Ok(next)
    }

    /// The model rejects parameter sets it cannot integrate stably; check before applying.
    pub fn check_integrable(&self) -> Result<(), String> {
        Valve::new(self.valve.clone())
            .map(|_| ())
            .map_err(|e| e.to_string())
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
            let e = c.with(name, &v, true).unwrap_err();
            assert!(e.contains(needle), "{name}: {e}");
        }
        let e = c.with("clock_mode", &ParameterValue::String("sim".into()), false);
        assert!(e.unwrap_err().contains("read-only"));
        let e = Config::from_assignments(&[cli("bogus", ParameterValue::Integer(1))]);
        assert!(e.unwrap_err().contains("bogus"));
    }

    #[test]
    fn atomic_set_is_all_or_nothing() {
        let (c, _) = Config::from_assignments(&[]).unwrap();
        let r = c.with_all(&[
            ("failsafe_voltage".into(), ParameterValue::Double(4.0)),
            ("failsafe_voltage".into(), ParameterValue::Double(40.0)),
        ]);
        assert!(r.is_err());
        let ok = c
            .with_all(&[("command_timeout".into(), ParameterValue::Double(0.5))])
            .unwrap();
        assert_eq!(ok.node.command_timeout, 0.5);
        assert_eq!(c.node.command_timeout, 0.0);
    }

    #[test]
    fn cpu_dma_latency_defaults_to_zero_and_minus_one_means_untouched() {
        let (c, _) = Config::from_assignments(&[]).unwrap();
        assert_eq!(c.node.cpu_dma_latency_us, Some(0));
        let name = "cpu_dma_latency_us";
        let off = c.with(name, &ParameterValue::Integer(-1), true).unwrap();
        assert_eq!(off.node.cpu_dma_latency_us, None);
        assert_eq!(off.get(name), Some(ParameterValue::Integer(-1)));
        let d = Config::describe(name).unwrap();
        assert!(d.read_only && d.int_range == Some((-1, MAX_CPU_DMA_LATENCY_US)));
        assert!(c
            .with(name, &ParameterValue::Integer(10), false)
            .unwrap_err()
            .contains("read-only"));
    }

    #[test]
    fn wildcard_unknowns_are_skipped() {
        let a = ParamAssignment {
            name: "use_sim_time".into(),
            value: ParameterValue::Boolean(false),
            origin: Origin::WildcardFile("x.yaml".into()),
        };
        let (_, skipped) = Config::from_assignments(std::slice::from_ref(&a)).unwrap();
        assert_eq!(skipped, vec![a]);
    }
}
