//! Name resolution as rcl does it: the node's name and namespace (`-r __node:=`, `-r __ns:=`),
//! topic and service remapping (`-r from:=to`, node-scoped `node:from:=to`) and the expansion of
//! relative and `~/private` names.

use super::{Malformed, RosArgs, RosArgsError, DEFAULT_NODE_NAME};

impl RosArgs {
    pub(super) fn add_remap(&mut self, rule: &str) -> Result<(), RosArgsError> {
        let malformed = RosArgsError::malformed("remap rule", rule);
        let (from, to) = rule
            .split_once(":=")
            .ok_or_else(|| malformed(Malformed::ExpectedRemap))?;
        // Node-scoped rule `node:from:=to` applies only to the node of that name.
        let (scope, from) = match from.split_once(':') {
            Some((node, f)) => (Some(node), f),
            None => (None, from),
        };
        if from.is_empty() || to.is_empty() {
            return Err(malformed(Malformed::EmptyName));
        }
        if scope.is_some_and(|s| s != self.node_name && s != DEFAULT_NODE_NAME) {
            return Ok(());
        }
        match from {
            "__node" | "__name" => {
                if !is_valid_token(to) {
                    return Err(malformed(Malformed::NodeName));
                }
                self.node_name = to.to_string();
            }
            "__ns" => {
                self.namespace = namespace(to).ok_or_else(|| malformed(Malformed::Namespace))?
            }
            _ => {
                for name in [from, to] {
                    check_name(name).map_err(&malformed)?;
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

    /// The node's logger name as rcl makes it: the namespace without its leading `/`, its
    /// separators and the one before the node name as dots (`/arm/valve_sim` logs as
    /// `arm.valve_sim`, `/valve_sim` as `valve_sim`). Console lines, `/rosout`'s `name` and
    /// `--log-level NAME:=LEVEL` use it.
    pub fn logger_name(&self) -> String {
        let ns = self.namespace.trim_matches('/');
        if ns.is_empty() {
            self.node_name.clone()
        } else {
            format!("{}.{}", ns.replace('/', "."), self.node_name)
        }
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
}

/// A `__ns:=` value as an absolute namespace without a trailing slash, or `None` if invalid.
fn namespace(to: &str) -> Option<String> {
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
    (ns == "/" || ns[1..].split('/').all(is_valid_token)).then_some(ns)
}

fn join(ns: &str, name: &str) -> String {
    if ns.ends_with('/') {
        format!("{ns}{name}")
    } else {
        format!("{ns}/{name}")
    }
}

/// A ROS name token: `[A-Za-z_][A-Za-z0-9_]*`.
pub(super) fn is_valid_token(t: &str) -> bool {
    let mut chars = t.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A topic or service name: optional leading `/` or `~/`, then /-separated tokens.
fn check_name(name: &str) -> Result<(), Malformed> {
    let body = name
        .strip_prefix("~/")
        .or_else(|| name.strip_prefix('/'))
        .unwrap_or(name);
    if name == "~" || body.split('/').all(is_valid_token) {
        Ok(())
    } else {
        Err(Malformed::Name(name.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::args;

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
    fn malformed_names_are_rejected_naming_the_rule() {
        for (rule, needle) in [
            ("__node:=9lives", "not starting with a digit"),
            ("__ns:=/9a", "namespace"),
            ("a:=9b", "`9b` is not a valid ROS name"),
            (":=b", "empty name"),
            ("state", "FROM:=TO"),
        ] {
            let e = args(&["--ros-args", "-r", rule]).unwrap_err().to_string();
            assert!(e.contains(rule) && e.contains(needle), "{rule}: {e}");
        }
        assert_eq!(
            args(&["--ros-args", "-r", "__ns:=/"]).unwrap().namespace,
            "/"
        );
    }
}
