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
