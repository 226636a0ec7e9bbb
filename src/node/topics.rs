//! The node's topic names, resolved (namespace, remapping) from its ROS arguments: a single
//! valve's, and a terminal's (each valve's under its name, and the terminal-wide ones), and
//! those of the setpoints its loops take.

use crate::record::TopicNames;

use super::params::Config;
use super::ros_args::RosArgs;

/// The fully resolved (namespaced, remapped) names of everything the node offers.
#[derive(Debug, Clone, PartialEq)]
pub struct Topics {
    /// The topics a recording holds (the command, the outputs and the replay schedule, which
    /// is recorded but never published).
    pub recorded: TopicNames,
    pub diagnostics: String,
    pub clock: String,
    /// With actuated joints only.
    pub joint_states: String,
}

/// The resolved topics of a terminal: each valve's under its name, and the terminal-wide ones.
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalTopics {
    /// In bank order; each valve's `schedule` is `<node>/<valve>/replay_schedule`.
    pub valves: Vec<TopicNames>,
    pub command_voltages: String,
    pub states: String,
}

impl TerminalTopics {
    /// The topics of `config`'s terminal; `None` with one valve.
    pub(super) fn of(ros: &RosArgs, config: &Config) -> Option<Self> {
        let names = config.valve_names();
        config.terminal().then(|| Self::resolve(ros, &names))
    }

    fn resolve(ros: &RosArgs, names: &[String]) -> Self {
        let of = |valve: &str, topic: &str| ros.resolve(&format!("{valve}/{topic}"));
        let fqn = ros.fully_qualified_name();
        TerminalTopics {
            valves: names
                .iter()
                .map(|v| TopicNames {
                    command: of(v, "command_voltage"),
                    spool_position: of(v, "spool_position"),
                    mass_flow: of(v, "mass_flow"),
                    chamber_pressure: of(v, "chamber_pressure"),
                    state: of(v, "state"),
                    schedule: format!("{}/{v}/replay_schedule", fqn.trim_end_matches('/')),
                })
                .collect(),
            command_voltages: ros.resolve("command_voltages"),
            states: ros.resolve("states"),
        }
    }
}

impl Topics {
    pub(super) fn resolve(ros: &RosArgs) -> Self {
        let fqn = ros.fully_qualified_name();
        Topics {
            recorded: TopicNames {
                command: ros.resolve("command_voltage"),
                spool_position: ros.resolve("spool_position"),
                mass_flow: ros.resolve("mass_flow"),
                chamber_pressure: ros.resolve("chamber_pressure"),
                state: ros.resolve("state"),
                schedule: format!("{}/replay_schedule", fqn.trim_end_matches('/')),
            },
            diagnostics: ros.resolve("/diagnostics"),
            clock: ros.resolve("/clock"),
            joint_states: ros.resolve("joint_states"),
        }
    }
}

/// The resolved topics of the closed-loop setpoints, relative to the node's namespace like
/// `command_voltage(s)`.
#[derive(Debug, Clone, PartialEq)]
pub struct SetpointTopics {
    /// In bank order: each valve's pressure setpoint (std_msgs/Float64, Pa absolute):
    /// `pressure_setpoint` of the single valve, `<valve>/pressure_setpoint` in a terminal.
    pub pressure: Vec<String>,
    /// A terminal's `pressure_setpoints` (std_msgs/Float64MultiArray: one per valve).
    pub pressure_array: Option<String>,
    /// The joints' targets (sensor_msgs/JointState).
    pub joint_commands: String,
}

impl SetpointTopics {
    pub(super) fn resolve(ros: &RosArgs, config: &Config) -> Self {
        let names = config.valve_names();
        SetpointTopics {
            pressure: match config.terminal() {
                true => (names.iter())
                    .map(|v| ros.resolve(&format!("{v}/pressure_setpoint")))
                    .collect(),
                false => vec![ros.resolve("pressure_setpoint")],
            },
            pressure_array: (config.terminal()).then(|| ros.resolve("pressure_setpoints")),
            joint_commands: ros.resolve("joint_commands"),
        }
    }
}
