//! The node's services: the six `rcl_interfaces` parameter services (served here rather than by
//! ros2-client's spinner, whose `describe_parameters` has no descriptions, ranges or read-only
//! flags), `~/reset` (std_srvs/Trigger) and, in lock-step mode only, `~/step` (valve_sim_msgs/Step).

use std::future::Future;
use std::sync::{mpsc::SyncSender, Arc, Mutex};

use ros2_client::{
    parameters::{raw, ParameterType},
    rcl_interfaces::*,
    ros2::LogLevel,
    Message, Name, Node, ParameterValue, Publisher, QosProfile, Server, ServiceMapping,
    ServiceTypeName,
};
use thiserror::Error;
use tokio::sync::oneshot;

use crate::msgs::{Header, StepRequest, StepResponse, TriggerRequest, TriggerResponse, ValveState};

use super::log::Logger;
use super::params::{show_value, ClockMode, Config, Descriptor, ParamError};
use super::rt::{now_stamp, Control, StepError, StepReply};
use super::Error;

/// The parameter state shared by the services; the loop gets a copy of each accepted change.
pub struct ParamState {
    pub config: Mutex<Config>,
    pub control: SyncSender<Control>,
    pub events: Publisher<raw::ParameterEvent>,
    pub node_fqn: String,
    pub log: Arc<Logger>,
}

/// Why a request was not carried out; the text goes into the response.
#[derive(Debug, Error)]
pub enum Refusal {
    #[error(transparent)]
    Param(#[from] ParamError),
    #[error("the node is busy (control queue full); try again")]
    Busy,
    #[error("the node is shutting down")]
    ShuttingDown,
    /// The real-time loop's answer to `~/step`.
    #[error(transparent)]
    Step(#[from] StepError),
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

fn result(r: Result<(), Refusal>) -> raw::SetParametersResult {
    match r {
        Ok(()) => raw::SetParametersResult {
            successful: true,
            reason: String::new(),
        },
        Err(e) => raw::SetParametersResult {
            successful: false,
            reason: e.to_string(),
        },
    }
}

impl ParamState {
    pub fn new(
        config: &Config,
        control: &SyncSender<Control>,
        events: Publisher<raw::ParameterEvent>,
        node_fqn: &str,
        log: &Arc<Logger>,
    ) -> Arc<Self> {
        Arc::new(ParamState {
            config: Mutex::new(config.clone()),
            control: control.clone(),
            events,
            node_fqn: node_fqn.to_string(),
            log: log.clone(),
        })
    }

    /// A copy of the configuration in force.
    pub fn config(&self) -> Config {
        self.config
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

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
    pub fn set(&self, changes: Vec<(String, ParameterValue)>) -> Result<(), Refusal> {
        let mut c = self.config.lock().unwrap_or_else(|e| e.into_inner());
        let (next, changes) = c.with_all(&changes)?;
        let update = next.update_from(&c, &changes);
        self.control
            .try_send(Control::Config(Box::new(update)))
            .map_err(|_| Refusal::Busy)?;
        *c = next;
        drop(c);
        for (name, value) in &changes {
            self.log.log(
                LogLevel::Info,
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

/// Service QoS (rmw's services default: reliable, volatile, keep last 10).
fn service_qos() -> QosProfile {
    QosProfile::publisher_default().history(ros2_client::qos::History::KeepLast { depth: 10 })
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
                    log.log(LogLevel::Warn, &format!("service response failed: {e}"));
                }
            }
            Err(e) => log.log(LogLevel::Warn, &format!("bad service request: {e}")),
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

/// Creates services on a node and collects their serving loops.
struct Services<'a> {
    node: &'a mut Node,
    log: Arc<Logger>,
    tasks: Vec<Task>,
}

impl Services<'_> {
    /// Creates service `name` of type `pkg/ty` answered by `handle`.
    fn add<Req, Resp, F, Fut>(
        &mut self,
        name: &str,
        (pkg, ty): (&str, &str),
        handle: F,
    ) -> Result<(), Error>
    where
        Req: Message + Clone + Send + Sync + 'static,
        Resp: Message + Send + Sync + 'static,
        F: FnMut(Req) -> Fut + Send + 'static,
        Fut: Future<Output = Resp> + Send + 'static,
    {
        let n = Name::parse(name).map_err(|source| Error::Name {
            what: "service",
            name: name.to_string(),
            source,
        })?;
        let server = self
            .node
            .create_server::<Req, Resp>(
                ServiceMapping::Enhanced,
                &n,
                &ServiceTypeName::new(pkg, ty),
                service_qos(),
                service_qos(),
            )
            .map_err(|source| Error::Ros {
                what: format!("service `{name}`"),
                source,
            })?;
        self.tasks
            .push(Box::pin(serve(server, self.log.clone(), handle)));
        Ok(())
    }
}

/// `~/reset`: the model back to its initial state.
async fn reset(control: SyncSender<Control>, log: Arc<Logger>) -> TriggerResponse {
    let (tx, rx) = oneshot::channel();
    let sent = control.try_send(Control::Reset(tx)).is_ok();
    match (sent, rx.await) {
        (true, Ok(after)) => {
            let message = format!("model reset to its initial state after tick {after}");
            log.log(LogLevel::Info, &message);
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

/// `~/step` (lock-step): apply the request's setpoints and advance, answering with every
/// valve's and joint's last state (the joints named as on `joint_states`: `joints`).
async fn step(
    control: SyncSender<Control>,
    (frame_id, joints): (String, Arc<[String]>),
    r: StepRequest,
) -> StepResponse {
    let (tx, rx) = oneshot::channel();
    let sent = control.try_send(Control::Step {
        request: Box::new(r),
        reply: tx,
    });
    let outcome: Result<StepReply, Refusal> = match sent {
        Err(_) => Err(Refusal::Busy),
        Ok(()) => match rx.await {
            Ok(stepped) => stepped.map_err(Refusal::Step),
            Err(_) => Err(Refusal::ShuttingDown),
        },
    };
    match outcome {
        Ok(reply) => {
            let states: Vec<ValveState> = (reply.valves.iter())
                .map(|t| {
                    let header = Header {
                        stamp: t.stamp,
                        frame_id: frame_id.clone(),
                    };
                    ValveState::from_output(&t.output, header)
                })
                .collect();
            let of = |f: fn(&crate::model::JointState) -> f64| reply.joints.iter().map(f).collect();
            StepResponse {
                success: true,
                message: String::new(),
                state: states[0].clone(),
                states,
                joint_names: joints.to_vec(),
                joint_positions: of(|j| j.position),
                joint_velocities: of(|j| j.velocity),
                joint_efforts: of(|j| j.effort),
            }
        }
        Err(e) => StepResponse {
            success: false,
            message: e.to_string(),
            ..StepResponse::default()
        },
    }
}

/// The six `rcl_interfaces` parameter services of node `fqn`.
fn add_parameter_services(s: &mut Services, params: Arc<ParamState>) -> Result<(), Error> {
    let p = |name: &str| format!("{}/{name}", params.node_fqn);
    let rcl = |ty| ("rcl_interfaces", ty);
    let ps = params.clone();
    s.add(
        &p("get_parameters"),
        rcl("GetParameters"),
        move |r: GetParametersRequest| {
            std::future::ready(GetParametersResponse {
                values: ps.get(&r.names),
            })
        },
    )?;
    let ps = params.clone();
    s.add(
        &p("get_parameter_types"),
        rcl("GetParameterTypes"),
        move |r: GetParameterTypesRequest| {
            std::future::ready(GetParameterTypesResponse {
                values: ps.types(&r.names),
            })
        },
    )?;
    let ps = params.clone();
    s.add(
        &p("list_parameters"),
        rcl("ListParameters"),
        move |r: ListParametersRequest| {
            let result = list(&ps.config().names(), &r.prefixes, r.depth);
            std::future::ready(ListParametersResponse { result })
        },
    )?;
    let ps = params.clone();
    s.add(
        &p("describe_parameters"),
        rcl("DescribeParameters"),
        move |r: DescribeParametersRequest| {
            let c = ps.config();
            let values = r
                .names
                .iter()
                .map(|n| descriptor_raw(n, c.describe(n)))
                .collect();
            std::future::ready(DescribeParametersResponse { values })
        },
    )?;
    // set_parameters: each parameter on its own (as rclcpp does).
    let ps = params.clone();
    s.add(
        &p("set_parameters"),
        rcl("SetParameters"),
        move |r: SetParametersRequest| {
            let results = changes(r)
                .into_iter()
                .map(|c| result(ps.set(vec![c])))
                .collect();
            std::future::ready(SetParametersResponse { results })
        },
    )?;
    // set_parameters_atomically: same request layout (a sequence of Parameter), one result.
    let ps = params.clone();
    s.add(
        &p("set_parameters_atomically"),
        rcl("SetParametersAtomically"),
        move |r: SetParametersRequest| {
            std::future::ready(SetParametersAtomicallyResponse {
                result: result(ps.set(changes(r))),
            })
        },
    )
}

/// Creates every service of the node and returns the futures that serve them.
pub fn create(
    node: &mut Node,
    resolve: &dyn Fn(&str) -> String,
    params: Arc<ParamState>,
    control: SyncSender<Control>,
    log: Arc<Logger>,
    frame_id: String,
) -> Result<Vec<Task>, Error> {
    let mut s = Services {
        node,
        log: log.clone(),
        tasks: Vec::new(),
    };
    let (mode, joints): (ClockMode, Arc<[String]>) = {
        let config = params.config.lock().unwrap_or_else(|e| e.into_inner());
        (config.node.clock_mode, config.actuated_names().into())
    };
    add_parameter_services(&mut s, params)?;
    let ctl = control.clone();
    s.add(
        &resolve("~/reset"),
        ("std_srvs", "Trigger"),
        move |_: TriggerRequest| reset(ctl.clone(), log.clone()),
    )?;
    // Only lock-step advances on request; elsewhere the service would only ever refuse.
    if mode == ClockMode::Lockstep {
        s.add(
            &resolve("~/step"),
            ("valve_sim_msgs", "Step"),
            move |r: StepRequest| step(control.clone(), (frame_id.clone(), joints.clone()), r),
        )?;
    }
    Ok(s.tasks)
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
        let d = descriptor_raw(
            "failsafe_voltage",
            Config::from_assignments(&[])
                .unwrap()
                .0
                .describe("failsafe_voltage"),
        );
        assert_eq!(d.r#type, ParameterType::Double as u8);
        assert!(!d.read_only);
        assert_eq!(d.floating_point_range.len(), 1);
        assert_eq!(d.floating_point_range[0].to_value, 10.0);
        assert!(d.description.contains('V'));
        let d = descriptor_raw(
            "clock_mode",
            Config::from_assignments(&[])
                .unwrap()
                .0
                .describe("clock_mode"),
        );
        assert!(d.read_only && d.description.contains("lockstep"));
        let d = descriptor_raw("nope", None);
        assert_eq!(d.r#type, 0);
    }
}
