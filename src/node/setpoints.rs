//! The node's closed-loop setpoint inputs: the subscriptions of the pressure setpoints and
//! joint targets, and the tasks that hand them to the loop. Only what some valve or joint takes
//! is subscribed: `pressure_setpoint` (single valve) or each `<valve>/pressure_setpoint` and
//! `pressure_setpoints` (terminal) for valves in `pressure` mode, `joint_commands` when a joint
//! is in `position` mode; a node whose valves all take volts has none of them.
//!
//! The subscriptions are best effort (keep-last 10), as `command_voltage`'s: they match a
//! reliable publisher (of any depth) and a best-effort one alike.

use std::sync::mpsc::SyncSender;

use ros2_client::{Node, Subscription};

use crate::model::ControlMode;
use crate::msgs::{Float64, Float64MultiArray, JointState};

use super::diagnostics::ShellCounters;
use super::params::Config;
use super::rt::{self, Control};
use super::topics::SetpointTopics;
use super::{command_subscription, Error};

/// The setpoint subscriptions of a node (module docs).
pub(super) struct SetpointInputs {
    /// Each valve in `pressure` mode and its `pressure_setpoint`.
    pressure: Vec<(usize, Subscription<Float64>)>,
    /// A terminal with a valve in `pressure` mode: `pressure_setpoints`.
    pressure_array: Option<Subscription<Float64MultiArray>>,
    /// With a joint in `position` mode: `joint_commands`, and the actuated joints' names.
    joint_commands: Option<(Subscription<JointState>, Vec<String>)>,
    /// The topics subscribed, with their types, for the start-up log.
    subscribed: Vec<String>,
}

impl SetpointInputs {
    /// Subscribes what `config`'s valves and joints take, on `topics`.
    pub(super) fn create(
        node: &mut Node,
        topics: &SetpointTopics,
        config: &Config,
    ) -> Result<Self, Error> {
        let control = |v: usize| config.valves[v].params.control;
        let pressure_valves: Vec<usize> = (0..config.valves.len())
            .filter(|&v| control(v) == ControlMode::Pressure)
            .collect();
        let mut subscribed = Vec::new();
        let mut pressure = Vec::new();
        for &v in &pressure_valves {
            let t = &topics.pressure[v];
            pressure.push((v, command_subscription(node, t, "std_msgs", "Float64")?));
            subscribed.push(format!("{t} (std_msgs/Float64, Pa)"));
        }
        let pressure_array = match (&topics.pressure_array, pressure_valves.is_empty()) {
            (Some(t), false) => {
                subscribed.push(format!("{t} (std_msgs/Float64MultiArray, Pa per valve)"));
                Some(command_subscription(
                    node,
                    t,
                    "std_msgs",
                    "Float64MultiArray",
                )?)
            }
            _ => None,
        };
        let position = config
            .actuated()
            .any(|j| control(j.valves[0]) == ControlMode::Position);
        let joint_commands = match position {
            true => {
                let t = &topics.joint_commands;
                let sub = command_subscription(node, t, "sensor_msgs", "JointState")?;
                subscribed.push(format!("{t} (sensor_msgs/JointState, targets)"));
                Some((sub, config.actuated_names()))
            }
            false => None,
        };
        Ok(SetpointInputs {
            pressure,
            pressure_array,
            joint_commands,
            subscribed,
        })
    }

    /// The start-up line of the setpoint topics subscribed (`None`: none).
    pub(super) fn summary(&self) -> Option<String> {
        (!self.subscribed.is_empty())
            .then(|| format!("setpoints: subscribes {}", self.subscribed.join(", ")))
    }

    /// Starts a task per subscription, feeding `control`; undecodable samples and inputs lost
    /// to a full control queue are counted with the commands' (`counters`).
    pub(super) fn spawn(
        self,
        runtime: &tokio::runtime::Runtime,
        control: &SyncSender<Control>,
        counters: &ShellCounters,
    ) {
        let undecodable = || counters.undecodable.clone();
        let dropped = || counters.commands_dropped.clone();
        for (valve, sub) in self.pressure {
            let of = (valve, Control::Pressure as fn(_) -> _);
            let task = rt::receive_setpoints(sub, of, control.clone(), undecodable(), dropped());
            runtime.spawn(task);
        }
        if let Some(sub) = self.pressure_array {
            let as_control = |values, command| Control::PressureAll { values, command };
            let task =
                rt::receive_arrays(sub, as_control, control.clone(), undecodable(), dropped());
            runtime.spawn(task);
        }
        if let Some((sub, joints)) = self.joint_commands {
            let task =
                rt::receive_joint_commands(sub, joints, control.clone(), undecodable(), dropped());
            runtime.spawn(task);
        }
    }
}
