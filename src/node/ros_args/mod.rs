//! The node's command line: ROS 2 arguments (`--ros-args ... [--]`), as rcl parses them, plus
//! `ROS_DOMAIN_ID`. ros2-client parses none of this itself.
//!
//! Supported inside `--ros-args`: `-r`/`--remap` (`__node:=`, `__ns:=`, `from:=to`, and the
//! node-scoped `node:from:=to`), `-p`/`--param name:=yaml_value`, `--params-file FILE`,
//! `--log-level [name:=]LEVEL`, `--enable-/--disable-rosout-logs`, `--enable-/--disable-stdout-logs`.
//! Everything is checked before anything joins the network; any error is one line naming the
//! argument, and the process exits with code 2.

mod names;
mod params_file;

use std::path::PathBuf;

use ros2_client::{ros2::LogLevel, ParameterValue};
use thiserror::Error;

use params_file::{read_params_file, yaml_to_parameter};
pub use params_file::{ParamsFileError, ValueError};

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
        #[source]
        reason: Malformed,
    },
    #[error("cannot read params file `{path}`: {source}")]
    ParamsFile {
        path: PathBuf,
        #[source]
        source: ParamsFileError,
    },
    #[error("ROS_DOMAIN_ID=`{0}` is not an integer in 0..=232")]
    DomainId(String),
}

impl RosArgsError {
    /// A constructor of [`RosArgsError::Malformed`] for argument `arg`, a `what`.
    fn malformed<'a>(what: &'static str, arg: &'a str) -> impl Fn(Malformed) -> Self + 'a {
        move |reason| RosArgsError::Malformed {
            what,
            arg: arg.to_string(),
            reason,
        }
    }
}

/// Why an argument is malformed.
#[derive(Debug, Error)]
pub enum Malformed {
    #[error("expected FROM:=TO")]
    ExpectedRemap,
    #[error("empty name")]
    EmptyName,
    #[error("a node name is letters, digits and underscores, not starting with a digit")]
    NodeName,
    #[error("a namespace is /-separated valid tokens")]
    Namespace,
    #[error("`{0}` is not a valid ROS name (/-separated tokens of letters, digits, underscores)")]
    Name(String),
    #[error("expected NAME:=VALUE")]
    ExpectedParam,
    #[error("`{0}` is not a valid parameter name")]
    ParamName(String),
    #[error("value is not YAML: {0}")]
    Yaml(#[source] serde_yaml_ng::Error),
    #[error(transparent)]
    Value(#[from] ValueError),
    #[error("level must be one of debug, info, warn, error, fatal")]
    LogLevel,
}

/// `--log-level` values (case-insensitive, `warning` = `warn`).
fn parse_log_level(s: &str) -> Option<LogLevel> {
    Some(match s.to_ascii_lowercase().as_str() {
        "debug" => LogLevel::Debug,
        "info" => LogLevel::Info,
        "warn" | "warning" => LogLevel::Warn,
        "error" => LogLevel::Error,
        "fatal" => LogLevel::Fatal,
        _ => return None,
    })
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
        // `--log-level [logger:=]LEVEL` in order; resolved once the node's name is known.
        let mut levels = Vec::new();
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
                    let level = parse_log_level(level).ok_or_else(|| {
                        RosArgsError::malformed("--log-level", &v)(Malformed::LogLevel)
                    })?;
                    levels.push((logger.map(str::to_string), level));
                }
                "--enable-rosout-logs" => out.rosout_logs = true,
                "--disable-rosout-logs" => out.rosout_logs = false,
                "--enable-stdout-logs" => out.stdout_logs = true,
                "--disable-stdout-logs" => out.stdout_logs = false,
                _ => return Err(RosArgsError::Unknown(arg.clone())),
            }
        }
        out.log_level = out.node_log_level(&levels);
        Ok(out)
    }

    /// As rcutils: the last level given for this node's logger ([`RosArgs::logger_name`]) or,
    /// failing that, for its nearest dotted ancestor (`arm` for `arm.valve_sim`), else the last
    /// default level, else INFO; where `-r __ns:=`/`__node:=` stand does not matter.
    fn node_log_level(&self, levels: &[(Option<String>, LogLevel)]) -> LogLevel {
        let last = |logger: Option<&str>| {
            levels
                .iter()
                .rev()
                .find(|(l, _)| l.as_deref() == logger)
                .map(|(_, level)| *level)
        };
        let name = self.logger_name();
        let mut logger = Some(name.as_str());
        std::iter::from_fn(|| {
            let l = logger?;
            logger = l.rsplit_once('.').map(|(parent, _)| parent);
            Some(l)
        })
        .find_map(|l| last(Some(l)))
        .or_else(|| last(None))
        .unwrap_or(LogLevel::Info)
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

fn parse_param_assignment(arg: &str) -> Result<(String, ParameterValue), RosArgsError> {
    let malformed = RosArgsError::malformed("parameter", arg);
    let (name, value) = arg
        .split_once(":=")
        .ok_or_else(|| malformed(Malformed::ExpectedParam))?;
    if name.is_empty() || !name.split('.').all(names::is_valid_token) {
        return Err(malformed(Malformed::ParamName(name.to_string())));
    }
    let yaml = serde_yaml_ng::from_str(value).map_err(|e| malformed(Malformed::Yaml(e)))?;
    let value = yaml_to_parameter(&yaml).map_err(|e| malformed(e.into()))?;
    Ok((name.to_string(), value))
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) fn args(a: &[&str]) -> Result<RosArgs, RosArgsError> {
        let v: Vec<String> = a.iter().map(|s| s.to_string()).collect();
        RosArgs::parse(&v, None)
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
    fn per_logger_level_matches_the_rcl_logger_name_with_dots() {
        // rcl's logger of /arm/valve_sim is `arm.valve_sim`; the level for it beats the
        // default in any order, also when `__ns` comes after it.
        let a = args(&[
            "--ros-args",
            "--log-level",
            "arm.valve_sim:=debug",
            "--log-level",
            "warn",
            "-r",
            "__ns:=/arm",
        ])
        .unwrap();
        assert_eq!(a.logger_name(), "arm.valve_sim");
        assert_eq!(a.log_level, LogLevel::Debug);
        let a = args(&[
            "--ros-args",
            "-r",
            "__ns:=/arm",
            "--log-level",
            "valve_sim:=debug",
        ]);
        assert_eq!(a.unwrap().log_level, LogLevel::Info);
        let a = args(&["--ros-args", "-r", "__ns:=/a/b", "-r", "__node:=v"]).unwrap();
        assert_eq!(a.logger_name(), "a.b.v");
        let a = args(&["--ros-args", "-r", "__ns:=/a/b", "--log-level", "a:=error"]);
        assert_eq!(a.unwrap().log_level, LogLevel::Error);
    }
}
