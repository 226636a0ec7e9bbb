//! rosbag2 MCAP conventions (as `rosbag2_storage_mcap` writes them): `ros2msg` schema texts with
//! their dependencies, and the `offered_qos_profiles` channel metadata.

use std::collections::BTreeMap;

use crate::msgs::definitions;

/// MCAP header profile of rosbag2 files.
pub const PROFILE: &str = "ros2";
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";
/// Schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "ros2msg";

/// A message type the recorder writes: its ROS name and its `ros2msg` schema text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MsgType {
    Float64,
    FluidPressure,
    ValveState,
    ScheduleEvent,
    SetpointEvent,
    ValveStateArray,
    Float64MultiArray,
    JointState,
}

/// Every type a recorded schema may depend on: `pkg/Type` as it appears after `MSG: `, and
/// its text.
const DEPENDENCIES: [(&str, &str); 5] = [
    ("std_msgs/Header", definitions::HEADER),
    ("builtin_interfaces/Time", definitions::TIME),
    ("valve_sim_msgs/ValveState", definitions::VALVE_STATE),
    ("std_msgs/MultiArrayLayout", definitions::MULTI_ARRAY_LAYOUT),
    (
        "std_msgs/MultiArrayDimension",
        definitions::MULTI_ARRAY_DIMENSION,
    ),
];

/// Dependencies named in the `.msg` text of a type of package `pkg`, in order of first
/// appearance, as `pkg/Type` with their texts. `Header` alone means `std_msgs/Header`
/// (rosidl's rule); other bare names are types of the same package.
fn dependencies(text: &str, pkg: &str) -> Vec<(&'static str, &'static str)> {
    let mut deps = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let Some(ty) = line.split_whitespace().next() else {
            continue;
        };
        let ty = ty.split(['[', '<']).next().unwrap_or(ty);
        let full = match (ty, ty.contains('/')) {
            ("Header", _) => "std_msgs/Header".to_string(),
            (_, true) => ty.to_string(),
            _ => format!("{pkg}/{ty}"),
        };
        let Some(&dep) = DEPENDENCIES.iter().find(|(name, _)| *name == full) else {
            continue; // a primitive type
        };
        if !deps.contains(&dep) {
            deps.push(dep);
        }
    }
    deps
}

/// The rosbag2 full text of a type of package `pkg`: its own text, then depth first, each
/// dependency once: a newline, 80 `=`, `MSG: pkg/Type`, and its text.
pub fn full_definition(top: &str, pkg: &str) -> String {
    fn append(out: &mut String, text: &str, pkg: &str, seen: &mut Vec<&'static str>) {
        out.push_str(text);
        for (dep, dep_text) in dependencies(text, pkg) {
            if seen.contains(&dep) {
                continue;
            }
            seen.push(dep);
            out.push('\n');
            out.push_str(&"=".repeat(80));
            out.push_str("\nMSG: ");
            out.push_str(dep);
            out.push('\n');
            let dep_pkg = dep.split('/').next().unwrap_or(pkg);
            append(out, dep_text, dep_pkg, seen);
        }
    }
    let mut out = String::new();
    append(&mut out, top, pkg, &mut Vec::new());
    out
}

impl MsgType {
    /// Schema name, `pkg/msg/Type`.
    pub fn name(self) -> &'static str {
        match self {
            MsgType::Float64 => "std_msgs/msg/Float64",
            MsgType::FluidPressure => "sensor_msgs/msg/FluidPressure",
            MsgType::ValveState => "valve_sim_msgs/msg/ValveState",
            MsgType::ScheduleEvent => "valve_sim_msgs/msg/ScheduleEvent",
            MsgType::SetpointEvent => "valve_sim_msgs/msg/SetpointEvent",
            MsgType::ValveStateArray => "valve_sim_msgs/msg/ValveStateArray",
            MsgType::Float64MultiArray => "std_msgs/msg/Float64MultiArray",
            MsgType::JointState => "sensor_msgs/msg/JointState",
        }
    }

    /// The type's own `.msg` text.
    pub fn text(self) -> &'static str {
        match self {
            MsgType::Float64 => definitions::FLOAT64,
            MsgType::FluidPressure => definitions::FLUID_PRESSURE,
            MsgType::ValveState => definitions::VALVE_STATE,
            MsgType::ScheduleEvent => definitions::SCHEDULE_EVENT,
            MsgType::SetpointEvent => definitions::SETPOINT_EVENT,
            MsgType::ValveStateArray => definitions::VALVE_STATE_ARRAY,
            MsgType::Float64MultiArray => definitions::FLOAT64_MULTI_ARRAY,
            MsgType::JointState => definitions::JOINT_STATE,
        }
    }

    /// The schema data: the full text with dependencies.
    pub fn schema(self) -> String {
        let pkg = self.name().split('/').next().unwrap_or("");
        full_definition(self.text(), pkg)
    }
}

/// Reliability of an offered QoS profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    Reliable,
    BestEffort,
}

/// Durability of an offered QoS profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    Volatile,
    TransientLocal,
}

/// The QoS a publisher offered, as rosbag2 stores it per channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    pub reliability: Reliability,
    pub durability: Durability,
    /// Keep-last depth.
    pub depth: u32,
}

impl Qos {
    /// ROS default: reliable, volatile, keep-last 10 (what `ros2 topic pub` offers).
    pub const DEFAULT: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 10,
    };

    /// `offered_qos_profiles` YAML, a one-element list in the encoding of the selected distro:
    /// Humble's rosbag2 reads and writes integer enums (metadata version < 9); Jazzy and later
    /// write the rmw strings (version 9) and, in a file without a `rosbag2` metadata record,
    /// read the policies as strings (history alone also accepts an integer).
    /// Durations are `RMW_DURATION_INFINITE` (`{sec: 9223372036, nsec: 854775807}`), what an
    /// rmw reports for a publisher that sets no deadline, lifespan or lease.
    pub fn offered_qos_profiles_yaml(&self) -> String {
        let strings = !cfg!(feature = "humble");
        let (history, reliability, durability, liveliness) = if strings {
            (
                "keep_last".to_string(),
                match self.reliability {
                    Reliability::Reliable => "reliable",
                    Reliability::BestEffort => "best_effort",
                }
                .to_string(),
                match self.durability {
                    Durability::Volatile => "volatile",
                    Durability::TransientLocal => "transient_local",
                }
                .to_string(),
                "automatic".to_string(),
            )
        } else {
            (
                "1".to_string(),
                match self.reliability {
                    Reliability::Reliable => "1",
                    Reliability::BestEffort => "2",
                }
                .to_string(),
                match self.durability {
                    Durability::TransientLocal => "1",
                    Durability::Volatile => "2",
                }
                .to_string(),
                "1".to_string(),
            )
        };
        let inf = "\n    sec: 9223372036\n    nsec: 854775807";
        format!(
            "- history: {history}\n  depth: {depth}\n  reliability: {reliability}\n  \
             durability: {durability}\n  deadline:{inf}\n  lifespan:{inf}\n  \
             liveliness: {liveliness}\n  liveliness_lease_duration:{inf}\n  \
             avoid_ros_namespace_conventions: false",
            depth = self.depth
        )
    }

    /// Channel metadata as rosbag2 writes it.
    pub fn channel_metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            (
                "offered_qos_profiles".to_string(),
                self.offered_qos_profiles_yaml(),
            ),
            ("topic_type_hash".to_string(), String::new()),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `top`, then each dependency `(name, text)` after its 80-`=` separator line.
    fn expected(top: &str, deps: &[(&str, &str)]) -> String {
        let sep = "=".repeat(80);
        let mut out = top.to_string();
        for (name, text) in deps {
            out.push_str(&format!("\n{sep}\nMSG: {name}\n{text}"));
        }
        out
    }

    const HEADER_AND_TIME: [(&str, &str); 2] = [
        ("std_msgs/Header", definitions::HEADER),
        ("builtin_interfaces/Time", definitions::TIME),
    ];

    #[test]
    fn state_schema_has_header_then_time_depth_first() {
        let want = expected(definitions::VALVE_STATE, &HEADER_AND_TIME);
        assert_eq!(MsgType::ValveState.schema(), want);
    }

    #[test]
    fn state_array_schema_nests_the_state_after_header_and_time() {
        let mut deps = HEADER_AND_TIME.to_vec();
        deps.push(("valve_sim_msgs/ValveState", definitions::VALVE_STATE));
        let want = expected(definitions::VALVE_STATE_ARRAY, &deps);
        assert_eq!(MsgType::ValveStateArray.schema(), want);
    }

    #[test]
    fn multi_array_bare_names_resolve_in_std_msgs() {
        let deps = [
            ("std_msgs/MultiArrayLayout", definitions::MULTI_ARRAY_LAYOUT),
            (
                "std_msgs/MultiArrayDimension",
                definitions::MULTI_ARRAY_DIMENSION,
            ),
        ];
        let want = expected(definitions::FLOAT64_MULTI_ARRAY, &deps);
        assert_eq!(MsgType::Float64MultiArray.schema(), want);
    }

    #[test]
    fn joint_state_schema_has_header_then_time() {
        let want = expected(definitions::JOINT_STATE, &HEADER_AND_TIME);
        assert_eq!(MsgType::JointState.schema(), want);
    }

    #[test]
    fn float64_and_schedule_have_no_dependencies() {
        assert_eq!(MsgType::Float64.schema(), "float64 data\n");
        assert_eq!(MsgType::ScheduleEvent.schema(), definitions::SCHEDULE_EVENT);
        assert_eq!(MsgType::SetpointEvent.schema(), definitions::SETPOINT_EVENT);
    }

    #[test]
    fn fluid_pressure_schema_lists_each_dependency_once() {
        let s = MsgType::FluidPressure.schema();
        assert_eq!(s.matches("MSG: std_msgs/Header\n").count(), 1);
        assert_eq!(s.matches("MSG: builtin_interfaces/Time\n").count(), 1);
        assert!(s.starts_with(definitions::FLUID_PRESSURE));
    }

    #[test]
    fn qos_yaml_is_a_list_with_every_policy() {
        let y = Qos::DEFAULT.offered_qos_profiles_yaml();
        let v: serde_yaml_ng::Value = serde_yaml_ng::from_str(&y).unwrap();
        let p = &v.as_sequence().unwrap()[0];
        for key in [
            "history",
            "depth",
            "reliability",
            "durability",
            "deadline",
            "lifespan",
            "liveliness",
            "liveliness_lease_duration",
            "avoid_ros_namespace_conventions",
        ] {
            assert!(p.get(key).is_some(), "missing {key}");
        }
        assert_eq!(p["depth"].as_u64(), Some(10));
        assert_eq!(p["deadline"]["nsec"].as_u64(), Some(854_775_807));
        let best = Qos {
            reliability: Reliability::BestEffort,
            ..Qos::DEFAULT
        };
        assert_ne!(best.offered_qos_profiles_yaml(), y);
    }
}
