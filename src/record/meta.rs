//! The `valve_sim` metadata records: everything replay needs to re-run a recording, and the
//! final record with what the recorder wrote and dropped.
//!
//! Values are text. Floats are written with Rust's shortest round-trip formatting (`{:?}`) and
//! read back with `str::parse`, which is exact: the parameters replay uses are bit-identical to
//! the ones the run used.

use std::collections::BTreeMap;

use crate::model::params::ParamKind;
use crate::model::{param_specs, ConfigError, ParamValue, ValveParams};

use super::topics::{Role, TopicNames};
use super::Error;

/// Name of the metadata record written at the start of a recording.
pub const RUN_METADATA: &str = "valve_sim";
/// Name of the metadata record written when a recording is finalized.
pub const FINAL_METADATA: &str = "valve_sim.final";
/// Version of the layout described in docs/recording-format.md.
pub const FORMAT_VERSION: &str = "1";

/// What produced a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// `node` or `simulate`.
    pub source: String,
    pub node_name: String,
    pub namespace: String,
    /// `wall`, `sim`, `lockstep` (node) or `simulate`.
    pub clock_mode: String,
    pub params: ValveParams,
    pub topics: TopicNames,
    /// Anything else worth keeping (real_time_factor, input profile, watchdog, ...).
    pub extra: BTreeMap<String, String>,
}

/// Text form of a parameter value (exact for floats).
pub fn value_text(v: &ParamValue) -> String {
    match v {
        ParamValue::F64(x) => format!("{x:?}"),
        ParamValue::I64(i) => i.to_string(),
        ParamValue::Str(s) => s.clone(),
    }
}

/// Parse the text form of parameter `name` by its registered kind.
pub fn parse_value(name: &str, text: &str) -> Result<ParamValue, ConfigError> {
    let spec = param_specs()
        .iter()
        .find(|s| s.name == name)
        .ok_or_else(|| ConfigError::Unknown(name.to_string()))?;
    let err = |expected: &str| ConfigError::Parse {
        name: name.to_string(),
        value: text.to_string(),
        expected: expected.to_string(),
    };
    Ok(match spec.kind {
        ParamKind::Float { .. } => ParamValue::F64(text.parse().map_err(|_| err("a float"))?),
        ParamKind::Int { .. } => ParamValue::I64(text.parse().map_err(|_| err("an integer"))?),
        ParamKind::Choice(_) => ParamValue::Str(text.to_string()),
    })
}

/// Every registered parameter of `p` with its value.
pub fn param_values(p: &ValveParams) -> Vec<(&'static str, ParamValue)> {
    param_specs()
        .iter()
        .filter_map(|s| p.get(s.name).ok().map(|v| (s.name, v)))
        .collect()
}

/// Rebuild a parameter set: the preset, then each value. Values are applied in passes so that
/// cross-field checks (exhaust <= supply) never reject a valid final set because of the order.
pub fn rebuild_params(
    preset: &str,
    values: &[(String, ParamValue)],
) -> Result<ValveParams, ConfigError> {
    let mut p = ValveParams::preset(preset)?;
    let mut pending: Vec<&(String, ParamValue)> = values.iter().collect();
    while !pending.is_empty() {
        let before = pending.len();
        let mut last_err = None;
        pending.retain(|(name, v)| match p.set(name, v) {
            Ok(()) => false,
            Err(e) => {
                last_err = Some(e);
                true
            }
        });
        if pending.len() == before {
            return Err(last_err.expect("a value failed"));
        }
    }
    Ok(p)
}

impl RunInfo {
    /// A run of `valve_sim simulate`: no node, so the default node name, namespace and topic
    /// names, and the simulated clock. `extra` holds the run's inputs (profile, duration).
    pub fn simulate(params: ValveParams, extra: BTreeMap<String, String>) -> Self {
        RunInfo {
            source: "simulate".into(),
            node_name: "valve_sim".into(),
            namespace: "/".into(),
            clock_mode: "simulate".into(),
            params,
            topics: TopicNames::default(),
            extra,
        }
    }

    /// The `valve_sim` metadata record.
    pub fn to_metadata(&self, start_time_ns: i64) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        let mut put = |k: &str, v: String| {
            m.insert(k.to_string(), v);
        };
        put("format_version", FORMAT_VERSION.into());
        put("program", "valve_sim".into());
        put("program_version", env!("CARGO_PKG_VERSION").into());
        put("model_version", crate::model::MODEL_VERSION.to_string());
        put("ros_distro", ros_distro().into());
        put("source", self.source.clone());
        put("node_name", self.node_name.clone());
        put("namespace", self.namespace.clone());
        put("clock_mode", self.clock_mode.clone());
        put("preset", self.params.preset.clone());
        put("flow_model", self.params.flow_model.to_string());
        put("rate_hz", format!("{:?}", self.params.rate_hz));
        put("substeps", self.params.substeps.to_string());
        put("start_time_ns", start_time_ns.to_string());
        for (name, v) in param_values(&self.params) {
            put(&format!("param.{name}"), value_text(&v));
        }
        for role in Role::ALL {
            put(
                &format!("topic.{}", role.key()),
                self.topics.get(role).into(),
            );
        }
        for (k, v) in &self.extra {
            put(&format!("extra.{k}"), v.clone());
        }
        m
    }

    /// Parse a `valve_sim` metadata record.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self, Error> {
        let get = |k: &str| m.get(k).cloned().ok_or(Error::MetaMissing(k.to_string()));
        let version = get("format_version")?;
        if version != FORMAT_VERSION {
            return Err(Error::MetaVersion(version));
        }
        let values: Vec<(String, ParamValue)> = m
            .iter()
            .filter_map(|(k, v)| k.strip_prefix("param.").map(|n| (n, v)))
            .map(|(n, v)| Ok((n.to_string(), parse_value(n, v)?)))
            .collect::<Result<_, ConfigError>>()?;
        let params = rebuild_params(&get("preset")?, &values)?;
        let topic = |role: Role| get(&format!("topic.{}", role.key()));
        let topics = TopicNames {
            command: topic(Role::Command)?,
            spool_position: topic(Role::SpoolPosition)?,
            mass_flow: topic(Role::MassFlow)?,
            chamber_pressure: topic(Role::ChamberPressure)?,
            state: topic(Role::State)?,
            schedule: topic(Role::Schedule)?,
        };
        let extra = m
            .iter()
            .filter_map(|(k, v)| k.strip_prefix("extra.").map(|k| (k.to_string(), v.clone())))
            .collect();
        Ok(RunInfo {
            source: get("source")?,
            node_name: get("node_name")?,
            namespace: get("namespace")?,
            clock_mode: get("clock_mode")?,
            params,
            topics,
            extra,
        })
    }
}

/// The ROS distro this binary was built for.
pub fn ros_distro() -> &'static str {
    if cfg!(feature = "humble") {
        "humble"
    } else if cfg!(feature = "jazzy") {
        "jazzy"
    } else {
        "kilted"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info() -> RunInfo {
        let mut params = ValveParams::preset("mpye_5_1_8_hf").unwrap();
        params
            .set("supply_pressure", &ParamValue::F64(600_000.1 + 1e-9))
            .unwrap();
        params.set("substeps", &ParamValue::I64(7)).unwrap();
        RunInfo {
            source: "node".into(),
            node_name: "v".into(),
            namespace: "/ns".into(),
            clock_mode: "sim".into(),
            params,
            topics: TopicNames::for_node("/ns", "v"),
            extra: BTreeMap::from([("real_time_factor".into(), "2.0".into())]),
        }
    }

    #[test]
    fn metadata_round_trip_is_exact() {
        let i = info();
        let m = i.to_metadata(42);
        assert_eq!(m["start_time_ns"], "42");
        assert_eq!(m["preset"], "mpye_5_1_8_hf");
        let back = RunInfo::from_metadata(&m).unwrap();
        assert_eq!(back, i);
        assert_eq!(
            back.params.supply_pressure.to_bits(),
            i.params.supply_pressure.to_bits()
        );
    }

    #[test]
    fn metadata_errors_name_the_problem() {
        let mut m = info().to_metadata(0);
        m.insert("param.substeps".into(), "many".into());
        let e = RunInfo::from_metadata(&m).unwrap_err().to_string();
        assert!(e.contains("substeps") && e.contains("many"), "{e}");
        m.insert("param.substeps".into(), "7".into());
        m.remove("preset");
        let e = RunInfo::from_metadata(&m).unwrap_err().to_string();
        assert!(e.contains("preset"), "{e}");
        m.insert("format_version".into(), "99".into());
        assert!(matches!(
            RunInfo::from_metadata(&m),
            Err(Error::MetaVersion(_))
        ));
    }

    #[test]
    fn rebuild_applies_values_in_any_order() {
        // Lower the supply below the preset's exhaust... only valid once exhaust is lowered too.
        let values = vec![
            ("supply_pressure".to_string(), ParamValue::F64(9.0e4)),
            ("exhaust_pressure".to_string(), ParamValue::F64(5.0e4)),
        ];
        let p = rebuild_params("mpye_5_1_8_hf", &values).unwrap();
        assert_eq!(p.supply_pressure, 9.0e4);
        assert_eq!(p.exhaust_pressure, 5.0e4);
    }
}
