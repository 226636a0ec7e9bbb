//! A bank's description, validated once: its valves (a name and the parameters of each) and its
//! actuated joints (a name, the valves that drive it, its actuator). The node's parameters
//! (`valves`, `joints`, `elbow.actuator`, `elbow.valves`, ...) and `simulate --terminal`'s file
//! both end in a [`BankSpec`], built by [`BankSpec::new`], so the rules are written here once,
//! each with its own [`SpecError`]:
//!
//! - 1 to [`MAX_VALVES`] valves, each named by a ROS name token ([`is_name_token`]), each name
//!   once; a bank of one valve may leave it unnamed (the node's single-valve mode).
//! - One tick rate: every valve's `rate_hz` is the first's (one loop runs the bank).
//! - A joint's name is a ROS name token, not a valve's and not another joint's.
//! - A joint's valves are valves of the bank, given in the actuator's order (a muscle pair's
//!   flexor first); a valve drives at most one joint.
//! - A valve in `position` mode ([`super::control`]) drives a cylinder or a muscle pair whose
//!   valves are all in `position` mode.
//! - Each actuator takes its valves ([`Actuated::new`]: how many, their chambers, one step,
//!   ranges, stability), its parameters named as [`table`] names them; each valve in no joint
//!   integrates stably on its fixed chambers ([`Valve::new`]).
//!
//! Errors name the valve or joint by its index; each shell says it in its own words (the node
//! by parameter name, the terminal file by field).
//!
//! [`table`]: super::actuator::table

use thiserror::Error;

use super::actuator::{table, Actuated, Actuator, ActuatorError};
use super::params::ControlMode;
use super::params::{ConfigError, ValveParams};
use super::valve::Valve;

/// Most valves of one bank.
pub const MAX_VALVES: usize = 256;

/// Whether `name` is a ROS name token (`[A-Za-z_][A-Za-z0-9_]*`): a valve's or joint's name
/// prefixes its parameters and topics.
pub fn is_name_token(name: &str) -> bool {
    let mut chars = name.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// One valve of a bank.
#[derive(Debug, Clone, PartialEq)]
pub struct ValveSpec {
    /// Empty only for the one valve of a single-valve bank.
    pub name: String,
    pub params: ValveParams,
}

/// One actuated joint of a bank.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSpec {
    /// The name `joint_states` carries.
    pub name: String,
    /// Bank indices of its valves, in the actuator's order.
    pub valves: Vec<usize>,
    pub actuator: Actuator,
}

/// A joint as a shell gives it: its valves by name.
#[derive(Debug, Clone, PartialEq)]
pub struct JointDraft {
    pub name: String,
    pub valves: Vec<String>,
    pub actuator: Actuator,
}

/// A bank that [`BankSpec::new`] accepted.
#[derive(Debug, Clone, PartialEq)]
pub struct BankSpec {
    valves: Vec<ValveSpec>,
    joints: Vec<JointSpec>,
}

/// The rule a bank's description breaks; valves and joints by their index.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SpecError {
    #[error("{count} valves: allowed 1 to {MAX_VALVES}")]
    ValveCount { count: usize },
    #[error("valve {valve}: `{name}` is not a ROS name token ([A-Za-z_][A-Za-z0-9_]*)")]
    ValveName { valve: usize, name: String },
    #[error("valve {valve}: the name `{name}` is given twice")]
    ValveTwice { valve: usize, name: String },
    #[error(
        "valve {valve}: rate_hz = {rate:?} Hz, allowed {first:?} Hz, the first valve's: one \
         loop runs the bank"
    )]
    Rate { valve: usize, rate: f64, first: f64 },
    #[error("joint {joint}: `{name}` is not a ROS name token ([A-Za-z_][A-Za-z0-9_]*)")]
    JointName { joint: usize, name: String },
    #[error("joint {joint}: `{name}` is the name of a valve or of another joint")]
    JointTaken { joint: usize, name: String },
    #[error("joint {joint}: `{name}` names a valve not in the bank")]
    UnknownValve { joint: usize, name: String },
    #[error("joint {joint}: valve `{name}` drives two joints")]
    SharedValve { joint: usize, name: String },
    #[error("joint {joint}: {source}")]
    Actuator { joint: usize, source: ActuatorError },
    #[error("valve {valve}: {source}")]
    Valve { valve: usize, source: ConfigError },
    #[error(
        "valve {valve}: control = position needs a joint that takes a position servo (a \
         cylinder or a muscle pair) with every valve in position mode; {why}"
    )]
    Control { valve: usize, why: &'static str },
}

impl SpecError {
    /// The rule, in a few words (for a shell that names the parameter and value itself).
    pub fn rule(&self) -> &'static str {
        match self {
            SpecError::ValveCount { .. } => "too many valves",
            SpecError::ValveName { .. } | SpecError::JointName { .. } => {
                "a name is not a valid ROS name token"
            }
            SpecError::ValveTwice { .. } => "a name appears twice",
            SpecError::Rate { .. } => {
                "one loop runs the bank: every valve's rate_hz is the first's"
            }
            SpecError::JointTaken { .. } => "a joint has the name of a valve or of another joint",
            SpecError::UnknownValve { .. } => "names a valve not in `valves`",
            SpecError::SharedValve { .. } => "a valve drives two joints",
            SpecError::Actuator { .. } => "the actuator does not take its valves",
            SpecError::Valve { .. } => "the valve does not integrate stably",
            SpecError::Control { .. } => {
                "control = position needs a cylinder or muscle pair with all its valves in position mode"
            }
        }
    }
}

/// Checks the valves' names: 1 to [`MAX_VALVES`], ROS name tokens, each once (a bank of one
/// valve may leave it unnamed).
pub fn check_valve_names<S: AsRef<str>>(names: &[S]) -> Result<(), SpecError> {
    if names.is_empty() || names.len() > MAX_VALVES {
        return Err(SpecError::ValveCount { count: names.len() });
    }
    if let [one] = names {
        if one.as_ref().is_empty() {
            return Ok(());
        }
    }
    for (valve, name) in names.iter().map(AsRef::as_ref).enumerate() {
        let name_of = || name.to_string();
        if !is_name_token(name) {
            return Err(SpecError::ValveName {
                valve,
                name: name_of(),
            });
        }
        if names[..valve].iter().any(|n| n.as_ref() == name) {
            return Err(SpecError::ValveTwice {
                valve,
                name: name_of(),
            });
        }
    }
    Ok(())
}

/// Resolves the joints' valves by name among `valves` (their indices, in each joint's order),
/// checking the joint rules of the module docs but the actuators'.
pub fn resolve_joints<'a, S: AsRef<str>>(
    valves: &[S],
    joints: impl IntoIterator<Item = (&'a str, &'a [String])>,
) -> Result<Vec<Vec<usize>>, SpecError> {
    let mut used = vec![false; valves.len()];
    let mut names: Vec<&str> = Vec::new();
    let mut out = Vec::new();
    for (joint, (name, of)) in joints.into_iter().enumerate() {
        if !is_name_token(name) {
            let name = name.to_string();
            return Err(SpecError::JointName { joint, name });
        }
        if valves.iter().any(|v| v.as_ref() == name) || names.contains(&name) {
            let name = name.to_string();
            return Err(SpecError::JointTaken { joint, name });
        }
        names.push(name);
        let mut indices = Vec::with_capacity(of.len());
        for v in of {
            let name = || v.clone();
            let Some(i) = valves.iter().position(|n| n.as_ref() == v) else {
                return Err(SpecError::UnknownValve {
                    joint,
                    name: name(),
                });
            };
            if std::mem::replace(&mut used[i], true) {
                return Err(SpecError::SharedValve {
                    joint,
                    name: name(),
                });
            }
            indices.push(i);
        }
        out.push(indices);
    }
    Ok(out)
}

/// Whether a valve in control mode `control`, driving `actuator` (`None`: no joint), runs its
/// pressure loop: in `pressure` mode, and in `position` mode on a muscle pair (whose servo sets
/// its valves' pressures; a cylinder's sets the voltage itself).
pub fn runs_pressure_loop(control: ControlMode, actuator: Option<&Actuator>) -> bool {
    match control {
        ControlMode::Voltage => false,
        ControlMode::Pressure => true,
        ControlMode::Position => !matches!(actuator, Some(Actuator::Cylinder(_))),
    }
}

/// The position-mode rule: a valve in `position` mode drives a joint that has a servo
/// (cylinder, muscle pair), and a joint's valves are all in `position` mode or none is.
fn check_control(valves: &[ValveSpec], joints: &[JointSpec]) -> Result<(), SpecError> {
    let position = |v: usize| valves[v].params.control == ControlMode::Position;
    for j in joints {
        let Some(&valve) = j.valves.iter().find(|&&v| position(v)) else {
            continue;
        };
        if let Some(&other) = j.valves.iter().find(|&&v| !position(v)) {
            let why = "another valve of its joint is not";
            return Err(SpecError::Control { valve: other, why });
        }
        if !j.actuator.has_servo() {
            let why = "a single muscle has no position servo (use pressure mode)";
            return Err(SpecError::Control { valve, why });
        }
    }
    let driven = |v: usize| joints.iter().any(|j| j.valves.contains(&v));
    if let Some(valve) = (0..valves.len()).find(|&v| position(v) && !driven(v)) {
        let why = "it drives no joint";
        return Err(SpecError::Control { valve, why });
    }
    Ok(())
}

impl BankSpec {
    /// The bank of `valves` driving `joints`, checked against every rule of the module docs.
    pub fn new(valves: Vec<ValveSpec>, joints: Vec<JointDraft>) -> Result<Self, SpecError> {
        let names: Vec<&str> = valves.iter().map(|v| v.name.as_str()).collect();
        check_valve_names(&names)?;
        let first = valves[0].params.rate_hz;
        if let Some((valve, v)) =
            (valves.iter().enumerate()).find(|(_, v)| v.params.rate_hz != first)
        {
            let rate = v.params.rate_hz;
            return Err(SpecError::Rate { valve, rate, first });
        }
        let drafts = joints
            .iter()
            .map(|j| (j.name.as_str(), j.valves.as_slice()));
        let indices = resolve_joints(&names, drafts)?;
        let joints: Vec<JointSpec> = (joints.into_iter().zip(indices))
            .map(|(j, valves)| JointSpec {
                name: j.name,
                valves,
                actuator: j.actuator,
            })
            .collect();
        let mut driven = vec![false; valves.len()];
        for (joint, j) in joints.iter().enumerate() {
            let params: Vec<ValveParams> =
                j.valves.iter().map(|&v| valves[v].params.clone()).collect();
            Actuated::new(&params, j.actuator).map_err(|e| SpecError::Actuator {
                joint,
                source: table::named(&j.actuator, e),
            })?;
            j.valves.iter().for_each(|&v| driven[v] = true);
        }
        check_control(&valves, &joints)?;
        for (valve, v) in valves.iter().enumerate().filter(|(i, _)| !driven[*i]) {
            Valve::new(v.params.clone()).map_err(|source| SpecError::Valve { valve, source })?;
        }
        Ok(BankSpec { valves, joints })
    }

    /// The valves, in bank order.
    pub fn valves(&self) -> &[ValveSpec] {
        &self.valves
    }

    /// The actuated joints, in order.
    pub fn joints(&self) -> &[JointSpec] {
        &self.joints
    }

    /// Whether joint `joint`'s servo drives its valves: its valves are in `position` mode (all
    /// or none are, [`BankSpec::new`] checks).
    pub fn is_position_controlled(&self, joint: usize) -> bool {
        self.valves[self.joints[joint].valves[0]].params.control == ControlMode::Position
    }

    /// Whether valve `valve` runs its pressure loop ([`runs_pressure_loop`]).
    pub fn runs_pressure_loop(&self, valve: usize) -> bool {
        let joint = self.joints.iter().find(|j| j.valves.contains(&valve));
        runs_pressure_loop(
            self.valves[valve].params.control,
            joint.map(|j| &j.actuator),
        )
    }

    /// The bank's tick rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.valves[0].params.rate_hz
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ParamValue, DEFAULT_PRESET};

    fn valve(name: &str, chambers: i64) -> ValveSpec {
        let mut params = ValveParams::preset(DEFAULT_PRESET).unwrap();
        params.set("chambers", &ParamValue::I64(chambers)).unwrap();
        params.set("substeps", &ParamValue::I64(10)).unwrap();
        ValveSpec {
            name: name.into(),
            params,
        }
    }

    fn pair(name: &str, valves: &[&str]) -> JointDraft {
        JointDraft {
            name: name.into(),
            valves: valves.iter().map(|v| v.to_string()).collect(),
            actuator: table::actuator_of("muscle_pair").unwrap(),
        }
    }

    fn bank(joints: Vec<JointDraft>) -> Result<BankSpec, SpecError> {
        let valves = ["spare", "extensor", "flexor"].map(|n| valve(n, 1));
        BankSpec::new(valves.to_vec(), joints)
    }

    #[test]
    fn a_joint_takes_its_valves_by_name_in_its_own_order() {
        let b = bank(vec![pair("elbow", &["flexor", "extensor"])]).unwrap();
        assert_eq!(b.joints()[0].valves, [2, 1]);
        assert_eq!(b.rate_hz(), b.valves()[0].params.rate_hz);
    }

    #[test]
    fn each_rule_has_its_own_error() {
        let rule = |r: Result<BankSpec, SpecError>| r.unwrap_err().rule();
        let e = |joints| rule(bank(joints));
        assert_eq!(
            e(vec![pair("spare", &["flexor", "extensor"])]),
            SpecError::JointTaken {
                joint: 0,
                name: String::new()
            }
            .rule()
        );
        assert!(matches!(
            bank(vec![pair("9e", &["flexor", "extensor"])]),
            Err(SpecError::JointName { joint: 0, .. })
        ));
        assert!(matches!(
            bank(vec![pair("a", &["flexor", "wrist"])]),
            Err(SpecError::UnknownValve { joint: 0, ref name }) if name == "wrist"
        ));
        assert!(matches!(
            bank(vec![pair("a", &["flexor", "extensor"]), pair("b", &["flexor", "spare"])]),
            Err(SpecError::SharedValve { joint: 1, ref name }) if name == "flexor"
        ));
        assert!(matches!(
            bank(vec![
                pair("a", &["flexor", "extensor"]),
                pair("a", &["spare"])
            ]),
            Err(SpecError::JointTaken { joint: 1, .. })
        ));
        assert!(matches!(
            bank(vec![pair("a", &["flexor"])]),
            Err(SpecError::Actuator { joint: 0, .. })
        ));
        let named =
            |names: &[&str]| BankSpec::new(names.iter().map(|n| valve(n, 1)).collect(), Vec::new());
        assert!(named(&[""]).is_ok(), "a single valve may be unnamed");
        assert!(matches!(
            named(&[]),
            Err(SpecError::ValveCount { count: 0 })
        ));
        assert!(matches!(
            named(&["a", ""]),
            Err(SpecError::ValveName { valve: 1, .. })
        ));
        assert!(matches!(
            named(&["a", "a"]),
            Err(SpecError::ValveTwice { valve: 1, .. })
        ));
        let mut fast = valve("b", 1);
        fast.params.set("rate_hz", &ParamValue::F64(500.0)).unwrap();
        assert!(matches!(
            BankSpec::new(vec![valve("a", 1), fast], Vec::new()),
            Err(SpecError::Rate { valve: 1, .. })
        ));
    }
}
