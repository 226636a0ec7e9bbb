//! What the recorder writes per tick and per input event: the ROS messages built from a model
//! [`Output`] (the same ones the node publishes) and the replay schedule entries.

use serde::{Deserialize, Serialize};

use crate::model::{Output, ParamValue};
use crate::msgs::{Float64, FluidPressure, Header, Time, ValveState};

/// The four messages published per output tick. Built once with the node's frame id and then
/// refreshed in place every tick ([`TickMessages::update`]): no allocation per tick.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TickMessages {
    pub spool_position: Float64,
    pub mass_flow: Float64,
    pub chamber_pressure: FluidPressure,
    pub state: ValveState,
}

impl TickMessages {
    /// `frame_id` goes into the headers of `chamber_pressure` and `state` (the node's name).
    pub fn new(frame_id: &str) -> Self {
        let header = Header {
            stamp: Time::default(),
            frame_id: frame_id.to_string(),
        };
        TickMessages {
            chamber_pressure: FluidPressure {
                header: header.clone(),
                ..FluidPressure::default()
            },
            state: ValveState {
                header,
                ..ValveState::default()
            },
            ..TickMessages::default()
        }
    }

    /// Fill every message from one tick's output, stamped `stamp`.
    pub fn update(&mut self, out: &Output, stamp: Time) {
        self.spool_position.data = out.spool_position;
        self.mass_flow.data = out.mass_flow;
        self.chamber_pressure.header.stamp = stamp;
        self.chamber_pressure.fluid_pressure = out.pressure_a;
        self.chamber_pressure.variance = 0.0;
        let s = &mut self.state;
        s.header.stamp = stamp;
        s.tick = out.tick;
        s.command_voltage = out.command_voltage;
        s.applied_voltage = out.applied_voltage;
        s.control_force = out.control_force;
        s.spool_position = out.spool_position;
        s.spool_velocity = out.spool_velocity;
        s.normalized_opening = out.opening;
        s.mass_flow_supply_to_a = out.edge_mass_flow[0];
        s.mass_flow_a_to_exhaust = out.edge_mass_flow[1];
        s.mass_flow_supply_to_b = out.edge_mass_flow[2];
        s.mass_flow_b_to_exhaust = out.edge_mass_flow[3];
        s.mass_flow = out.mass_flow;
        s.volume_flow = out.volume_flow;
        s.standard_volume_flow = out.standard_volume_flow;
        s.pressure_a = out.pressure_a;
        s.pressure_b = out.pressure_b;
        s.supply_pressure = out.supply_pressure;
        s.exhaust_pressure = out.exhaust_pressure;
        s.flow_regime = out.flow_regime as u8;
        s.gas_dynamic_force = out.gas_dynamic_force;
        s.clamped_commands = out.clamped_commands;
        s.rejected_commands = out.rejected_commands;
    }
}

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

/// valve_sim_msgs/msg/ScheduleEvent (msg/ScheduleEvent.msg).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ScheduleEvent {
    pub kind: u8,
    pub origin: u8,
    pub step: u64,
    pub receive_time_ns: i64,
    pub source_time_ns: i64,
    pub command_voltage: f64,
    pub parameter_name: String,
    pub parameter_type: u8,
    pub integer_value: i64,
    pub double_value: f64,
    pub string_value: String,
}

impl ScheduleEvent {
    pub const KIND_COMMAND: u8 = 0;
    pub const KIND_PARAMETER: u8 = 1;
    pub const KIND_RESET: u8 = 2;
    pub const TYPE_INTEGER: u8 = 2;
    pub const TYPE_DOUBLE: u8 = 3;
    pub const TYPE_STRING: u8 = 4;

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

/// Where a command came from (`ScheduleEvent::origin`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Origin {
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
    fn update_copies_every_output_field() {
        let out = Output {
            tick: 7,
            spool_position: 1.0,
            spool_velocity: 2.0,
            mass_flow: 3.0,
            pressure_a: 4.0,
            pressure_b: 5.0,
            edge_mass_flow: [6.0, 7.0, 8.0, 9.0],
            clamped_commands: 10,
            rejected_commands: 11,
            ..Output::default()
        };
        let mut m = TickMessages::new("valve_sim");
        m.update(&out, Time::from_nanos(1_500_000_000));
        assert_eq!(m.spool_position.data, 1.0);
        assert_eq!(m.mass_flow.data, 3.0);
        assert_eq!(m.chamber_pressure.fluid_pressure, 4.0);
        assert_eq!(m.chamber_pressure.header.frame_id, "valve_sim");
        assert_eq!(
            m.state.header.stamp,
            Time {
                sec: 1,
                nanosec: 500_000_000
            }
        );
        assert_eq!(m.state.tick, 7);
        assert_eq!(m.state.mass_flow_b_to_exhaust, 9.0);
        assert_eq!(m.state.pressure_b, 5.0);
        assert_eq!(m.state.rejected_commands, 11);
    }

    #[test]
    fn topic_names_follow_the_namespace() {
        let t = TopicNames::for_node("/left", "valve");
        assert_eq!(t.state, "/left/state");
        assert_eq!(t.schedule, "/left/valve/replay_schedule");
        assert_eq!(TopicNames::default().command, "/command_voltage");
    }
}
