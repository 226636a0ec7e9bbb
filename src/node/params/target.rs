//! What a parameter name denotes in a configuration: the node-wide settings, a valve's shell
//! or model parameter, a joint's actuator and its parameters (prefixed in a terminal).

use crate::model::actuator::table::{self as joints, ActuatorParam};
use crate::model::{param_spec, ParamSpec};

use super::table::{node_param, shell_param, NodeParam};
use super::{Config, NodeSettings, ValveSettings, JOINTS, MUSCLE_PRESET, TERMINAL_WIDE, VALVES};

/// Which valves a valve parameter addresses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Valves {
    One(usize),
    /// `rate_hz` and `substeps` of a terminal.
    All,
}

/// What a parameter name denotes in a configuration.
#[derive(Clone, Copy)]
pub(super) enum Target {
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
    ActuatorKind(usize),
    /// A terminal joint's `valves`.
    JointValves(usize),
    /// A single muscle's `muscle_preset`.
    MusclePreset(usize),
    /// A parameter of a joint's actuator.
    ActuatorParam(usize, &'static ActuatorParam),
    /// A terminal joint's `control` (alias of its valves' `control`, [`super::JOINT_CONTROLS`]).
    JointControl(usize),
}

impl Config {
    pub(super) fn target(&self, name: &str) -> Option<Target> {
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
    pub(super) fn joint_target(&self, j: usize, name: &str) -> Option<Target> {
        let terminal = self.terminal();
        match name {
            "actuator" => Some(Target::ActuatorKind(j)),
            "joint" if !terminal => Some(Target::JointName),
            "valves" if terminal => Some(Target::JointValves(j)),
            "control" if terminal => Some(Target::JointControl(j)),
            MUSCLE_PRESET => joints::muscle_preset(&self.joints.get(j)?.actuator)
                .map(|_| Target::MusclePreset(j)),
            _ => joints::param(&self.joints.get(j)?.actuator, name)
                .map(|p| Target::ActuatorParam(j, p)),
        }
    }
}
