//! ROS 2 params files (`--params-file`) and YAML parameter values (`-p name:=value`), as
//! rcl_yaml_param_parser reads them.

use std::path::Path;

use ros2_client::ParameterValue;
use serde_yaml_ng::Value;
use thiserror::Error;

use super::{Origin, ParamAssignment, RosArgsError};

/// A YAML value that is not a ROS parameter value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ValueError {
    #[error("number {0} does not fit a double")]
    Number(String),
    #[error("empty value")]
    Empty,
    #[error("a mapping is not a parameter value")]
    Mapping,
    #[error("YAML tag `{0}` is not supported")]
    Tag(String),
    #[error("an array's items must all have one type (bool, integer, double or string)")]
    MixedArray,
}

/// What is wrong with a params file (the path is added by [`RosArgsError::ParamsFile`]).
#[derive(Debug, Error)]
pub enum ParamsFileError {
    #[error(transparent)]
    Read(#[from] std::io::Error),
    #[error(transparent)]
    Yaml(#[from] serde_yaml_ng::Error),
    #[error("expected a mapping `<node>: {{ros__parameters: {{...}}}}`")]
    NotAMapping,
    #[error("node key {0} is not a string")]
    NodeKey(String),
    #[error("section `{0}` is not a mapping")]
    Section(String),
    #[error("key {key} in section `{section}` is not a string")]
    Key { section: String, key: String },
    #[error("section `{0}`: ros__parameters must be a mapping")]
    Parameters(String),
    #[error("parameter `{name}`: {source}")]
    Value {
        name: String,
        #[source]
        source: ValueError,
    },
}

/// Converts a YAML scalar or homogeneous sequence to a ROS parameter value, as rcl_yaml_param_parser
/// does (integers stay integers; `1.0`, `6e5` are doubles).
pub(super) fn yaml_to_parameter(v: &Value) -> Result<ParameterValue, ValueError> {
    Ok(match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64().unwrap_or_default()),
        Value::Number(n) => ParameterValue::Double(
            n.as_f64()
                .ok_or_else(|| ValueError::Number(n.to_string()))?,
        ),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Sequence(items) => {
            let scalars: Vec<ParameterValue> = items
                .iter()
                .map(yaml_to_parameter)
                .collect::<Result<_, _>>()?;
            collect_array(scalars)?
        }
        Value::Null => return Err(ValueError::Empty),
        Value::Mapping(_) => return Err(ValueError::Mapping),
        Value::Tagged(t) => return Err(ValueError::Tag(t.tag.to_string())),
    })
}

fn collect_array(items: Vec<ParameterValue>) -> Result<ParameterValue, ValueError> {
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
    Err(ValueError::MixedArray)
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

/// A YAML mapping key as text: strings as they are, anything else as YAML.
fn key_text(k: &Value) -> Result<String, serde_yaml_ng::Error> {
    match k {
        Value::String(s) => Ok(s.clone()),
        other => serde_yaml_ng::to_string(other).map(|s| s.trim().to_string()),
    }
}

/// Flattens `ros__parameters` of section `section` (nested mappings become dotted names).
fn flatten(
    section: &str,
    prefix: &str,
    v: &Value,
    out: &mut Vec<(String, Value)>,
) -> Result<(), ParamsFileError> {
    match v {
        Value::Mapping(m) => {
            for (k, child) in m {
                let k = key_text(k)?;
                let name = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(section, &name, child, out)?;
            }
            Ok(())
        }
        _ if prefix.is_empty() => Err(ParamsFileError::Parameters(section.to_string())),
        _ => {
            out.push((prefix.to_string(), v.clone()));
            Ok(())
        }
    }
}

/// Reads a ROS 2 params file and returns the assignments of every section matching `fqn`.
pub(super) fn read_params_file(
    path: &Path,
    fqn: &str,
) -> Result<Vec<ParamAssignment>, RosArgsError> {
    read(path, fqn).map_err(|source| RosArgsError::ParamsFile {
        path: path.to_path_buf(),
        source,
    })
}

fn read(path: &Path, fqn: &str) -> Result<Vec<ParamAssignment>, ParamsFileError> {
    let text = std::fs::read_to_string(path)?;
    let doc: Value = serde_yaml_ng::from_str(&text)?;
    let Value::Mapping(top) = doc else {
        return Err(ParamsFileError::NotAMapping);
    };
    let mut out = Vec::new();
    for (key, section) in &top {
        let key = match key {
            Value::String(s) => s,
            other => return Err(ParamsFileError::NodeKey(key_text(other)?)),
        };
        // A namespace may nest node sections: `/ns: {node: {ros__parameters: ...}}`.
        collect_section(key, section, fqn, path, &mut out)?;
    }
    Ok(out)
}

fn collect_section(
    key: &str,
    section: &Value,
    fqn: &str,
    path: &Path,
    out: &mut Vec<ParamAssignment>,
) -> Result<(), ParamsFileError> {
    let Value::Mapping(m) = section else {
        return Err(ParamsFileError::Section(key.to_string()));
    };
    for (k, v) in m {
        let Value::String(k) = k else {
            return Err(ParamsFileError::Key {
                section: key.to_string(),
                key: key_text(k)?,
            });
        };
        if k != "ros__parameters" {
            collect_section(&format!("{key}/{k}"), v, fqn, path, out)?;
            continue;
        }
        let Some(wildcard) = key_matches(key, fqn) else {
            continue;
        };
        let mut flat = Vec::new();
        flatten(key, "", v, &mut flat)?;
        for (name, value) in flat {
            let value = yaml_to_parameter(&value).map_err(|source| ParamsFileError::Value {
                name: name.clone(),
                source,
            })?;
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
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::tests::args;
    use super::*;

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
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("p.yaml");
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
    }

    #[test]
    fn malformed_files_are_rejected_naming_file_and_place() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("m.yaml");
        for (text, needle) in [
            ("valve_sim: 3\n", "section `valve_sim` is not a mapping"),
            (
                "1: {ros__parameters: {a: 1}}\n",
                "node key 1 is not a string",
            ),
            (
                "valve_sim:\n  ros__parameters: 5\n",
                "ros__parameters must be a mapping",
            ),
            (
                "valve_sim:\n  ros__parameters:\n    x: [1, \"a\"]\n",
                "parameter `x`: an array's items",
            ),
            ("- 1\n", "expected a mapping"),
        ] {
            std::fs::write(&f, text).unwrap();
            let e = read_params_file(&f, "/valve_sim").unwrap_err().to_string();
            assert!(e.contains("m.yaml") && e.contains(needle), "{text:?}: {e}");
        }
    }
}
