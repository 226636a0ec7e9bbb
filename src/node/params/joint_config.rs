//! The joints of a configuration from its start-up assignments: the `joints` list, each
//! joint's actuator, preset and valves, checked by the bank's rules.

use ros2_client::{parameters::ParameterType, ParameterValue};

use crate::model::actuator::table::{self as joints, DEFAULT_MUSCLE_PRESET, KINDS, MUSCLE_PRESETS};
use crate::model::spec::{is_name_token, resolve_joints};
use crate::model::{Actuator, JointSpec, SpecError};

use super::super::ros_args::ParamAssignment;
use super::table::{with_mutability, Descriptor};
use super::target::Target;
use super::value::ParamError;
use super::{Config, JOINTS, JOINT_CONTROLS, MAX_VALVES, MUSCLE_PRESET};

/// The names of the last assignment to the list `list` (none: an empty list), validated.
pub(super) fn name_list(
    assignments: &[ParamAssignment],
    list: &str,
) -> Result<Vec<String>, ParamError> {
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
pub(super) fn string_of(
    assignments: &[ParamAssignment],
    name: &str,
) -> Result<Option<String>, ParamError> {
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
pub(super) fn joint_configs(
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

/// The descriptor of a joint parameter of `joints`; an actuator parameter carries the range
/// its actuator checks ([`Actuator::range`]), in the text and as a numeric range.
pub(super) fn joint_descriptor(name: &str, target: Target, joints: &[JointSpec]) -> Descriptor {
    let mut float_range = None;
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
        Target::ActuatorKind(_) => (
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
        Target::JointControl(_) => (
            ParameterType::String,
            format!(
                "what drives the joint: valves (each valve by its own `control`, the default) \
                 or position (its position servo, from joint_commands or a trajectory: each of \
                 its valves' `control` becomes position; a cylinder or muscle pair only); one \
                 of: {}",
                JOINT_CONTROLS.join(", ")
            ),
            false,
        ),
        Target::ActuatorParam(j, p) => {
            float_range = joints[j].actuator.range(p.model);
            let range = float_range.map_or(String::new(), |(min, max)| {
                format!("; range [{min}, {max}]")
            });
            (
                ParameterType::Double,
                format!("{}{range}", p.description),
                p.runtime,
            )
        }
        _ => unreachable!("not a joint parameter"),
    };
    Descriptor {
        name: name.to_string(),
        ptype,
        description: with_mutability(description, runtime),
        additional_constraints: String::new(),
        read_only: !runtime,
        float_range,
        int_range: None,
    }
}
