//! The node's command line: ROS 2 arguments (`--ros-args ... [--]`), as rcl parses them, plus
//! `ROS_DOMAIN_ID`. ros2-client parses none of this itself.
//!
//! Supported inside `--ros-args`: `-r`/`--remap` (`__node:=`, `__ns:=`, `from:=to`, and the
//! node-scoped `node:from:=to`), `-p`/`--param name:=yaml_value`, `--params-file FILE`,
//! `--log-level [name:=]LEVEL`, `--enable-/--disable-rosout-logs`, `--enable-/--disable-stdout-logs`.
//! Everything is checked before anything joins the network; any error is one line naming the
//! argument, and the process exits with code 2.

use std::path::{Path, PathBuf};

use ros2_client::ParameterValue;
use serde_yaml_ng::Value;
use thiserror::Error;

/// The default node name (`-r __node:=` changes it).
pub const DEFAULT_NODE_NAME: &str = "valve_sim";

/// Errors of the ROS command line; each names the offending argument or file.
#[derive(Debug, Error)]
pub enum RosArgsError {
    #[error("unknown argument `{0}` (valve_sim run takes only --ros-args ...; see `valve_sim run --help`)")]
    Unknown(String),
    #[error("`{0}` needs a value")]
    MissingValue(String),
    #[error("malformed {what} `{arg}`: {reason}")]
    Malformed {
        what: &'static str,
        arg: String,
        reason: String,
    },
    #[error("cannot read params file `{path}`: {reason}")]
    ParamsFile { path: PathBuf, reason: String },
    #[error("ROS_DOMAIN_ID=`{0}` is not an integer in 0..=232")]
    DomainId(String),
}

/// Log severity, as `--log-level` takes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    Debug,
    Info,
    Warn,
    Error,
    Fatal,
}

impl LogLevel {
    fn parse(s: &str) -> Option<Self> {
        Some(match s.to_ascii_lowercase().as_str() {
            "debug" => LogLevel::Debug,
            "info" => LogLevel::Info,
            "warn" | "warning" => LogLevel::Warn,
            "error" => LogLevel::Error,
            "fatal" => LogLevel::Fatal,
            _ => return None,
        })
    }
}

/// Where a parameter value came from, for error messages.
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    /// `-p name:=value`.
    CommandLine,
    /// A params file section whose key names this node (not a wildcard).
    File(PathBuf),
    /// A params file section matched through a wildcard (`/**`, `*`): shared by many nodes,
    /// so names this node does not know are skipped, not errors.
    WildcardFile(PathBuf),
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Origin::CommandLine => write!(f, "-p"),
            Origin::File(p) | Origin::WildcardFile(p) => write!(f, "params file {}", p.display()),
        }
    }
}

/// One parameter assignment from the command line or a params file, in application order.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamAssignment {
    pub name: String,
    pub value: ParameterValue,
    pub origin: Origin,
}

/// The parsed ROS command line.
#[derive(Debug, Clone, PartialEq)]
pub struct RosArgs {
    pub node_name: String,
    /// Absolute, without a trailing slash except for the root `/`.
    pub namespace: String,
    /// Name remapping rules `(from, to)` as given; resolved by [`RosArgs::resolve`].
    pub remaps: Vec<(String, String)>,
    /// Params files in order, then `-p` assignments (rcl applies `-p` last).
    params_files: Vec<PathBuf>,
    cli_params: Vec<(String, ParameterValue)>,
    pub log_level: LogLevel,
    pub rosout_logs: bool,
    pub stdout_logs: bool,
    pub domain_id: u16,
}

/// The ROS arguments, for `valve_sim run --help`.
pub const USAGE: &str = "\
ROS arguments: valve_sim [run] --ros-args [-r FROM:=TO] [-r __node:=NAME] [-r __ns:=/NS]
    [-p NAME:=YAML_VALUE] [--params-file FILE] [--log-level [NAME:=]LEVEL]
    [--enable-rosout-logs|--disable-rosout-logs] [--enable-stdout-logs|--disable-stdout-logs] [--]
The DDS domain is ROS_DOMAIN_ID (default 0). Parameters: README.md (The ROS 2 node), or
`ros2 param describe /valve_sim <name>` while it runs.";

impl RosArgs {
    /// Parses the arguments after `run` and the value of `ROS_DOMAIN_ID` (if set).
    pub fn parse(args: &[String], domain_env: Option<&str>) -> Result<Self, RosArgsError> {
        let mut out = RosArgs {
            node_name: DEFAULT_NODE_NAME.to_string(),
            namespace: "/".to_string(),
            remaps: Vec::new(),
            params_files: Vec::new(),
            cli_params: Vec::new(),
            log_level: LogLevel::Info,
            rosout_logs: true,
            stdout_logs: true,
            domain_id: parse_domain_id(domain_env)?,
        };
        let mut in_ros_args = false;
        let mut it = args.iter();
        while let Some(arg) = it.next() {
            if !in_ros_args {
                if arg != "--ros-args" {
                    return Err(RosArgsError::Unknown(arg.clone()));
                }
                in_ros_args = true;
                continue;
            }
            let mut value = |flag: &str| {
                it.next()
                    .cloned()
                    .ok_or_else(|| RosArgsError::MissingValue(flag.to_string()))
            };
            match arg.as_str() {
                "--" => in_ros_args = false,
                "--ros-args" => {}
                "-r" | "--remap" => {
                    let rule = value(arg)?;
                    out.add_remap(&rule)?;
                }
                "-p" | "--param" => {
                    let p = value(arg)?;
                    out.cli_params.push(parse_param_assignment(&p)?);
                }
                "--params-file" => out.params_files.push(PathBuf::from(value(arg)?)),
                "--log-level" => {
                    let v = value(arg)?;
                    // `--log-level LEVEL` or `--log-level logger_name:=LEVEL`; only this node's
                    // logger matters here.
                    let (logger, level) = match v.split_once(":=") {
                        Some((l, lv)) => (Some(l), lv),
                        None => (None, v.as_str()),
                    };
                    let level = LogLevel::parse(level).ok_or_else(|| RosArgsError::Malformed {
                        what: "--log-level",
                        arg: v.clone(),
                        reason: "level must be one of debug, info, warn, error, fatal".into(),
                    })?;
                    if logger.is_none_or(|l| l == out.node_name) {
                        out.log_level = level;
                    }
                }
                "--enable-rosout-logs" => out.rosout_logs = true,
                "--disable-rosout-logs" => out.rosout_logs = false,
                "--enable-stdout-logs" => out.stdout_logs = true,
                "--disable-stdout-logs" => out.stdout_logs = false,
                _ => return Err(RosArgsError::Unknown(arg.clone())),
            }
        }
        Ok(out)
    }

    fn add_remap(&mut self, rule: &str) -> Result<(), RosArgsError> {
        let malformed = |reason: &str| RosArgsError::Malformed {
            what: "remap rule",
            arg: rule.to_string(),
            reason: reason.to_string(),
        };
        let (from, to) = rule
            .split_once(":=")
            .ok_or_else(|| malformed("expected FROM:=TO"))?;
        // Node-scoped rule `node:from:=to` applies only to the node of that name.
        let (scope, from) = match from.split_once(':') {
            Some((node, f)) => (Some(node), f),
            None => (None, from),
        };
        if from.is_empty() || to.is_empty() {
            return Err(malformed("empty name"));
        }
        if scope.is_some_and(|s| s != self.node_name && s != DEFAULT_NODE_NAME) {
            return Ok(());
        }
        match from {
            "__node" | "__name" => {
                if !is_valid_token(to) {
                    return Err(malformed(
                        "a node name is letters, digits and underscores, not starting with a digit",
                    ));
                }
                self.node_name = to.to_string();
            }
            "__ns" => {
                let ns = if to.starts_with('/') {
                    to.to_string()
                } else {
                    format!("/{to}")
                };
                let ns = if ns.len() > 1 {
                    ns.trim_end_matches('/').to_string()
                } else {
                    ns
                };
                if ns != "/" && !ns[1..].split('/').all(is_valid_token) {
                    return Err(malformed("a namespace is /-separated valid tokens"));
                }
                self.namespace = ns;
            }
            _ => {
                for name in [from, to] {
                    check_name(name).map_err(|r| malformed(&r))?;
                }
                self.remaps.push((from.to_string(), to.to_string()));
            }
        }
        Ok(())
    }

    /// Fully qualified node name, e.g. `/muscle/flexor/valve_sim`.
    pub fn fully_qualified_name(&self) -> String {
        join(&self.namespace, &self.node_name)
    }

    /// Expands a topic or service name (relative, absolute or `~/private`) to its fully
    /// qualified form, then applies the first matching remap rule (compared after expansion, as
    /// rcl does).
    pub fn resolve(&self, name: &str) -> String {
        let fq = self.expand(name);
        self.remaps
            .iter()
            .find(|(from, _)| self.expand(from) == fq)
            .map(|(_, to)| self.expand(to))
            .unwrap_or(fq)
    }

    fn expand(&self, name: &str) -> String {
        if name.starts_with('/') {
            name.to_string()
        } else if name == "~" {
            self.fully_qualified_name()
        } else if let Some(rest) = name.strip_prefix("~/") {
            join(&self.fully_qualified_name(), rest)
        } else {
            join(&self.namespace, name)
        }
    }

    /// Every parameter assignment, in the order rcl applies them: params files in command-line
    /// order (sections in file order), then `-p`. Reads the files; an unreadable or malformed file
    /// is an error naming it.
    pub fn parameter_assignments(&self) -> Result<Vec<ParamAssignment>, RosArgsError> {
        let fqn = self.fully_qualified_name();
        let mut out = Vec::new();
        for path in &self.params_files {
            out.extend(read_params_file(path, &fqn)?);
        }
        out.extend(self.cli_params.iter().map(|(name, value)| ParamAssignment {
            name: name.clone(),
            value: value.clone(),
            origin: Origin::CommandLine,
        }));
        Ok(out)
    }
}

fn parse_domain_id(env: Option<&str>) -> Result<u16, RosArgsError> {
    match env.map(str::trim) {
        None | Some("") => Ok(0),
        Some(s) => s
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| RosArgsError::DomainId(s.to_string())),
    }
}

fn join(ns: &str, name: &str) -> String {
    if ns.ends_with('/') {
        format!("{ns}{name}")
    } else {
        format!("{ns}/{name}")
    }
}

/// A ROS name token: `[A-Za-z_][A-Za-z0-9_]*`.
fn is_valid_token(t: &str) -> bool {
    let mut chars = t.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A topic or service name: optional leading `/` or `~/`, then /-separated tokens.
fn check_name(name: &str) -> Result<(), String> {
    let body = name
        .strip_prefix("~/")
        .or_else(|| name.strip_prefix('/'))
        .unwrap_or(name);
    if name == "~" || body.split('/').all(is_valid_token) {
        Ok(())
    } else {
        Err(format!(
            "`{name}` is not a valid ROS name (/-separated tokens of letters, digits, underscores)"
        ))
    }
}

fn parse_param_assignment(arg: &str) -> Result<(String, ParameterValue), RosArgsError> {
    let malformed = |reason: String| RosArgsError::Malformed {
        what: "parameter",
        arg: arg.to_string(),
        reason,
    };
    let (name, value) = arg
        .split_once(":=")
        .ok_or_else(|| malformed("expected NAME:=VALUE".into()))?;
    if name.is_empty() || !name.split('.').all(is_valid_token) {
        return Err(malformed(format!("`{name}` is not a valid parameter name")));
    }
    let yaml: Value =
        serde_yaml_ng::from_str(value).map_err(|e| malformed(format!("value is not YAML: {e}")))?;
    let value = yaml_to_parameter(&yaml).map_err(malformed)?;
    Ok((name.to_string(), value))
}

/// Converts a YAML scalar or homogeneous sequence to a ROS parameter value, as rcl_yaml_param_parser
/// does (integers stay integers; `1.0`, `6e5` are doubles).
pub fn yaml_to_parameter(v: &Value) -> Result<ParameterValue, String> {
    Ok(match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64().unwrap_or_default()),
        Value::Number(n) => ParameterValue::Double(
            n.as_f64()
                .ok_or_else(|| format!("number {n} does not fit a double"))?,
        ),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Sequence(items) => {
            let scalars: Vec<ParameterValue> = items
                .iter()
                .map(yaml_to_parameter)
                .collect::<Result<_, _>>()?;
            collect_array(scalars)?
        }
        Value::Null => return Err("empty value".into()),
        Value::Mapping(_) => return Err("a mapping is not a parameter value".into()),
        Value::Tagged(t) => return Err(format!("YAML tag `{}` is not supported", t.tag)),
    })
}

fn collect_array(items: Vec<ParameterValue>) -> Result<ParameterValue, String> {
    macro_rules! all {
        ($variant:ident, $array:ident) => {
            if items
                .iter()
                .all(|i| matches!(i, ParameterValue::$variant(_)))
            {
                return Ok(ParameterValue::$array(
                    items
                        .into_iter()
                        .filter_map(|i| match i {
                            ParameterValue::$variant(x) => Some(x),
                            _ => None,
                        })
                        .collect(),
                ));
            }
        };
    }
    all!(Boolean, BooleanArray);
    all!(Integer, IntegerArray);
    all!(Double, DoubleArray);
    all!(String, StringArray);
    Err("an array's items must all have one type (bool, integer, double or string)".into())
}

/// Does a params-file node key (`/**`, `/**/valve_sim`, `/ns/*`, `valve_sim`, ...) match the
/// node's fully qualified name? `**` matches any number of tokens, `*` exactly one.
/// Returns `None` if it does not match, `Some(true)` if it matched through a wildcard.
fn key_matches(key: &str, fqn: &str) -> Option<bool> {
    fn rec(pat: &[&str], name: &[&str]) -> bool {
        match pat.split_first() {
            None => name.is_empty(),
            Some((&"**", rest)) => (0..=name.len()).any(|i| rec(rest, &name[i..])),
            Some((p, rest)) => name
                .split_first()
                .is_some_and(|(n, nrest)| (*p == "*" || p == n) && rec(rest, nrest)),
        }
    }
    let key = key.trim_start_matches('/');
    let pat: Vec<&str> = key.split('/').filter(|t| !t.is_empty()).collect();
    let name: Vec<&str> = fqn.split('/').filter(|t| !t.is_empty()).collect();
    rec(&pat, &name).then(|| pat.iter().any(|p| p.contains('*')))
}

/// Flattens `ros__parameters` (nested mappings become dotted names).
fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) -> Result<(), String> {
    match v {
        Value::Mapping(m) => {
            for (k, child) in m {
                let k = match k {
                    Value::String(s) => s.clone(),
                    other => serde_yaml_ng::to_string(other)
                        .map(|s| s.trim().to_string())
                        .map_err(|e| e.to_string())?,
                };
                let name = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, child, out)?;
            }
            Ok(())
        }
        _ if prefix.is_empty() => Err("ros__parameters must be a mapping".into()),
        _ => {
            out.push((prefix.to_string(), v.clone()));
            Ok(())
        }
    }
}

/// Reads a ROS 2 params file and returns the assignments of every section matching `fqn`.
pub fn read_params_file(path: &Path, fqn: &str) -> Result<Vec<ParamAssignment>, RosArgsError> {
    let err = |reason: String| RosArgsError::ParamsFile {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let doc: Value = serde_yaml_ng::from_str(&text).map_err(|e| err(e.to_string()))?;
    let Value::Mapping(top) = doc else {
        return Err(err(
            "expected a mapping `<node>: {ros__parameters: {...}}`".into()
        ));
    };
    let mut out = Vec::new();
    for (key, section) in &top {
        let key = key
            .as_str()
            .ok_or_else(|| err(format!("node key {key:?} is not a string")))?;
        // A namespace may nest node sections: `/ns: {node: {ros__parameters: ...}}`.
        collect_section(key, section, fqn, path, &mut out).map_err(err)?;
    }
    Ok(out)
}

fn collect_section(
    key: &str,
    section: &Value,
    fqn: &str,
    path: &Path,
    out: &mut Vec<ParamAssignment>,
) -> Result<(), String> {
    let Value::Mapping(m) = section else {
        return Err(format!("section `{key}` is not a mapping"));
    };
    for (k, v) in m {
        let k = k
            .as_str()
            .ok_or_else(|| format!("key {k:?} in section `{key}` is not a string"))?;
        if k == "ros__parameters" {
            let Some(wildcard) = key_matches(key, fqn) else {
                continue;
            };
            let mut flat = Vec::new();
            flatten("", v, &mut flat).map_err(|e| format!("section `{key}`: {e}"))?;
            for (name, value) in flat {
                let value =
                    yaml_to_parameter(&value).map_err(|e| format!("parameter `{name}`: {e}"))?;
                out.push(ParamAssignment {
                    name,
                    value,
                    origin: if wildcard {
                        Origin::WildcardFile(path.to_path_buf())
                    } else {
                        Origin::File(path.to_path_buf())
                    },
                });
            }
        } else {
            collect_section(&format!("{key}/{k}"), v, fqn, path, out)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(a: &[&str]) -> Result<RosArgs, RosArgsError> {
        let v: Vec<String> = a.iter().map(|s| s.to_string()).collect();
        RosArgs::parse(&v, None)
    }

    #[test]
    fn defaults() {
        let a = args(&[]).unwrap();
        assert_eq!(a.fully_qualified_name(), "/valve_sim");
        assert_eq!(a.resolve("state"), "/state");
        assert_eq!(a.resolve("~/reset"), "/valve_sim/reset");
        assert_eq!(a.domain_id, 0);
    }

    #[test]
    fn node_ns_and_topic_remaps() {
        let a = args(&[
            "--ros-args",
            "-r",
            "__node:=flexor",
            "-r",
            "__ns:=/arm/muscles/",
            "-r",
            "command_voltage:=/cmd",
            "--remap",
            "/arm/muscles/state:=valve_state",
            "-r",
            "other_node:state:=ignored",
        ])
        .unwrap();
        assert_eq!(a.fully_qualified_name(), "/arm/muscles/flexor");
        assert_eq!(a.resolve("command_voltage"), "/cmd");
        assert_eq!(a.resolve("state"), "/arm/muscles/valve_state");
        assert_eq!(a.resolve("mass_flow"), "/arm/muscles/mass_flow");
        assert_eq!(a.resolve("~/step"), "/arm/muscles/flexor/step");
        assert_eq!(a.resolve("/diagnostics"), "/diagnostics");
    }

    #[test]
    fn params_are_yaml_values() {
        let a = args(&[
            "--ros-args",
            "-p",
            "supply_pressure:=6e5",
            "-p",
            "substeps:=20",
            "-p",
            "record:=false",
            "-p",
            "preset:=mpye_5_m5",
            "-p",
            "flow_model:='series'",
        ])
        .unwrap();
        let p = a.parameter_assignments().unwrap();
        let vals: Vec<_> = p
            .iter()
            .map(|p| (p.name.as_str(), p.value.clone()))
            .collect();
        assert_eq!(
            vals,
            vec![
                ("supply_pressure", ParameterValue::Double(6e5)),
                ("substeps", ParameterValue::Integer(20)),
                ("record", ParameterValue::Boolean(false)),
                ("preset", ParameterValue::String("mpye_5_m5".into())),
                ("flow_model", ParameterValue::String("series".into())),
            ]
        );
    }

    #[test]
    fn errors_name_the_argument() {
        let e = args(&["--bogus"]).unwrap_err().to_string();
        assert!(e.contains("--bogus"), "{e}");
        let e = args(&["--ros-args", "--frobnicate"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("--frobnicate"), "{e}");
        let e = args(&["--ros-args", "-p", "supply_pressure"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("supply_pressure") && e.contains("NAME:=VALUE"),
            "{e}"
        );
        let e = args(&["--ros-args", "-p"]).unwrap_err().to_string();
        assert!(e.contains("-p"), "{e}");
        let e = args(&["--ros-args", "-r", "__node:=9lives"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("9lives"), "{e}");
        let e = args(&["--ros-args", "--log-level", "loud"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("loud"), "{e}");
        let e = RosArgs::parse(&[], Some("300")).unwrap_err().to_string();
        assert!(e.contains("300"), "{e}");
        let a = args(&["--ros-args", "--params-file", "/nonexistent/p.yaml"]).unwrap();
        let e = a.parameter_assignments().unwrap_err().to_string();
        assert!(e.contains("/nonexistent/p.yaml"), "{e}");
    }

    #[test]
    fn log_level_and_domain() {
        let a = args(&["--ros-args", "--log-level", "DEBUG"]).unwrap();
        assert_eq!(a.log_level, LogLevel::Debug);
        let a = args(&["--ros-args", "--log-level", "rcl:=debug"]).unwrap();
        assert_eq!(a.log_level, LogLevel::Info);
        let a = args(&["--ros-args", "--log-level", "valve_sim:=warn"]).unwrap();
        assert_eq!(a.log_level, LogLevel::Warn);
        assert_eq!(RosArgs::parse(&[], Some("42")).unwrap().domain_id, 42);
    }

    #[test]
    fn wildcard_keys() {
        assert_eq!(key_matches("/**", "/valve_sim"), Some(true));
        assert_eq!(key_matches("/**", "/a/b/valve_sim"), Some(true));
        assert_eq!(key_matches("/**/valve_sim", "/a/b/valve_sim"), Some(true));
        assert_eq!(key_matches("/**/valve_sim", "/valve_sim"), Some(true));
        assert_eq!(key_matches("/**/valve_sim", "/a/other"), None);
        assert_eq!(key_matches("/a/*", "/a/valve_sim"), Some(true));
        assert_eq!(key_matches("/a/*", "/a/b/valve_sim"), None);
        assert_eq!(key_matches("valve_sim", "/valve_sim"), Some(false));
        assert_eq!(key_matches("/a/valve_sim", "/a/valve_sim"), Some(false));
        assert_eq!(key_matches("/a/valve_sim", "/valve_sim"), None);
    }

    #[test]
    fn params_file_sections_in_order() {
        let dir = std::env::temp_dir().join(format!("valve_sim_ros_args_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("p.yaml");
        std::fs::write(
            &f,
            "/**:\n  ros__parameters:\n    use_sim_time: false\n    supply_pressure: 500000\n\
             /arm:\n  flexor:\n    ros__parameters:\n      supply_pressure: 6.0e5\n      gains:\n        k: [1, 2]\n\
             /arm/extensor:\n  ros__parameters:\n    supply_pressure: 7.0e5\n",
        )
        .unwrap();
        let a = args(&[
            "--ros-args",
            "-r",
            "__ns:=/arm",
            "-r",
            "__node:=flexor",
            "--params-file",
            f.to_str().unwrap(),
            "-p",
            "supply_pressure:=650000.0",
        ])
        .unwrap();
        let p = a.parameter_assignments().unwrap();
        let names: Vec<_> = p
            .iter()
            .map(|p| (p.name.as_str(), p.value.clone(), &p.origin))
            .collect();
        let wild = Origin::WildcardFile(f.clone());
        let exact = Origin::File(f.clone());
        assert_eq!(
            names,
            vec![
                ("use_sim_time", ParameterValue::Boolean(false), &wild),
                ("supply_pressure", ParameterValue::Integer(500000), &wild),
                ("supply_pressure", ParameterValue::Double(6e5), &exact),
                ("gains.k", ParameterValue::IntegerArray(vec![1, 2]), &exact),
                (
                    "supply_pressure",
                    ParameterValue::Double(650000.0),
                    &Origin::CommandLine
                ),
            ]
        );
        std::fs::write(&f, "/**: [1, 2\n").unwrap();
        let e = a.parameter_assignments().unwrap_err().to_string();
        assert!(e.contains("p.yaml"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
