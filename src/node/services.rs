//! The node's services: the six `rcl_interfaces` parameter services (served here rather than by
//! ros2-client's spinner, whose `describe_parameters` has no descriptions, ranges or read-only
//! flags), `~/reset` (std_srvs/Trigger) and `~/step` (valve_sim_msgs/Step, lock-step mode).

use std::future::Future;
use std::sync::{mpsc::SyncSender, Arc, Mutex};

use ros2_client::{
    parameters::{raw, ParameterType},
    rcl_interfaces::*,
    Message, Name, Node, ParameterValue, Publisher, QosProfile, Server, ServiceMapping,
    ServiceTypeName,
};
use tokio::sync::oneshot;

use crate::msgs::{Header, StepRequest, StepResponse, TriggerRequest, TriggerResponse, ValveState};

use super::log::{Logger, Severity};
use super::params::{Config, Descriptor};
use super::rt::{now_stamp, Control, Error as StepError};

/// The parameter state shared by the services; the loop gets a copy of each accepted change.
pub struct ParamState {
    pub config: Mutex<Config>,
    pub control: SyncSender<Control>,
    pub events: Publisher<raw::ParameterEvent>,
    pub node_fqn: String,
    pub log: Arc<Logger>,
}

fn ptype_raw(t: ParameterType) -> u8 {
    t as u8
}

/// `list_parameters`, with rclcpp's prefix and depth rules (depth 0 = unlimited).
pub fn list(names: &[String], prefixes: &[String], depth: u64) -> ListParametersResult {
    let within_depth =
        |rest: &str, base: u64| depth == 0 || rest.matches('.').count() as u64 + base < depth;
    let selected: Vec<String> = names
        .iter()
        .filter(|n| {
            if prefixes.is_empty() {
                return within_depth(n, 0);
            }
            prefixes.iter().any(|p| {
                n.as_str() == p
                    || n.strip_prefix(p.as_str())
                        .and_then(|r| r.strip_prefix('.'))
                        .is_some_and(|r| within_depth(r, 1))
            })
        })
        .cloned()
        .collect();
    let mut found_prefixes: Vec<String> = selected
        .iter()
        .filter_map(|n| n.rsplit_once('.').map(|(p, _)| p.to_string()))
        .collect();
    found_prefixes.sort();
    found_prefixes.dedup();
    ListParametersResult {
        names: selected,
        prefixes: found_prefixes,
    }
}

fn descriptor_raw(name: &str, d: Option<Descriptor>) -> raw::ParameterDescriptor {
    match d {
        Some(d) => raw::ParameterDescriptor {
            name: d.name,
            r#type: ptype_raw(d.ptype),
            description: d.description,
            additional_constraints: d.additional_constraints,
            read_only: d.read_only,
            dynamic_typing: false,
            floating_point_range: d
                .float_range
                .map(|(from_value, to_value)| raw::FloatingPointRange {
                    from_value,
                    to_value,
                    step: 0.0,
                })
                .into_iter()
                .collect(),
            integer_range: d
                .int_range
                .map(|(from_value, to_value)| raw::IntegerRange {
                    from_value,
                    to_value,
                    step: 1,
                })
                .into_iter()
                .collect(),
        },
        None => raw::ParameterDescriptor {
            name: name.to_string(),
            r#type: ptype_raw(ParameterType::NotSet),
            description: String::new(),
            additional_constraints: String::new(),
            read_only: true,
            dynamic_typing: false,
            floating_point_range: vec![],
            integer_range: vec![],
        },
    }
}

fn result(r: Result<(), String>) -> raw::SetParametersResult {
    match r {
        Ok(()) => raw::SetParametersResult {
            successful: true,
            reason: String::new(),
        },
        Err(reason) => raw::SetParametersResult {
            successful: false,
            reason,
        },
    }
}

impl ParamState {
    fn get(&self, names: &[String]) -> Vec<raw::ParameterValue> {
        let c = self.config.lock().unwrap_or_else(|e| e.into_inner());
        names
            .iter()
            .map(|n| c.get(n).unwrap_or(ParameterValue::NotSet).into())
            .collect()
    }

    fn types(&self, names: &[String]) -> Vec<u8> {
        let c = self.config.lock().unwrap_or_else(|e| e.into_inner());
        names
            .iter()
            .map(|n| {
                c.get(n)
                    .map(|v| ParameterValue::to_parameter_type_raw(&v))
                    .unwrap_or(0)
            })
            .collect()
    }

    /// Applies `changes` all or nothing; on success hands the new configuration to the loop
    /// (effective at its next tick), publishes a ParameterEvent and logs each change.
    pub fn set(&self, changes: Vec<(String, ParameterValue)>) -> Result<(), String> {
        let mut c = self.config.lock().unwrap_or_else(|e| e.into_inner());
        let next = c.with_all(&changes)?;
        self.control
            .try_send(Control::Config {
                config: Box::new(next.clone()),
                changes: changes.clone(),
            })
            .map_err(|_| "the node is busy (control queue full); try again".to_string())?;
        *c = next;
        drop(c);
        for (name, value) in &changes {
            self.log.log(
                Severity::Info,
                &format!(
                    "parameter {name} = {} (from the next tick)",
                    show_value(value)
                ),
            );
        }
        let event = raw::ParameterEvent {
            stamp: now_stamp_builtin(),
            node: self.node_fqn.clone(),
            new_parameters: vec![],
            changed_parameters: changes
                .into_iter()
                .map(|(name, value)| raw::Parameter {
                    name,
                    value: value.into(),
                })
                .collect(),
            deleted_parameters: vec![],
        };
        let _ = self.events.publish(event);
        Ok(())
    }
}

fn now_stamp_builtin() -> ros2_client::builtin_interfaces::Time {
    let t = now_stamp();
    ros2_client::builtin_interfaces::Time::new(t.sec, t.nanosec)
}

/// A parameter value as a user would type it.
pub fn show_value(v: &ParameterValue) -> String {
    match v {
        ParameterValue::Boolean(b) => b.to_string(),
        ParameterValue::Integer(i) => i.to_string(),
        ParameterValue::Double(d) => d.to_string(),
        ParameterValue::String(s) => s.clone(),
        other => format!("{other:?}"),
    }
}

/// Service QoS (rmw's services default: reliable, volatile, keep last 10).
fn service_qos() -> QosProfile {
    QosProfile::publisher_default().history(ros2_client::qos::History::KeepLast { depth: 10 })
}

fn server<Req: Message + Clone + 'static, Resp: Message + 'static>(
    node: &mut Node,
    name: &str,
    pkg: &str,
    ty: &str,
) -> Result<Server<Req, Resp>, String> {
    let n = Name::parse(name).map_err(|e| format!("service name `{name}`: {e:?}"))?;
    node.create_server(
        ServiceMapping::Enhanced,
        &n,
        &ServiceTypeName::new(pkg, ty),
        service_qos(),
        service_qos(),
    )
    .map_err(|e| format!("service `{name}`: {e:?}"))
}

/// Answers requests forever (until the runtime shuts down).
async fn serve<Req, Resp, F, Fut>(server: Server<Req, Resp>, log: Arc<Logger>, mut handle: F)
where
    Req: Message + Clone + 'static,
    Resp: Message + 'static,
    F: FnMut(Req) -> Fut,
    Fut: Future<Output = Resp>,
{
    loop {
        match server.async_receive_request().await {
            Ok((id, req)) => {
                let resp = handle(req).await;
                if let Err(e) = server.async_send_response(id, resp).await {
                    log.log(Severity::Warn, &format!("service response failed: {e:?}"));
                }
            }
            Err(e) => log.log(Severity::Warn, &format!("bad service request: {e:?}")),
        }
    }
}

/// The `(name, value)` pairs of a set request.
fn changes(r: SetParametersRequest) -> Vec<(String, ParameterValue)> {
    r.parameter
        .into_iter()
        .map(|rp| {
            let p = ros2_client::Parameter::from(rp);
            (p.name, p.value)
        })
        .collect()
}

/// A service's serving loop, to be spawned.
pub type Task = std::pin::Pin<Box<dyn Future<Output = ()> + Send>>;

/// Creates every service of the node and returns the futures that serve them.
pub fn create(
    node: &mut Node,
    resolve: &dyn Fn(&str) -> String,
    params: Arc<ParamState>,
    control: SyncSender<Control>,
    log: Arc<Logger>,
    frame_id: String,
) -> Result<Vec<Task>, String> {
    let fqn = params.node_fqn.clone();
    let p = |s: &str| format!("{fqn}/{s}");
    let mut tasks: Vec<Task> = Vec::new();

    let s = server::<GetParametersRequest, GetParametersResponse>(
        node,
        &p("get_parameters"),
        "rcl_interfaces",
        "GetParameters",
    )?;
    let ps = params.clone();
    tasks.push(Box::pin(serve(
        s,
        log.clone(),
        move |r: GetParametersRequest| {
            let values = ps.get(&r.names);
            async move { GetParametersResponse { values } }
        },
    )));

    let s = server::<GetParameterTypesRequest, GetParameterTypesResponse>(
        node,
        &p("get_parameter_types"),
        "rcl_interfaces",
        "GetParameterTypes",
    )?;
    let ps = params.clone();
    tasks.push(Box::pin(serve(
        s,
        log.clone(),
        move |r: GetParameterTypesRequest| {
            let values = ps.types(&r.names);
            async move { GetParameterTypesResponse { values } }
        },
    )));

    let s = server::<ListParametersRequest, ListParametersResponse>(
        node,
        &p("list_parameters"),
        "rcl_interfaces",
        "ListParameters",
    )?;
    tasks.push(Box::pin(serve(
        s,
        log.clone(),
        |r: ListParametersRequest| {
            let result = list(&Config::names(), &r.prefixes, r.depth);
            async move { ListParametersResponse { result } }
        },
    )));

    let s = server::<DescribeParametersRequest, DescribeParametersResponse>(
        node,
        &p("describe_parameters"),
        "rcl_interfaces",
        "DescribeParameters",
    )?;
    tasks.push(Box::pin(serve(
        s,
        log.clone(),
        |r: DescribeParametersRequest| {
            let values = r
                .names
                .iter()
                .map(|n| descriptor_raw(n, Config::describe(n)))
                .collect();
            async move { DescribeParametersResponse { values } }
        },
    )));

    // set_parameters: each parameter on its own (as rclcpp does).
    let s = server::<SetParametersRequest, SetParametersResponse>(
        node,
        &p("set_parameters"),
        "rcl_interfaces",
        "SetParameters",
    )?;
    let ps = params.clone();
    tasks.push(Box::pin(serve(
        s,
        log.clone(),
        move |r: SetParametersRequest| {
            let results = changes(r)
                .into_iter()
                .map(|c| result(ps.set(vec![c])))
                .collect();
            async move { SetParametersResponse { results } }
        },
    )));

    // set_parameters_atomically: same request layout (a sequence of Parameter), one result.
    let s = server::<SetParametersRequest, SetParametersAtomicallyResponse>(
        node,
        &p("set_parameters_atomically"),
        "rcl_interfaces",
        "SetParametersAtomically",
    )?;
    let ps = params.clone();
    tasks.push(Box::pin(serve(
        s,
        log.clone(),
        move |r: SetParametersRequest| {
            let result = result(ps.set(changes(r)));
            async move { SetParametersAtomicallyResponse { result } }
        },
    )));

    let s = server::<TriggerRequest, TriggerResponse>(
        node,
        &resolve("~/reset"),
        "std_srvs",
        "Trigger",
    )?;
    let (ctl, lg) = (control.clone(), log.clone());
    tasks.push(Box::pin(serve(
        s,
        log.clone(),
        move |_r: TriggerRequest| {
            let (ctl, lg) = (ctl.clone(), lg.clone());
            async move {
                let (tx, rx) = oneshot::channel();
                let sent = ctl.try_send(Control::Reset(tx)).is_ok();
                match (sent, rx.await) {
                    (true, Ok(after)) => {
                        let message =
                            format!("model reset to its initial state after tick {after}");
                        lg.log(Severity::Info, &message);
                        TriggerResponse {
                            success: true,
                            message,
                        }
                    }
                    _ => TriggerResponse {
                        success: false,
                        message: "the node is busy or shutting down; reset not done".into(),
                    },
                }
            }
        },
    )));

    let s =
        server::<StepRequest, StepResponse>(node, &resolve("~/step"), "valve_sim_msgs", "Step")?;
    tasks.push(Box::pin(serve(s, log, move |r: StepRequest| {
        let (ctl, frame_id) = (control.clone(), frame_id.clone());
        async move {
            let (tx, rx) = oneshot::channel();
            let outcome = if ctl
                .try_send(Control::Step {
                    command: r.command_voltage,
                    ticks: r.ticks,
                    reply: tx,
                })
                .is_err()
            {
                Err(StepError::Busy)
            } else {
                rx.await.unwrap_or(Err(StepError::ShuttingDown))
            };
            match outcome {
                Ok(t) => StepResponse {
                    success: true,
                    message: String::new(),
                    state: ValveState::from_output(
                        &t.output,
                        Header {
                            stamp: t.stamp,
                            frame_id,
                        },
                    ),
                },
                Err(e) => StepResponse {
                    success: false,
                    message: e.to_string(),
                    state: ValveState::default(),
                },
            }
        }
    })));
    Ok(tasks)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_follows_rclcpp_prefix_and_depth_rules() {
        let names: Vec<String> = ["a", "a.b", "a.b.c", "ab", "x.y"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let l = |p: &[&str], d| {
            let p: Vec<String> = p.iter().map(|s| s.to_string()).collect();
            list(&names, &p, d)
        };
        assert_eq!(l(&[], 0).names, names);
        assert_eq!(l(&[], 0).prefixes, ["a", "a.b", "x"]);
        assert_eq!(l(&[], 1).names, ["a", "ab"]);
        assert_eq!(l(&["a"], 0).names, ["a", "a.b", "a.b.c"]);
        assert_eq!(l(&["a"], 1).names, ["a"]);
        assert_eq!(l(&["a"], 2).names, ["a", "a.b"]);
    }

    #[test]
    fn descriptors_carry_ranges_and_read_only() {
        let d = descriptor_raw("failsafe_voltage", Config::describe("failsafe_voltage"));
        assert_eq!(d.r#type, ParameterType::Double as u8);
        assert!(!d.read_only);
        assert_eq!(d.floating_point_range.len(), 1);
        assert_eq!(d.floating_point_range[0].to_value, 10.0);
        assert!(d.description.contains('V'));
        let d = descriptor_raw("clock_mode", Config::describe("clock_mode"));
        assert!(d.read_only && d.description.contains("lockstep"));
        let d = descriptor_raw("nope", None);
        assert_eq!(d.r#type, 0);
    }
}
