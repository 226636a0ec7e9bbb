//! ROS 2 message structs (CDR via serde, field order = `.msg` order) and their `ros2msg`
//! definition texts. `msg/*.msg` is the single source of truth for valve_sim_msgs; the
//! tests in this module check the structs against it.

pub mod control;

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

/// valve_sim_msgs/msg/ValveStateArray (msg/ValveStateArray.msg): every valve of a terminal at
/// one tick, `states[i]` being the valve `names[i]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ValveStateArray {
    pub header: Header,
    pub names: Vec<String>,
    pub states: Vec<ValveState>,
}

/// std_msgs/msg/MultiArrayDimension.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    pub label: String,
    pub size: u32,
    pub stride: u32,
}

/// std_msgs/msg/MultiArrayLayout.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    pub dim: Vec<MultiArrayDimension>,
    pub data_offset: u32,
}

/// std_msgs/msg/Float64MultiArray: the terminal's `command_voltages` (one value per valve, V).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Float64MultiArray {
    pub layout: MultiArrayLayout,
    pub data: Vec<f64>,
}

/// sensor_msgs/msg/JointState: `joint_states`, one entry per actuated joint (position m or
/// rad, velocity m/s or rad/s, effort N or N m).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `.msg` texts, for `ros2msg` MCAP schemas. valve_sim_msgs come from `msg/`.
pub mod definitions {
    pub const VALVE_STATE: &str = include_str!("../msg/ValveState.msg");
    pub const HEADER: &str = "# Standard metadata for higher-level stamped data types.\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
    pub const TIME: &str = "int32 sec\nuint32 nanosec\n";
    pub const FLOAT64: &str = "float64 data\n";
    pub const FLUID_PRESSURE: &str =
        "std_msgs/Header header\nfloat64 fluid_pressure\nfloat64 variance\n";
    pub const CLOCK: &str = "builtin_interfaces/Time clock\n";
    pub const STEP_SRV: &str = include_str!("../srv/Step.srv");
    pub const SCHEDULE_EVENT: &str = include_str!("../msg/ScheduleEvent.msg");
    pub const SETPOINT_EVENT: &str = include_str!("../msg/SetpointEvent.msg");
    pub const VALVE_STATE_ARRAY: &str = include_str!("../msg/ValveStateArray.msg");
    // std_msgs multi-arrays (comments of the upstream files left out).
    pub const FLOAT64_MULTI_ARRAY: &str = "MultiArrayLayout layout\nfloat64[] data\n";
    pub const MULTI_ARRAY_LAYOUT: &str = "MultiArrayDimension[] dim\nuint32 data_offset\n";
    pub const MULTI_ARRAY_DIMENSION: &str = "string label\nuint32 size\nuint32 stride\n";
    // sensor_msgs/JointState (the upstream comments left out).
    pub const JOINT_STATE: &str = "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n";
}

/// valve_sim_msgs/msg/ScheduleEvent (msg/ScheduleEvent.msg): one input event of the replay
/// schedule the recorder writes (src/record); never published on ROS.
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

/// valve_sim_msgs/msg/SetpointEvent (msg/SetpointEvent.msg): one pressure setpoint or joint
/// target of the replay schedule the recorder writes (src/record); never published on ROS.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SetpointEvent {
    pub kind: u8,
    pub step: u64,
    pub receive_time_ns: i64,
    pub source_time_ns: i64,
    pub index: u32,
    pub value: f64,
    pub velocity: f64,
    pub effort: f64,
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
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StepRequest {
    pub command_voltage: f64,
    pub ticks: u32,
    pub command_voltages: Vec<f64>,
    pub pressure_setpoints: Vec<f64>,
    pub joint_names: Vec<String>,
    pub joint_positions: Vec<f64>,
    pub joint_velocities: Vec<f64>,
    pub joint_efforts: Vec<f64>,
}

/// valve_sim_msgs/srv/Step response (srv/Step.srv).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StepResponse {
    pub success: bool,
    pub message: String,
    pub state: ValveState,
    pub states: Vec<ValveState>,
    pub joint_names: Vec<String>,
    pub joint_positions: Vec<f64>,
    pub joint_velocities: Vec<f64>,
    pub joint_efforts: Vec<f64>,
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
    ValveStateArray,
    MultiArrayDimension,
    MultiArrayLayout,
    Float64MultiArray,
    JointState,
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

    /// The model output this state was published from (inverse of [`Self::from_output`];
    /// `time_s` is not published and comes back as 0).
    pub fn to_output(&self) -> crate::model::Output {
        use crate::model::FlowRegime;
        crate::model::Output {
            tick: self.tick,
            time_s: 0.0,
            command_voltage: self.command_voltage,
            applied_voltage: self.applied_voltage,
            control_force: self.control_force,
            spool_position: self.spool_position,
            spool_velocity: self.spool_velocity,
            opening: self.normalized_opening,
            edge_mass_flow: [
                self.mass_flow_supply_to_a,
                self.mass_flow_a_to_exhaust,
                self.mass_flow_supply_to_b,
                self.mass_flow_b_to_exhaust,
            ],
            mass_flow: self.mass_flow,
            volume_flow: self.volume_flow,
            standard_volume_flow: self.standard_volume_flow,
            pressure_a: self.pressure_a,
            pressure_b: self.pressure_b,
            supply_pressure: self.supply_pressure,
            exhaust_pressure: self.exhaust_pressure,
            flow_regime: match self.flow_regime {
                1 => FlowRegime::Laminar,
                2 => FlowRegime::Subsonic,
                3 => FlowRegime::Choked,
                _ => FlowRegime::Closed,
            },
            gas_dynamic_force: self.gas_dynamic_force,
            clamped_commands: self.clamped_commands,
            rejected_commands: self.rejected_commands,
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

#[cfg(test)]
mod tests {
    //! The structs must match the `.msg`/`.srv` texts field by field (name, order, type), since
    //! CDR is positional: traced with serde-reflection, compared with the parsed definitions.
    use super::*;
    use serde_reflection::{ContainerFormat, Format, Named, Registry, Tracer, TracerConfig};

    /// `(type, name)` of each field of a `.msg` text (comments, blank lines, constants skipped).
    fn fields(text: &str) -> Vec<(String, String)> {
        text.lines()
            .map(|l| l.split('#').next().unwrap_or("").trim())
            .filter(|l| !l.is_empty())
            .filter_map(|l| {
                let mut it = l.split_whitespace();
                let (ty, name) = (it.next()?, it.next()?);
                (!name.contains('=')).then(|| (ty.to_string(), name.to_string()))
            })
            .collect()
    }

    fn format_of(ty: &str) -> Format {
        if let Some(inner) = ty.strip_suffix("[]") {
            return Format::Seq(Box::new(format_of(inner)));
        }
        match ty {
            "bool" => Format::Bool,
            "byte" | "uint8" | "char" => Format::U8,
            "int8" => Format::I8,
            "uint16" => Format::U16,
            "int16" => Format::I16,
            "uint32" => Format::U32,
            "int32" => Format::I32,
            "uint64" => Format::U64,
            "int64" => Format::I64,
            "float32" => Format::F32,
            "float64" => Format::F64,
            "string" => Format::Str,
            // `pkg/Type` or `Type`: a nested message, traced under its type name.
            other => Format::TypeName(other.rsplit('/').next().unwrap_or(other).to_string()),
        }
    }

    fn registry() -> Registry {
        let mut t = Tracer::new(TracerConfig::default());
        t.trace_simple_type::<ValveState>().unwrap();
        t.trace_simple_type::<FluidPressure>().unwrap();
        t.trace_simple_type::<Float64>().unwrap();
        t.trace_simple_type::<Clock>().unwrap();
        t.trace_simple_type::<DiagnosticArray>().unwrap();
        t.trace_simple_type::<StepRequest>().unwrap();
        t.trace_simple_type::<StepResponse>().unwrap();
        t.trace_simple_type::<TriggerResponse>().unwrap();
        t.trace_simple_type::<ScheduleEvent>().unwrap();
        t.trace_simple_type::<SetpointEvent>().unwrap();
        t.trace_simple_type::<ValveStateArray>().unwrap();
        t.trace_simple_type::<Float64MultiArray>().unwrap();
        t.trace_simple_type::<JointState>().unwrap();
        t.registry().unwrap()
    }

    fn assert_matches(reg: &Registry, rust_name: &str, msg_text: &str) {
        let Some(ContainerFormat::Struct(rust)) = reg.get(rust_name) else {
            panic!("{rust_name} is not a traced struct");
        };
        let rust: Vec<(String, Format)> = rust
            .iter()
            .map(|Named { name, value }| (name.clone(), value.clone()))
            .collect();
        let msg: Vec<(String, Format)> = fields(msg_text)
            .into_iter()
            .map(|(ty, name)| (name, format_of(&ty)))
            .collect();
        assert_eq!(rust, msg, "{rust_name} differs from its definition");
    }

    #[test]
    fn structs_match_their_definitions() {
        let reg = registry();
        assert_matches(&reg, "ValveState", definitions::VALVE_STATE);
        assert_matches(&reg, "Header", definitions::HEADER);
        assert_matches(&reg, "Time", definitions::TIME);
        assert_matches(&reg, "Float64", definitions::FLOAT64);
        assert_matches(&reg, "FluidPressure", definitions::FLUID_PRESSURE);
        assert_matches(&reg, "Clock", definitions::CLOCK);
        assert_matches(&reg, "ScheduleEvent", definitions::SCHEDULE_EVENT);
        assert_matches(&reg, "SetpointEvent", definitions::SETPOINT_EVENT);
        assert_matches(&reg, "ValveStateArray", definitions::VALVE_STATE_ARRAY);
        assert_matches(&reg, "Float64MultiArray", definitions::FLOAT64_MULTI_ARRAY);
        assert_matches(&reg, "JointState", definitions::JOINT_STATE);
        assert_matches(&reg, "MultiArrayLayout", definitions::MULTI_ARRAY_LAYOUT);
        assert_matches(
            &reg,
            "MultiArrayDimension",
            definitions::MULTI_ARRAY_DIMENSION,
        );
        let (req, resp) = definitions::STEP_SRV.split_once("\n---").unwrap();
        assert_matches(&reg, "StepRequest", req);
        assert_matches(&reg, "StepResponse", resp);
        // Upstream definitions (common_interfaces, std_srvs), constants and comments stripped.
        assert_matches(&reg, "KeyValue", "string key\nstring value\n");
        assert_matches(
            &reg,
            "DiagnosticStatus",
            "byte OK=0\nbyte level\nstring name\nstring message\nstring hardware_id\nKeyValue[] values\n",
        );
        assert_matches(
            &reg,
            "DiagnosticArray",
            "std_msgs/Header header\nDiagnosticStatus[] status\n",
        );
        assert_matches(&reg, "TriggerResponse", "bool success\nstring message\n");
    }

    #[test]
    fn flow_regime_constants_match_the_model() {
        use crate::model::FlowRegime;
        let consts: Vec<(String, u8)> = definitions::VALVE_STATE
            .lines()
            .filter_map(|l| {
                let l = l.split('#').next()?.trim();
                let (lhs, v) = l.split_once('=')?;
                Some((
                    lhs.split_whitespace().nth(1)?.to_string(),
                    v.trim().parse().ok()?,
                ))
            })
            .collect();
        let model = [
            ("FLOW_REGIME_CLOSED", FlowRegime::Closed),
            ("FLOW_REGIME_LAMINAR", FlowRegime::Laminar),
            ("FLOW_REGIME_SUBSONIC", FlowRegime::Subsonic),
            ("FLOW_REGIME_CHOKED", FlowRegime::Choked),
        ];
        assert_eq!(
            consts,
            model.map(|(n, r)| (n.to_string(), r as u8)).to_vec()
        );
    }

    #[test]
    fn a_state_rebuilds_the_output_it_was_published_from() {
        use crate::model::{FlowRegime, Output};
        let out = Output {
            tick: 9,
            command_voltage: 7.5,
            applied_voltage: 7.5,
            spool_position: 1e-4,
            edge_mass_flow: [1.0, 2.0, 3.0, 4.0],
            pressure_a: 3e5,
            pressure_b: 1e5,
            flow_regime: FlowRegime::Choked,
            clamped_commands: 2,
            rejected_commands: 1,
            ..Output::default()
        };
        let stamp = Time::from_nanos(123_456_789);
        let m = TickMessages::new(&out, stamp, "valve");
        let again = TickMessages::new(&m.state.to_output(), stamp, "valve");
        assert_eq!(again, m);
        assert_eq!(
            m.state.header,
            Header {
                stamp,
                frame_id: "valve".into()
            }
        );
    }
}
