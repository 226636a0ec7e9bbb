//! The `valve_sim` metadata records: everything replay needs to re-run a recording, and the
//! final record with what the recorder wrote and dropped.
//!
//! Values are text. Floats are written with Rust's shortest round-trip formatting (`{:?}`) and
//! read back with `str::parse`, which is exact: the parameters replay uses are bit-identical to
//! the ones the run used.

use std::collections::BTreeMap;

use crate::model::actuator::table;
use crate::model::params::ParamKind;
use crate::model::spec::is_name_token;
use crate::model::{
    param_specs, Actuator, ConfigError, ControlMode, JointSpec, ParamValue, ValveParams,
};

use super::topics::{Role, TerminalTopicNames, TopicNames};
use super::Error;

/// Name of the metadata record written at the start of a recording.
pub const RUN_METADATA: &str = "valve_sim";
/// Name of the metadata record written when a recording is finalized.
pub const FINAL_METADATA: &str = "valve_sim.final";
/// Version of the layout described in docs/recording-format.md, of a single valve's recording
/// (unchanged since the first release).
pub const FORMAT_VERSION: &str = "1";
/// Version of a valve terminal's recording: [`FORMAT_VERSION`] plus the valve list, per-valve
/// keys `valve.<name>.*` and the terminal-wide topics (docs/recording-format.md, "Valve terminals in a recording").
pub const TERMINAL_FORMAT_VERSION: &str = "2";

/// Version of a recording with actuated joints (docs/actuators.md): the layout of
/// [`FORMAT_VERSION`] (one valve) or [`TERMINAL_FORMAT_VERSION`] (`valves` present) plus the
/// joint list `joints`, their topic `topic.joint_states` and per joint `joint.<name>.actuator`,
/// `.valves` and `.param.<parameter>`. Readers of versions 1 and 2 cannot re-simulate the
/// joints, so they refuse it rather than report a false divergence.
pub const JOINTS_FORMAT_VERSION: &str = "3";

/// Prefix of the keys of an actuated joint: `joint.<name>.actuator`, `.valves`, and each
/// actuator parameter `.param.<name>` (docs/actuators.md). Recordings of versions 1 and 2
/// made before replay re-simulated joints hold them as `extra.joint.<name>.*`.
pub const JOINT_KEY: &str = "joint.";

/// One actuated joint of a run: its actuator kind (`cylinder`, `muscle_pair`, ...), the valves
/// driving it (indices in [`RunInfo::valves`], in the actuator's order) and every actuator
/// parameter by its ROS name (unprefixed), exact.
#[derive(Debug, Clone, PartialEq)]
pub struct JointRun {
    pub name: String,
    pub actuator: String,
    /// The actuator's preset where its kind has several sizes that no float parameter sets (a
    /// single muscle's `muscle_preset`): `joint.<name>.preset`.
    pub preset: Option<String>,
    pub valves: Vec<usize>,
    pub params: Vec<(String, f64)>,
}

/// The actuated joints of a run and the topic of their `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq)]
pub struct Joints {
    pub topic: String,
    /// In the order of the message's entries.
    pub joints: Vec<JointRun>,
}

/// One valve of a run: its name (empty for the single valve of a run without `valves`), its
/// parameters and its topics.
#[derive(Debug, Clone, PartialEq)]
pub struct ValveRun {
    pub name: String,
    pub params: ValveParams,
    pub topics: TopicNames,
}

/// What produced a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// `node` or `simulate`.
    pub source: String,
    pub node_name: String,
    pub namespace: String,
    /// `wall`, `sim`, `lockstep` (node) or `simulate`.
    pub clock_mode: String,
    /// The valves, in the order of the node's `valves` parameter. A run without `valves` has
    /// exactly one, with an empty name, and [`Self::terminal`] `None`: its file is a single
    /// valve's recording, byte for byte the format of [`FORMAT_VERSION`].
    pub valves: Vec<ValveRun>,
    /// A valve terminal's terminal-wide topics (`None` for a single valve).
    pub terminal: Option<TerminalTopicNames>,
    /// The actuated joints (`None`: every valve on its fixed chambers).
    pub joints: Option<Joints>,
    /// Anything else worth keeping (real_time_factor, input profile, watchdog, ...).
    pub extra: BTreeMap<String, String>,
}

/// Text form of a parameter value (exact for floats).
pub fn value_text(v: &ParamValue) -> String {
    match v {
        ParamValue::F64(x) => format!("{x:?}"),
        ParamValue::I64(i) => i.to_string(),
        ParamValue::Str(s) => s.clone(),
    }
}

/// Parse the text form of parameter `name` by its registered kind.
pub fn parse_value(name: &str, text: &str) -> Result<ParamValue, ConfigError> {
    let spec = param_specs()
        .iter()
        .find(|s| s.name == name)
        .ok_or_else(|| ConfigError::Unknown(name.to_string()))?;
    let err = |expected: &str| ConfigError::Parse {
        name: name.to_string(),
        value: text.to_string(),
        expected: expected.to_string(),
    };
    Ok(match spec.kind {
        ParamKind::Float { .. } => ParamValue::F64(text.parse().map_err(|_| err("a float"))?),
        ParamKind::Int { .. } => ParamValue::I64(text.parse().map_err(|_| err("an integer"))?),
        ParamKind::Choice(_) => ParamValue::Str(text.to_string()),
    })
}

/// Every registered parameter of `p` with its value.
pub fn param_values(p: &ValveParams) -> Vec<(&'static str, ParamValue)> {
    param_specs()
        .iter()
        .filter_map(|s| p.get(s.name).ok().map(|v| (s.name, v)))
        .collect()
}

/// Rebuild a parameter set: the preset, then each value. Values are applied in passes so that
/// cross-field checks (exhaust <= supply) never reject a valid final set because of the order.
pub fn rebuild_params(
    preset: &str,
    values: &[(String, ParamValue)],
) -> Result<ValveParams, ConfigError> {
    let mut p = ValveParams::preset(preset)?;
    let mut pending: Vec<&(String, ParamValue)> = values.iter().collect();
    while !pending.is_empty() {
        let before = pending.len();
        let mut last_err = None;
        pending.retain(|(name, v)| match p.set(name, v) {
            Ok(()) => false,
            Err(e) => {
                last_err = Some(e);
                true
            }
        });
        if pending.len() == before {
            return Err(last_err.expect("a value failed"));
        }
    }
    Ok(p)
}

/// The run metadata of actuated `joints` (`None` for none), on topic `topic`: each joint's
/// actuator by its kind, preset and parameters as the model's table names them
/// ([`crate::model::actuator::table`]), from which replay rebuilds it.
pub fn joint_runs<'a>(
    joints: impl IntoIterator<Item = &'a JointSpec>,
    topic: &str,
) -> Option<Joints> {
    let joints: Vec<JointRun> = joints
        .into_iter()
        .map(|j| JointRun {
            name: j.name.clone(),
            actuator: j.actuator.name().to_string(),
            preset: table::muscle_preset(&j.actuator).map(str::to_string),
            valves: j.valves.clone(),
            params: joint_params(&j.actuator),
        })
        .collect();
    (!joints.is_empty()).then(|| Joints {
        topic: topic.to_string(),
        joints,
    })
}

/// Every parameter of `actuator` by its ROS name (unprefixed), exact: a [`JointRun`]'s
/// `params`.
pub fn joint_params(actuator: &Actuator) -> Vec<(String, f64)> {
    table::params_of(actuator)
        .map(|p| (p.name.to_string(), (p.get)(actuator).unwrap_or(f64::NAN)))
        .collect()
}

/// Check a valve name of a terminal: a ROS name token (`[A-Za-z_][A-Za-z0-9_]*`), since it
/// prefixes the valve's parameters and topics.
pub fn check_valve_name(name: &str) -> Result<(), Error> {
    if is_name_token(name) {
        return Ok(());
    }
    Err(Error::ValveName {
        name: name.to_string(),
        reason: "a name is a ROS name token ([A-Za-z_][A-Za-z0-9_]*)",
    })
}

/// Write one valve's keys under `prefix` (empty for a single valve).
fn put_valve(m: &mut BTreeMap<String, String>, prefix: &str, v: &ValveRun) {
    let mut put = |k: &str, val: String| {
        m.insert(format!("{prefix}{k}"), val);
    };
    put("preset", v.params.preset.clone());
    put("flow_model", v.params.flow_model.to_string());
    for (name, val) in param_values(&v.params) {
        put(&format!("param.{name}"), value_text(&val));
    }
    for role in Role::ALL {
        put(&format!("topic.{}", role.key()), v.topics.get(role).into());
    }
}

/// Read one valve's keys under `prefix`.
fn get_valve(m: &BTreeMap<String, String>, prefix: &str, name: &str) -> Result<ValveRun, Error> {
    let get = |k: &str| {
        let k = format!("{prefix}{k}");
        m.get(&k).cloned().ok_or(Error::MetaMissing(k))
    };
    let param_prefix = format!("{prefix}param.");
    let values: Vec<(String, ParamValue)> = m
        .iter()
        .filter_map(|(k, v)| k.strip_prefix(param_prefix.as_str()).map(|n| (n, v)))
        .map(|(n, v)| Ok((n.to_string(), parse_value(n, v)?)))
        .collect::<Result<_, ConfigError>>()?;
    let params = rebuild_params(&get("preset")?, &values)?;
    let topic = |role: Role| get(&format!("topic.{}", role.key()));
    let topics = TopicNames {
        command: topic(Role::Command)?,
        spool_position: topic(Role::SpoolPosition)?,
        mass_flow: topic(Role::MassFlow)?,
        chamber_pressure: topic(Role::ChamberPressure)?,
        state: topic(Role::State)?,
        schedule: topic(Role::Schedule)?,
    };
    Ok(ValveRun {
        name: name.to_string(),
        params,
        topics,
    })
}

/// Write the joints' keys; `names` are the run's valve names.
fn put_joints(m: &mut BTreeMap<String, String>, j: &Joints, names: &[&str]) {
    let list: Vec<&str> = j.joints.iter().map(|j| j.name.as_str()).collect();
    m.insert("joints".into(), list.join(","));
    m.insert("topic.joint_states".into(), j.topic.clone());
    for joint in &j.joints {
        let mut put = |k: &str, val: String| {
            m.insert(format!("{JOINT_KEY}{}.{k}", joint.name), val);
        };
        put("actuator", joint.actuator.clone());
        if let Some(preset) = &joint.preset {
            put("preset", preset.clone());
        }
        let valves: Vec<&str> = joint.valves.iter().map(|&v| names[v]).collect();
        put("valves", valves.join(","));
        for (name, value) in &joint.params {
            put(&format!("param.{name}"), format!("{value:?}"));
        }
    }
}

/// Read the joints' keys of a run of `valves`.
fn get_joints(m: &BTreeMap<String, String>, valves: &[ValveRun]) -> Result<Joints, Error> {
    let get = |k: &str| m.get(k).cloned().ok_or(Error::MetaMissing(k.to_string()));
    let mut joints = Vec::new();
    for name in get("joints")?.split(',') {
        let prefix = format!("{JOINT_KEY}{name}.");
        let key = |k: &str| get(&format!("{prefix}{k}"));
        let bad = |reason: String| Error::Joint {
            joint: name.to_string(),
            reason,
        };
        let valve_list = key("valves")?;
        let indices = valve_list
            .split(',')
            .map(|v| {
                let at = valves.iter().position(|w| w.name == v);
                at.ok_or_else(|| {
                    bad(format!(
                        "`{v}` in `{prefix}valves` is not a valve of the run"
                    ))
                })
            })
            .collect::<Result<_, _>>()?;
        let param_prefix = format!("{prefix}param.");
        let params = m
            .iter()
            .filter_map(|(k, v)| Some((k.strip_prefix(param_prefix.as_str())?, v)))
            .map(|(k, v)| match v.parse::<f64>() {
                Ok(x) => Ok((k.to_string(), x)),
                Err(_) => Err(bad(format!("`{param_prefix}{k}` = `{v}` is not a float"))),
            })
            .collect::<Result<_, _>>()?;
        joints.push(JointRun {
            name: name.to_string(),
            actuator: key("actuator")?,
            preset: key("preset").ok(),
            valves: indices,
            params,
        });
    }
    Ok(Joints {
        topic: get("topic.joint_states")?,
        joints,
    })
}

impl RunInfo {
    /// A run of `valve_sim simulate`: no node, so the default node name, namespace and topic
    /// names, and the simulated clock. `extra` holds the run's inputs (profile, duration).
    pub fn simulate(params: ValveParams, extra: BTreeMap<String, String>) -> Self {
        let valve = ValveRun {
            name: String::new(),
            params,
            topics: TopicNames::default(),
        };
        Self::simulated(vec![valve], None, extra)
    }

    fn simulated(
        valves: Vec<ValveRun>,
        terminal: Option<TerminalTopicNames>,
        extra: BTreeMap<String, String>,
    ) -> Self {
        RunInfo {
            source: "simulate".into(),
            node_name: "valve_sim".into(),
            namespace: "/".into(),
            clock_mode: "simulate".into(),
            valves,
            terminal,
            joints: None,
            extra,
        }
    }

    /// A valve terminal run of `valve_sim simulate`: as [`Self::simulate`], one named valve
    /// each, with the topic names a node `valve_sim` in `/` would use.
    pub fn simulate_terminal(
        valves: Vec<(String, ValveParams)>,
        extra: BTreeMap<String, String>,
    ) -> Self {
        let valves = valves
            .into_iter()
            .map(|(name, params)| ValveRun {
                topics: TopicNames::for_valve("/", "valve_sim", &name),
                name,
                params,
            })
            .collect();
        Self::simulated(valves, Some(TerminalTopicNames::for_node("/")), extra)
    }

    /// The single valve of a run without `valves` (or a terminal's first valve).
    pub fn valve(&self) -> &ValveRun {
        &self.valves[0]
    }

    /// Whether the run is a valve terminal's (the node had `valves`).
    pub fn is_terminal(&self) -> bool {
        self.terminal.is_some()
    }

    /// Check the valve list: exactly one unnamed valve without a terminal; with one, at least
    /// one valve, each named by a ROS name token, no name twice.
    pub fn validate(&self) -> Result<(), Error> {
        if !self.is_terminal() {
            return match self.valves.as_slice() {
                [v] if v.name.is_empty() => self.validate_joints(),
                _ => Err(Error::ValveName {
                    name: self.names().join(","),
                    reason: "a run without a terminal has one unnamed valve",
                }),
            };
        }
        if self.valves.is_empty() {
            return Err(Error::ValveName {
                name: String::new(),
                reason: "a terminal has at least one valve",
            });
        }
        for (i, v) in self.valves.iter().enumerate() {
            check_valve_name(&v.name)?;
            if self.valves[..i].iter().any(|w| w.name == v.name) {
                return Err(Error::ValveName {
                    name: v.name.clone(),
                    reason: "each valve name appears once",
                });
            }
        }
        self.validate_joints()
    }

    /// The joints a recording of version 1 or 2 names in `extra.joint.<name>.actuator`
    /// (before replay re-simulated joints), sorted: such a run cannot be re-simulated.
    pub fn legacy_joints(&self) -> Vec<&str> {
        (self.extra.keys())
            .filter_map(|k| k.strip_prefix(JOINT_KEY)?.strip_suffix(".actuator"))
            .collect()
    }

    /// The actuated joints (none without).
    pub fn joint_list(&self) -> &[JointRun] {
        self.joints.as_ref().map_or(&[], |j| j.joints.as_slice())
    }

    /// Check the joints: each named by a ROS name token, no name twice, each valve index in
    /// range and in at most one joint.
    fn validate_joints(&self) -> Result<(), Error> {
        let joints = self.joint_list();
        for (i, j) in joints.iter().enumerate() {
            check_valve_name(&j.name)?;
            let bad = |reason| Error::Joint {
                joint: j.name.clone(),
                reason,
            };
            if joints[..i].iter().any(|k| k.name == j.name) {
                return Err(bad("each joint name appears once".into()));
            }
            for &v in &j.valves {
                if v >= self.valves.len() {
                    return Err(bad(format!("valve index {v} is not a valve of the run")));
                }
                if joints[..i].iter().any(|k| k.valves.contains(&v)) {
                    return Err(bad(format!(
                        "valve `{}` drives two joints",
                        self.valves[v].name
                    )));
                }
            }
        }
        Ok(())
    }

    /// Whether a loop drives a valve of the run (a valve's `control` is not `voltage`): its
    /// file records the pressure setpoints and joint targets ([`Self::setpoint_topic`]).
    pub fn has_loops(&self) -> bool {
        (self.valves.iter()).any(|v| v.params.control != ControlMode::Voltage)
    }

    /// The channel of a run's pressure setpoints and joint targets
    /// (`valve_sim_msgs/msg/SetpointEvent`), in the node's private namespace:
    /// `<ns>/<node>/setpoint_schedule`.
    pub fn setpoint_topic(&self) -> String {
        let base = self.namespace.trim_end_matches('/');
        format!("{base}/{}/setpoint_schedule", self.node_name)
    }

    /// The valves' names, in order.
    pub fn names(&self) -> Vec<&str> {
        self.valves.iter().map(|v| v.name.as_str()).collect()
    }

    /// The `valve_sim` metadata record.
    pub fn to_metadata(&self, start_time_ns: i64) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        let mut put = |k: &str, v: String| {
            m.insert(k.to_string(), v);
        };
        let version = match (&self.joints, &self.terminal) {
            (Some(_), _) => JOINTS_FORMAT_VERSION,
            (None, None) => FORMAT_VERSION,
            (None, Some(_)) => TERMINAL_FORMAT_VERSION,
        };
        put("format_version", version.into());
        put("program", "valve_sim".into());
        put("program_version", env!("CARGO_PKG_VERSION").into());
        put("model_version", crate::model::MODEL_VERSION.to_string());
        put("ros_distro", ros_distro().into());
        put("source", self.source.clone());
        put("node_name", self.node_name.clone());
        put("namespace", self.namespace.clone());
        put("clock_mode", self.clock_mode.clone());
        // One loop: the first valve's rate and substeps are the terminal's.
        put("rate_hz", format!("{:?}", self.valve().params.rate_hz));
        put("substeps", self.valve().params.substeps.to_string());
        put("start_time_ns", start_time_ns.to_string());
        for (k, v) in &self.extra {
            put(&format!("extra.{k}"), v.clone());
        }
        match &self.terminal {
            None => put_valve(&mut m, "", self.valve()),
            Some(t) => {
                m.insert("valves".into(), self.names().join(","));
                m.insert("topic.states".into(), t.states.clone());
                m.insert("topic.command_voltages".into(), t.command_voltages.clone());
                for v in &self.valves {
                    put_valve(&mut m, &format!("valve.{}.", v.name), v);
                }
            }
        }
        if let Some(j) = &self.joints {
            put_joints(&mut m, j, &self.names());
        }
        m
    }

    /// Parse a `valve_sim` metadata record.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self, Error> {
        let get = |k: &str| m.get(k).cloned().ok_or(Error::MetaMissing(k.to_string()));
        let version = get("format_version")?;
        let terminal_keys = version == TERMINAL_FORMAT_VERSION
            || (version == JOINTS_FORMAT_VERSION && m.contains_key("valves"));
        let (valves, terminal) = match version.as_str() {
            FORMAT_VERSION | JOINTS_FORMAT_VERSION if !terminal_keys => {
                (vec![get_valve(m, "", "")?], None)
            }
            TERMINAL_FORMAT_VERSION | JOINTS_FORMAT_VERSION => {
                let valves = get("valves")?
                    .split(',')
                    .map(|name| get_valve(m, &format!("valve.{name}."), name))
                    .collect::<Result<_, _>>()?;
                let terminal = TerminalTopicNames {
                    states: get("topic.states")?,
                    command_voltages: get("topic.command_voltages")?,
                };
                (valves, Some(terminal))
            }
            _ => return Err(Error::MetaVersion(version)),
        };
        let extra = m
            .iter()
            .filter_map(|(k, v)| k.strip_prefix("extra.").map(|k| (k.to_string(), v.clone())))
            .collect();
        let joints = match version == JOINTS_FORMAT_VERSION {
            true => Some(get_joints(m, &valves)?),
            false => None,
        };
        let info = RunInfo {
            source: get("source")?,
            node_name: get("node_name")?,
            namespace: get("namespace")?,
            clock_mode: get("clock_mode")?,
            valves,
            terminal,
            joints,
            extra,
        };
        info.validate()?;
        Ok(info)
    }
}

/// The ROS distro this binary was built for.
pub fn ros_distro() -> &'static str {
    if cfg!(feature = "humble") {
        "humble"
    } else if cfg!(feature = "jazzy") {
        "jazzy"
    } else {
        "kilted"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info() -> RunInfo {
        let mut params = ValveParams::preset("mpye_5_1_8_hf").unwrap();
        params
            .set("supply_pressure", &ParamValue::F64(600_000.1 + 1e-9))
            .unwrap();
        params.set("substeps", &ParamValue::I64(7)).unwrap();
        RunInfo {
            source: "node".into(),
            node_name: "v".into(),
            namespace: "/ns".into(),
            clock_mode: "sim".into(),
            valves: vec![ValveRun {
                name: String::new(),
                params,
                topics: TopicNames::for_node("/ns", "v"),
            }],
            terminal: None,
            joints: None,
            extra: BTreeMap::from([("real_time_factor".into(), "2.0".into())]),
        }
    }

    fn terminal() -> RunInfo {
        let mut flexor = ValveParams::preset("mpye_5_1_8_hf").unwrap();
        flexor
            .set("supply_pressure", &ParamValue::F64(5.5e5 + 1e-9))
            .unwrap();
        let extensor = ValveParams::preset("mpye_5_1_4").unwrap();
        RunInfo::simulate_terminal(
            vec![("flexor".into(), flexor), ("extensor".into(), extensor)],
            BTreeMap::new(),
        )
    }

    #[test]
    fn joints_of_a_version_2_run_are_named_by_their_extra_actuator_keys() {
        let mut run = info();
        assert!(run.legacy_joints().is_empty());
        for (k, v) in [
            ("joint.z.actuator", "cylinder"),
            ("joint.z.bore", "0.025"),
            ("joint.elbow.actuator", "muscle_pair"),
            ("z.actuator", "cylinder"),
        ] {
            run.extra.insert(k.into(), v.into());
        }
        let back = RunInfo::from_metadata(&run.to_metadata(0)).unwrap();
        assert_eq!(back.legacy_joints(), ["elbow", "z"]);
        assert!(back.joints.is_none());
    }

    fn joint(name: &str, actuator: &str, valves: Vec<usize>) -> JointRun {
        JointRun {
            name: name.into(),
            actuator: actuator.into(),
            preset: (actuator == "muscle").then(|| "dmsp_40".into()),
            valves,
            // By name, as a metadata record (a key map) gives them back.
            params: vec![("bore".into(), 0.025), ("load_force".into(), 0.1 + 0.2)],
        }
    }

    #[test]
    fn joints_round_trip_exactly_with_version_3_single_and_terminal() {
        let mut single = info();
        single.joints = Some(Joints {
            topic: "/ns/joint_states".into(),
            joints: vec![joint("z", "cylinder", vec![0])],
        });
        let m = single.to_metadata(0);
        assert_eq!(m["format_version"], JOINTS_FORMAT_VERSION);
        assert_eq!(m["joint.z.valves"], "");
        assert_eq!(m["joint.z.param.load_force"], "0.30000000000000004");
        assert!(!m.contains_key("joint.z.preset"));
        assert_eq!(RunInfo::from_metadata(&m).unwrap(), single);
        // A single muscle's size (no float parameter sets it) comes back too.
        single.joints.as_mut().unwrap().joints = vec![joint("lift", "muscle", vec![0])];
        let m = single.to_metadata(0);
        assert_eq!(m["joint.lift.preset"], "dmsp_40");
        assert_eq!(RunInfo::from_metadata(&m).unwrap(), single);
        let mut t = terminal();
        t.joints = Some(Joints {
            topic: "/joint_states".into(),
            joints: vec![joint("elbow", "muscle_pair", vec![1, 0])],
        });
        let m = t.to_metadata(0);
        assert_eq!(m["joints"], "elbow");
        assert_eq!(m["joint.elbow.valves"], "extensor,flexor");
        assert_eq!(RunInfo::from_metadata(&m).unwrap(), t);
    }

    #[test]
    fn a_joint_on_a_missing_or_shared_valve_is_refused_naming_it() {
        let mut t = terminal();
        let shared = vec![
            joint("a", "cylinder", vec![0]),
            joint("b", "cylinder", vec![0]),
        ];
        t.joints = Some(Joints {
            topic: "/joint_states".into(),
            joints: shared,
        });
        let e = t.validate().unwrap_err().to_string();
        assert!(e.contains("`b`") && e.contains("flexor"), "{e}");
        let mut m = t.to_metadata(0);
        m.insert("joint.b.valves".into(), "wrist".into());
        let e = RunInfo::from_metadata(&m).unwrap_err().to_string();
        assert!(e.contains("wrist") && e.contains("joint `b`"), "{e}");
    }

    #[test]
    fn metadata_round_trip_is_exact() {
        let i = info();
        let m = i.to_metadata(42);
        assert_eq!(m["start_time_ns"], "42");
        assert_eq!(m["preset"], "mpye_5_1_8_hf");
        let back = RunInfo::from_metadata(&m).unwrap();
        assert_eq!(back, i);
        assert_eq!(
            back.valve().params.supply_pressure.to_bits(),
            i.valve().params.supply_pressure.to_bits()
        );
    }

    #[test]
    fn a_terminal_round_trips_with_every_valve_and_version_2() {
        let t = terminal();
        let m = t.to_metadata(7);
        assert_eq!(m["format_version"], TERMINAL_FORMAT_VERSION);
        assert_eq!(m["valves"], "flexor,extensor");
        assert_eq!(m["valve.extensor.preset"], "mpye_5_1_4");
        assert_eq!(m["valve.flexor.topic.state"], "/flexor/state");
        assert_eq!(
            m["valve.flexor.topic.replay_schedule"],
            "/valve_sim/flexor/replay_schedule"
        );
        assert_eq!(m["topic.states"], "/states");
        assert!(!m.contains_key("preset") && !m.contains_key("param.substeps"));
        let back = RunInfo::from_metadata(&m).unwrap();
        assert_eq!(back, t);
        assert_eq!(back.names(), ["flexor", "extensor"]);
    }

    #[test]
    fn a_single_valve_record_has_no_terminal_keys() {
        let m = info().to_metadata(0);
        assert_eq!(m["format_version"], FORMAT_VERSION);
        assert!(m
            .keys()
            .all(|k| !k.starts_with("valve") && k != "topic.states"));
    }

    #[test]
    fn valve_names_are_checked() {
        for (names, bad) in [
            (vec!["a", "a"], "a"),
            (vec!["ok", "9lives"], "9lives"),
            (vec!["x.y"], "x.y"),
            (vec![""], ""),
        ] {
            let mut t = terminal();
            t.valves = names
                .iter()
                .map(|n| ValveRun {
                    name: n.to_string(),
                    ..t.valves[0].clone()
                })
                .collect();
            let e = t.validate().unwrap_err();
            assert!(
                matches!(&e, Error::ValveName { name, .. } if name == bad),
                "{names:?}: {e}"
            );
        }
        let mut single = info();
        single.valves[0].name = "named".into();
        assert!(single.validate().is_err());
    }

    #[test]
    fn metadata_errors_name_the_problem() {
        let mut m = info().to_metadata(0);
        m.insert("param.substeps".into(), "many".into());
        let e = RunInfo::from_metadata(&m).unwrap_err().to_string();
        assert!(e.contains("substeps") && e.contains("many"), "{e}");
        m.insert("param.substeps".into(), "7".into());
        m.remove("preset");
        let e = RunInfo::from_metadata(&m).unwrap_err().to_string();
        assert!(e.contains("preset"), "{e}");
        m.insert("format_version".into(), "99".into());
        assert!(matches!(
            RunInfo::from_metadata(&m),
            Err(Error::MetaVersion(_))
        ));
    }

    #[test]
    fn rebuild_applies_values_in_any_order() {
        // Lower the supply below the preset's exhaust... only valid once exhaust is lowered too.
        let values = vec![
            ("supply_pressure".to_string(), ParamValue::F64(9.0e4)),
            ("exhaust_pressure".to_string(), ParamValue::F64(5.0e4)),
        ];
        let p = rebuild_params("mpye_5_1_8_hf", &values).unwrap();
        assert_eq!(p.supply_pressure, 9.0e4);
        assert_eq!(p.exhaust_pressure, 5.0e4);
    }
}
