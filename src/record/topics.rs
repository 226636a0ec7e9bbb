//! What the recorder writes, the vocabulary the record layer's other modules share: the channels
//! of a run (by role) and their topic names, the commands as applied and the replay schedule
//! entries. Per tick it writes [`crate::msgs::TickMessages`], the same messages the node
//! publishes. It uses no other module of the layer but [`super::schema`] (each role's message
//! type).

use crate::model::{JointTarget, ParamValue};
pub use crate::msgs::{ScheduleEvent, SetpointEvent};

/// The role of a recorded channel. Its topic name is whatever the run used (remapped,
/// namespaced); the `valve_sim` metadata record maps roles to topics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    Command,
    SpoolPosition,
    MassFlow,
    ChamberPressure,
    State,
    Schedule,
}

impl Role {
    pub const ALL: [Role; 6] = [
        Role::Command,
        Role::SpoolPosition,
        Role::MassFlow,
        Role::ChamberPressure,
        Role::State,
        Role::Schedule,
    ];

    /// Key of the role in the metadata record (`topic.<key>`).
    pub fn key(self) -> &'static str {
        match self {
            Role::Command => "command_voltage",
            Role::SpoolPosition => "spool_position",
            Role::MassFlow => "mass_flow",
            Role::ChamberPressure => "chamber_pressure",
            Role::State => "state",
            Role::Schedule => "replay_schedule",
        }
    }

    pub fn msg_type(self) -> super::schema::MsgType {
        use super::schema::MsgType;
        match self {
            Role::Command | Role::SpoolPosition | Role::MassFlow => MsgType::Float64,
            Role::ChamberPressure => MsgType::FluidPressure,
            Role::State => MsgType::ValveState,
            Role::Schedule => MsgType::ScheduleEvent,
        }
    }

    /// Whether the role is an output of the model (checked by replay).
    pub fn is_output(self) -> bool {
        matches!(
            self,
            Role::SpoolPosition | Role::MassFlow | Role::ChamberPressure | Role::State
        )
    }
}

/// The role of a terminal-wide channel of a valve terminal's recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TerminalRole {
    States = 0,
    CommandVoltages = 1,
}

impl TerminalRole {
    pub const ALL: [TerminalRole; 2] = [TerminalRole::States, TerminalRole::CommandVoltages];

    pub fn msg_type(self) -> super::schema::MsgType {
        use super::schema::MsgType;
        match self {
            TerminalRole::States => MsgType::ValveStateArray,
            TerminalRole::CommandVoltages => MsgType::Float64MultiArray,
        }
    }

    /// The role's topic in a run.
    pub fn topic(self, t: &TerminalTopicNames) -> &str {
        match self {
            TerminalRole::States => &t.states,
            TerminalRole::CommandVoltages => &t.command_voltages,
        }
    }
}

/// Topic names of a run, after remapping and namespacing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicNames {
    pub command: String,
    pub spool_position: String,
    pub mass_flow: String,
    pub chamber_pressure: String,
    pub state: String,
    /// The replay schedule, in the node's private namespace (`~/replay_schedule`).
    pub schedule: String,
}

impl TopicNames {
    /// Names for a node `node` in namespace `ns` (`/` or `/a/b`) without remapping.
    pub fn for_node(ns: &str, node: &str) -> Self {
        let base = ns.trim_end_matches('/');
        let t = |name: &str| format!("{base}/{name}");
        TopicNames {
            command: t("command_voltage"),
            spool_position: t("spool_position"),
            mass_flow: t("mass_flow"),
            chamber_pressure: t("chamber_pressure"),
            state: t("state"),
            schedule: format!("{base}/{node}/replay_schedule"),
        }
    }

    /// Names of valve `valve` of a terminal node `node` in namespace `ns`: its topics under
    /// its name (`<ns>/<valve>/state`), its schedule under the node's private namespace
    /// (`<ns>/<node>/<valve>/replay_schedule`).
    pub fn for_valve(ns: &str, node: &str, valve: &str) -> Self {
        let base = ns.trim_end_matches('/');
        let mut t = TopicNames::for_node(&format!("{base}/{valve}"), valve);
        t.schedule = format!("{base}/{node}/{valve}/replay_schedule");
        t
    }

    pub fn get(&self, role: Role) -> &str {
        match role {
            Role::Command => &self.command,
            Role::SpoolPosition => &self.spool_position,
            Role::MassFlow => &self.mass_flow,
            Role::ChamberPressure => &self.chamber_pressure,
            Role::State => &self.state,
            Role::Schedule => &self.schedule,
        }
    }
}

impl Default for TopicNames {
    fn default() -> Self {
        TopicNames::for_node("/", "valve_sim")
    }
}

/// Topic names of the terminal-wide channels of a valve terminal's run ([`TerminalRole`]),
/// after remapping and namespacing; each valve's own are its [`TopicNames`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TerminalTopicNames {
    /// `valve_sim_msgs/msg/ValveStateArray`, every valve every tick.
    pub states: String,
    /// `std_msgs/msg/Float64MultiArray`, one setpoint per valve.
    pub command_voltages: String,
}

impl TerminalTopicNames {
    /// Names for a node in namespace `ns` (`/` or `/a/b`) without remapping.
    pub fn for_node(ns: &str) -> Self {
        let base = ns.trim_end_matches('/');
        TerminalTopicNames {
            states: format!("{base}/states"),
            command_voltages: format!("{base}/command_voltages"),
        }
    }
}

impl ScheduleEvent {
    pub const KIND_COMMAND: u8 = 0;
    pub const KIND_PARAMETER: u8 = 1;
    pub const KIND_RESET: u8 = 2;
    pub const KIND_GAP: u8 = 3;
    pub const KIND_INPUTS_LOST: u8 = 4;
    pub const TYPE_INTEGER: u8 = 2;
    pub const TYPE_DOUBLE: u8 = 3;
    pub const TYPE_STRING: u8 = 4;

    /// The schedule entry of a command.
    pub fn command(c: &CommandRecord) -> Self {
        ScheduleEvent {
            kind: Self::KIND_COMMAND,
            origin: c.origin as u8,
            step: c.step,
            receive_time_ns: c.receive_time_ns,
            source_time_ns: c.source_time_ns,
            command_voltage: c.voltage,
            ..ScheduleEvent::default()
        }
    }

    /// The schedule entry of a parameter change (inverse of [`Self::parameter_value`]).
    pub fn parameter(step: u64, time_ns: i64, name: &str, value: &ParamValue) -> Self {
        let mut ev = ScheduleEvent {
            kind: Self::KIND_PARAMETER,
            step,
            receive_time_ns: time_ns,
            source_time_ns: time_ns,
            parameter_name: name.to_string(),
            ..ScheduleEvent::default()
        };
        match value {
            ParamValue::I64(i) => {
                ev.parameter_type = Self::TYPE_INTEGER;
                ev.integer_value = *i;
            }
            ParamValue::F64(x) => {
                ev.parameter_type = Self::TYPE_DOUBLE;
                ev.double_value = *x;
            }
            ParamValue::Str(s) => {
                ev.parameter_type = Self::TYPE_STRING;
                ev.string_value = s.clone();
            }
        }
        ev
    }

    /// The schedule entry of a model reset.
    pub fn reset(step: u64, time_ns: i64) -> Self {
        ScheduleEvent {
            kind: Self::KIND_RESET,
            step,
            receive_time_ns: time_ns,
            source_time_ns: time_ns,
            ..ScheduleEvent::default()
        }
    }

    /// The declaration that the outputs of `count` steps from `step` on are not (all) in the
    /// file: the recorder fell behind and they were thinned.
    pub fn gap(step: u64, count: u64, time_ns: i64) -> Self {
        ScheduleEvent {
            kind: Self::KIND_GAP,
            integer_value: count.min(i64::MAX as u64) as i64,
            ..ScheduleEvent::reset(step, time_ns)
        }
    }

    /// The declaration that inputs were lost from `step` on: the run replays up to there.
    pub fn inputs_lost(step: u64, time_ns: i64) -> Self {
        ScheduleEvent {
            kind: Self::KIND_INPUTS_LOST,
            ..ScheduleEvent::reset(step, time_ns)
        }
    }

    /// The parameter value of a `KIND_PARAMETER` event, if its type is known.
    pub fn parameter_value(&self) -> Option<ParamValue> {
        match self.parameter_type {
            Self::TYPE_INTEGER => Some(ParamValue::I64(self.integer_value)),
            Self::TYPE_DOUBLE => Some(ParamValue::F64(self.double_value)),
            Self::TYPE_STRING => Some(ParamValue::Str(self.string_value.clone())),
            _ => None,
        }
    }
}

impl SetpointEvent {
    pub const KIND_PRESSURE: u8 = 0;
    pub const KIND_TARGET: u8 = 1;

    /// Valve `valve`'s pressure setpoint `pa`, taking effect before step `step`, received at
    /// `receive_time_ns` (sent at `source_time_ns`, 0 if unknown).
    pub fn pressure(
        step: u64,
        (receive_time_ns, source_time_ns): (i64, i64),
        valve: u32,
        pa: f64,
    ) -> Self {
        SetpointEvent {
            kind: Self::KIND_PRESSURE,
            step,
            receive_time_ns,
            source_time_ns,
            index: valve,
            value: pa,
            ..SetpointEvent::default()
        }
    }

    /// Joint `joint`'s target `t`, as [`Self::pressure`].
    pub fn target(step: u64, times: (i64, i64), joint: u32, t: &JointTarget) -> Self {
        SetpointEvent {
            kind: Self::KIND_TARGET,
            velocity: t.velocity,
            effort: t.effort,
            ..Self::pressure(step, times, joint, t.position)
        }
    }

    /// The target of a `KIND_TARGET` event.
    pub fn joint_target(&self) -> JointTarget {
        JointTarget {
            position: self.value,
            velocity: self.velocity,
            effort: self.effort,
        }
    }
}

/// A command as the node (or `simulate`) applied it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandRecord {
    /// Steps completed before it took effect (see msg/ScheduleEvent.msg).
    pub step: u64,
    /// When it was received, ns (node clock).
    pub receive_time_ns: i64,
    /// The sender's source timestamp, ns; 0 if unknown.
    pub source_time_ns: i64,
    /// The setpoint exactly as received, V.
    pub voltage: f64,
    pub origin: CommandOrigin,
}

/// Where a command came from (`ScheduleEvent::origin`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum CommandOrigin {
    /// Received on the command topic.
    Topic = 0,
    /// A lock-step service request.
    LockStep = 1,
    /// The watchdog's fail-safe setpoint.
    Watchdog = 2,
    /// A `simulate` input profile.
    Profile = 3,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names_follow_the_namespace() {
        let t = TopicNames::for_node("/left", "valve");
        assert_eq!(t.state, "/left/state");
        assert_eq!(t.schedule, "/left/valve/replay_schedule");
        assert_eq!(TopicNames::default().command, "/command_voltage");
        let v = TopicNames::for_valve("/arm", "terminal", "flexor");
        assert_eq!(v.command, "/arm/flexor/command_voltage");
        assert_eq!(v.state, "/arm/flexor/state");
        assert_eq!(v.schedule, "/arm/terminal/flexor/replay_schedule");
        assert_eq!(
            TopicNames::for_valve("/", "n", "e").mass_flow,
            "/e/mass_flow"
        );
    }

    #[test]
    fn a_parameter_entry_gives_back_its_value() {
        for v in [
            ParamValue::I64(-3),
            ParamValue::F64(0.1 + 0.2),
            ParamValue::Str("choked".into()),
        ] {
            let ev = ScheduleEvent::parameter(5, 7, "x", &v);
            assert_eq!((ev.kind, ev.step), (ScheduleEvent::KIND_PARAMETER, 5));
            assert_eq!(ev.parameter_value(), Some(v));
        }
    }
}
