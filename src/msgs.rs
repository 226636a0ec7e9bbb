//! ROS 2 message structs (CDR via serde, field order = `.msg` order) and their `ros2msg`
//! definition texts. `msg/*.msg` is the single source of truth for valve_sim_msgs; the
//! tests in this module check the structs against it.

use serde::{Deserialize, Serialize};

/// builtin_interfaces/msg/Time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds since the epoch (or since sim start).
    pub fn from_nanos(ns: i64) -> Self {
        Time {
            sec: ns.div_euclid(1_000_000_000) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
}

/// std_msgs/msg/Header.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// std_msgs/msg/Float64.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Float64 {
    pub data: f64,
}

/// sensor_msgs/msg/FluidPressure.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FluidPressure {
    pub header: Header,
    /// Pa, absolute.
    pub fluid_pressure: f64,
    /// Pa^2, 0 = unknown.
    pub variance: f64,
}

/// valve_sim_msgs/msg/ValveState (msg/ValveState.msg).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ValveState {
    pub header: Header,
    pub tick: u64,
    pub command_voltage: f64,
    pub applied_voltage: f64,
    pub control_force: f64,
    pub spool_position: f64,
    pub spool_velocity: f64,
    pub normalized_opening: f64,
    pub mass_flow_supply_to_a: f64,
    pub mass_flow_a_to_exhaust: f64,
    pub mass_flow_supply_to_b: f64,
    pub mass_flow_b_to_exhaust: f64,
    pub mass_flow: f64,
    pub volume_flow: f64,
    pub standard_volume_flow: f64,
    pub pressure_a: f64,
    pub pressure_b: f64,
    pub supply_pressure: f64,
    pub exhaust_pressure: f64,
    pub flow_regime: u8,
    pub gas_dynamic_force: f64,
    pub clamped_commands: u64,
    pub rejected_commands: u64,
}

/// `.msg` texts, for `ros2msg` MCAP schemas. valve_sim_msgs come from `msg/`.
pub mod definitions {
    pub const VALVE_STATE: &str = include_str!("../msg/ValveState.msg");
    pub const HEADER: &str = "# Standard metadata for higher-level stamped data types.\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
    pub const TIME: &str = "int32 sec\nuint32 nanosec\n";
    pub const FLOAT64: &str = "float64 data\n";
    pub const FLUID_PRESSURE: &str =
        "std_msgs/Header header\nfloat64 fluid_pressure\nfloat64 variance\n";
}

/// rosgraph_msgs/msg/Clock, published on `/clock` in the `sim` and `lockstep` clock modes.
/// (ros2-client's own `/clock` reader uses `builtin_interfaces/Time`, which Fast DDS does not
/// match, so the node defines the real type.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

/// diagnostic_msgs/msg/KeyValue.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// diagnostic_msgs/msg/DiagnosticStatus.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// One of [`DiagnosticStatus::OK`], `WARN`, `ERROR`, `STALE`.
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}

/// diagnostic_msgs/msg/DiagnosticArray.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}

/// std_srvs/srv/Trigger request (empty: CDR still carries one placeholder byte, as rosidl
/// generates `uint8 structure_needs_at_least_one_member` for empty messages).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TriggerRequest {
    pub structure_needs_at_least_one_member: u8,
}

/// std_srvs/srv/Trigger response.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TriggerResponse {
    pub success: bool,
    pub message: String,
}

/// valve_sim_msgs/srv/Step request (srv/Step.srv).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepRequest {
    pub command_voltage: f64,
    pub ticks: u32,
}

/// valve_sim_msgs/srv/Step response (srv/Step.srv).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StepResponse {
    pub success: bool,
    pub message: String,
    pub state: ValveState,
}

macro_rules! impl_message {
    ($($t:ty),*) => { $(impl ros2_client::Message for $t {})* };
}
impl_message!(
    Time,
    Header,
    Float64,
    FluidPressure,
    ValveState,
    Clock,
    KeyValue,
    DiagnosticStatus,
    DiagnosticArray,
    TriggerRequest,
    TriggerResponse,
    StepRequest,
    StepResponse
);

impl ValveState {
    /// The published state of one model output.
    pub fn from_output(o: &crate::model::Output, header: Header) -> Self {
        ValveState {
            header,
            tick: o.tick,
            command_voltage: o.command_voltage,
            applied_voltage: o.applied_voltage,
            control_force: o.control_force,
            spool_position: o.spool_position,
            spool_velocity: o.spool_velocity,
            normalized_opening: o.opening,
            mass_flow_supply_to_a: o.edge_mass_flow[0],
            mass_flow_a_to_exhaust: o.edge_mass_flow[1],
            mass_flow_supply_to_b: o.edge_mass_flow[2],
            mass_flow_b_to_exhaust: o.edge_mass_flow[3],
            mass_flow: o.mass_flow,
            volume_flow: o.volume_flow,
            standard_volume_flow: o.standard_volume_flow,
            pressure_a: o.pressure_a,
            pressure_b: o.pressure_b,
            supply_pressure: o.supply_pressure,
            exhaust_pressure: o.exhaust_pressure,
            flow_regime: o.flow_regime as u8,
            gas_dynamic_force: o.gas_dynamic_force,
            clamped_commands: o.clamped_commands,
            rejected_commands: o.rejected_commands,
        }
    }
}

/// The four plain topics and the state of one tick, as published (and recorded).
#[derive(Debug, Clone, PartialEq)]
pub struct TickMessages {
    pub spool_position: Float64,
    pub mass_flow: Float64,
    pub chamber_pressure: FluidPressure,
    pub state: ValveState,
}

impl TickMessages {
    /// `frame_id` goes into both headers (the node's name).
    pub fn new(o: &crate::model::Output, stamp: Time, frame_id: &str) -> Self {
        let header = Header {
            stamp,
            frame_id: frame_id.to_string(),
        };
        TickMessages {
            spool_position: Float64 {
                data: o.spool_position,
            },
            mass_flow: Float64 { data: o.mass_flow },
            chamber_pressure: FluidPressure {
                header: header.clone(),
                fluid_pressure: o.pressure_a,
                variance: 0.0,
            },
            state: ValveState::from_output(o, header),
        }
    }
}
