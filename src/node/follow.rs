//! `~/follow_joint_trajectory` (control_msgs/action/FollowJointTrajectory): the action server
//! through which MoveIt, or any joint_trajectory_controller client, drives the node's
//! position-mode joints. Offered when the node has actuated joints.
//!
//! Goals (with ros2_controllers' joint_trajectory_controller, JTC, as the reference):
//! - A goal naming a joint the node does not have, or one not in position mode (its valves'
//!   `control` is not `position`), is rejected (the goal response says not accepted), as JTC's
//!   `goal_received_callback` rejects a trajectory its `validate_trajectory_msg` refuses.
//! - A malformed goal (no points, vectors of the wrong size, times not strictly increasing, a
//!   position outside the joint's range, a last point that still moves, an illegal tolerance)
//!   is accepted and aborted at once with `INVALID_GOAL`, its `error_string` naming the field,
//!   the value and the allowed range. (JTC rejects those too, without saying why.)
//! - `header.stamp` 0 starts the goal at the next tick; any other stamp, in the node's clock
//!   (system time in `wall`, simulated time in `sim` and `lockstep`), starts it then; one whose
//!   last point is already past aborts with `OLD_HEADER_TIMESTAMP`.
//! - While it runs, every tick samples it into its joints' targets
//!   ([`crate::model::trajectory`]); feedback (desired, actual, error) goes out at
//!   [`super::rt::FEEDBACK_HZ`] of the node's clock.
//! - It ends as JTC's `update` ends it: `PATH_TOLERANCE_VIOLATED` (aborted) as soon as a joint
//!   leaves its `path_tolerance` before the last point's time; from then on `SUCCESSFUL`
//!   (succeeded) once every joint is within its `goal_tolerance` (by default: velocity below
//!   0.01, position unchecked), or `GOAL_TOLERANCE_VIOLATED` (aborted) if that has not happened
//!   `goal_time_tolerance` after the last point's time (0: wait as long as it takes).
//! - A cancel holds each joint where it is (result canceled, error code 0); a new goal
//!   preempts the running one, which is aborted with `INVALID_GOAL` ("Current goal preempted by
//!   new incoming action.", JTC's `preempt_active_goal`); a `~/reset` aborts it with
//!   `INVALID_GOAL`.
//!
//! The multi-DOF part of a goal and the component tolerances are ignored, as JTC ignores them.

use std::collections::HashMap;
use std::sync::{mpsc::SyncSender, Arc, Mutex};

use ros2_client::{
    action::{ActionServerQosPolicies, ExecutingGoalHandle, GoalEndStatus},
    qos::{Durability, History},
    ros2::LogLevel,
    ActionTypeName, AsyncActionServer, Name, Node, QosProfile, ServiceMapping,
};

use crate::model::trajectory::{
    PointDraft, Sample, ToleranceDraft, Trajectory, TrajectoryDraft, TrajectoryError,
};
use crate::msgs::control::{
    FollowJointTrajectoryFeedback as Feedback, FollowJointTrajectoryGoal as Goal,
    FollowJointTrajectoryResult as Outcome, JointTolerance, JointTrajectoryPoint,
};
use crate::msgs::Header;

use super::log::Logger;
use super::params::Config;
use super::rt::{Control, Ending, Report};
use super::services::{ParamState, Task};
use super::Error;

type Server = AsyncActionServer<Goal, Outcome, Feedback>;
type Handle = ExecutingGoalHandle<Goal>;

/// Reports the loop may queue before the server takes them (a full queue drops feedback).
const REPORTS: usize = 1024;

/// How long a finished goal's result waits for its client to ask for it (the results after it
/// wait their turn).
const RESULT_WAIT: std::time::Duration = std::time::Duration::from_secs(30);

/// A goal the loop runs.
struct Running {
    handle: Handle,
    joint_names: Vec<String>,
}

/// What the server's tasks share.
struct Shared {
    server: Server,
    control: SyncSender<Control>,
    params: Arc<ParamState>,
    log: Arc<Logger>,
    reports: tokio::sync::mpsc::Sender<Report>,
    running: Mutex<HashMap<u64, Running>>,
    /// One result response at a time: each waits for its client's result request, reading the
    /// requests of the others on the way (ros2-client keeps them for later).
    results: tokio::sync::Mutex<()>,
}

/// Creates the action server `name` and returns its tasks.
pub fn create(
    node: &mut Node,
    name: &str,
    params: Arc<ParamState>,
    control: SyncSender<Control>,
    log: Arc<Logger>,
) -> Result<Vec<Task>, Error> {
    let n = Name::parse(name).map_err(|source| Error::Name {
        what: "action",
        name: name.to_string(),
        source,
    })?;
    // rcl_action's defaults: services and feedback reliable, keep last 10; status transient
    // local, keep last 1.
    let services = QosProfile::publisher_default().history(History::KeepLast { depth: 10 });
    let status = QosProfile::publisher_default()
        .history(History::KeepLast { depth: 1 })
        .durability(Durability::TransientLocal);
    let qos = ActionServerQosPolicies {
        goal_service: services.clone(),
        result_service: services.clone(),
        cancel_service: services.clone(),
        feedback_publisher: services,
        status_publisher: status,
    };
    let server = node
        .create_action_server::<Goal, Outcome, Feedback>(
            ServiceMapping::Enhanced,
            &n,
            &ActionTypeName::new("control_msgs", "FollowJointTrajectory"),
            qos,
        )
        .map_err(|source| Error::Ros {
            what: format!("action `{name}`"),
            source,
        })?;
    let (reports, rx) = tokio::sync::mpsc::channel(REPORTS);
    let shared = Arc::new(Shared {
        server: AsyncActionServer::new(server),
        control,
        params,
        log,
        reports,
        running: Mutex::new(HashMap::new()),
        results: tokio::sync::Mutex::new(()),
    });
    Ok(vec![
        Box::pin(receive_goals(shared.clone())),
        Box::pin(receive_cancels(shared.clone())),
        Box::pin(receive_reports(shared, rx)),
    ])
}

/// The model's draft of a goal message.
fn draft(goal: &Goal) -> TrajectoryDraft {
    let tolerances = |t: &[JointTolerance]| {
        t.iter()
            .map(|t| ToleranceDraft {
                name: t.name.clone(),
                position: t.position,
                velocity: t.velocity,
                acceleration: t.acceleration,
            })
            .collect()
    };
    TrajectoryDraft {
        joint_names: goal.trajectory.joint_names.clone(),
        points: (goal.trajectory.points.iter())
            .map(|p| PointDraft {
                positions: p.positions.clone(),
                velocities: p.velocities.clone(),
                accelerations: p.accelerations.clone(),
                effort: p.effort.clone(),
                time_from_start: p.time_from_start.seconds(),
            })
            .collect(),
        path_tolerance: tolerances(&goal.path_tolerance),
        goal_tolerance: tolerances(&goal.goal_tolerance),
        goal_time_tolerance: goal.goal_time_tolerance.seconds(),
    }
}

/// Validates `draft` against the joints of `config`.
fn validate(config: &Config, draft: &TrajectoryDraft) -> Result<Trajectory, TrajectoryError> {
    let spec = config
        .bank_spec()
        .expect("the running configuration is valid");
    Trajectory::on_bank(draft, &spec)
}

impl Shared {
    fn log(&self, level: LogLevel, message: &str) {
        self.log.log(level, message);
    }

    /// Sends goal `handle`'s result (waiting for its request) without holding up the caller.
    fn finish(self: &Arc<Self>, handle: Handle, status: GoalEndStatus, outcome: Outcome) {
        let shared = self.clone();
        tokio::spawn(async move {
            let _one = shared.results.lock().await;
            let sent = shared.server.send_result_response(handle, status, outcome);
            match tokio::time::timeout(RESULT_WAIT, sent).await {
                Ok(Ok(())) => {}
                Ok(Err(e)) => {
                    shared.log(
                        LogLevel::Warn,
                        &format!("follow_joint_trajectory result: {e:?}"),
                    );
                }
                Err(_) => shared.log(
                    LogLevel::Warn,
                    "follow_joint_trajectory: no client asked for a goal's result; dropped",
                ),
            }
        });
    }
}

/// Takes goals: rejects those naming joints it cannot drive, aborts malformed ones, hands the
/// others to the loop.
async fn receive_goals(shared: Arc<Shared>) {
    let mut next_id = 0u64;
    loop {
        let new = match shared.server.receive_new_goal().await {
            Ok(new) => new,
            Err(e) => {
                shared.log(
                    LogLevel::Warn,
                    &format!("follow_joint_trajectory goal: {e}"),
                );
                continue;
            }
        };
        let Some(goal) = shared.server.get_new_goal(new.clone()) else {
            continue;
        };
        let draft = draft(&goal);
        let checked = validate(&shared.params.config(), &draft);
        if let Err(e) = &checked {
            if e.joints() {
                shared.log(LogLevel::Warn, &format!("goal rejected: {e}"));
                let _ = shared.server.reject_goal(new).await;
                continue;
            }
        }
        let Ok(accepted) = shared.server.accept_goal(new).await else {
            continue;
        };
        let Ok(handle) = shared.server.start_executing_goal(accepted).await else {
            continue;
        };
        let trajectory = match checked {
            Ok(t) => t,
            Err(e) => {
                shared.log(LogLevel::Warn, &format!("goal aborted: {e}"));
                shared.finish(
                    handle,
                    GoalEndStatus::Aborted,
                    Outcome {
                        error_code: Outcome::INVALID_GOAL,
                        error_string: e.to_string(),
                    },
                );
                continue;
            }
        };
        next_id += 1;
        let id = next_id;
        let stamp = goal.trajectory.header.stamp;
        let start = (stamp != crate::msgs::Time::default()).then_some(stamp);
        let running = Running {
            handle: handle.clone(),
            joint_names: draft.joint_names,
        };
        shared.running.lock().unwrap().insert(id, running);
        let control = Control::Follow {
            goal: Box::new(super::rt::Goal {
                id,
                trajectory,
                start,
            }),
            reports: shared.reports.clone(),
        };
        if shared.control.try_send(control).is_err() {
            shared.running.lock().unwrap().remove(&id);
            let outcome = Outcome {
                error_code: Outcome::INVALID_GOAL,
                error_string: "the node is busy (control queue full); try again".into(),
            };
            shared.finish(handle, GoalEndStatus::Aborted, outcome);
        } else {
            shared.log(LogLevel::Info, "follow_joint_trajectory: goal accepted");
        }
    }
}

/// Accepts cancel requests for the goals the loop runs and asks the loop to cancel them.
async fn receive_cancels(shared: Arc<Shared>) {
    loop {
        let request = match shared.server.receive_cancel_request().await {
            Ok(r) => r,
            Err(e) => {
                shared.log(
                    LogLevel::Warn,
                    &format!("follow_joint_trajectory cancel: {e}"),
                );
                continue;
            }
        };
        let ids: Vec<(u64, ros2_client::action_msgs::GoalId)> = {
            let running = shared.running.lock().unwrap();
            (running.iter())
                .filter(|(_, r)| request.contains_goal(&r.handle.goal_id()))
                .map(|(&id, r)| (id, r.handle.goal_id()))
                .collect()
        };
        let goals = ids.iter().map(|(_, g)| *g);
        if let Err(e) = shared
            .server
            .respond_to_cancel_requests(&request, goals)
            .await
        {
            shared.log(
                LogLevel::Warn,
                &format!("follow_joint_trajectory cancel: {e:?}"),
            );
        }
        for (id, _) in ids {
            let _ = shared.control.try_send(Control::CancelFollow { id });
        }
    }
}

/// Publishes the loop's feedback and sends each goal's result when it ends.
async fn receive_reports(shared: Arc<Shared>, mut rx: tokio::sync::mpsc::Receiver<Report>) {
    while let Some(report) = rx.recv().await {
        match report {
            Report::Feedback(f) => {
                let msg = {
                    let running = shared.running.lock().unwrap();
                    let Some(r) = running.get(&f.id) else {
                        continue;
                    };
                    (r.handle.clone(), feedback(&r.joint_names, &f))
                };
                let _ = shared.server.publish_feedback(msg.0, msg.1).await;
            }
            Report::Ended { id, ending } => {
                let Some(r) = shared.running.lock().unwrap().remove(&id) else {
                    continue;
                };
                let (status, outcome) = result(ending);
                let level = match status {
                    GoalEndStatus::Succeeded | GoalEndStatus::Canceled => LogLevel::Info,
                    GoalEndStatus::Aborted => LogLevel::Warn,
                };
                let message = format!("follow_joint_trajectory: {}", outcome.error_string);
                shared.log(level, &message);
                shared.finish(r.handle, status, outcome);
            }
        }
    }
}

/// The feedback message of one sample.
fn feedback(joint_names: &[String], f: &super::rt::Feedback) -> Feedback {
    let point = |s: &[Sample], acceleration: bool| JointTrajectoryPoint {
        positions: s.iter().map(|s| s.position).collect(),
        velocities: s.iter().map(|s| s.velocity).collect(),
        accelerations: match acceleration {
            true => s.iter().map(|s| s.acceleration).collect(),
            false => vec![],
        },
        ..Default::default()
    };
    let error: Vec<Sample> = (f.desired.iter().zip(&f.actual))
        .map(|(d, a)| Sample {
            position: d.position - a.position,
            velocity: d.velocity - a.velocity,
            acceleration: 0.0,
        })
        .collect();
    Feedback {
        header: Header {
            stamp: f.stamp,
            frame_id: String::new(),
        },
        joint_names: joint_names.to_vec(),
        desired: point(&f.desired, true),
        actual: point(&f.actual, false),
        error: point(&error, false),
        #[cfg(feature = "kilted")]
        index: f.index as i32,
        ..Default::default()
    }
}

/// The action status and result of a goal's ending (module docs).
fn result(ending: Ending) -> (GoalEndStatus, Outcome) {
    let aborted = |error_code, error_string: String| {
        (
            GoalEndStatus::Aborted,
            Outcome {
                error_code,
                error_string,
            },
        )
    };
    match ending {
        Ending::Succeeded => (
            GoalEndStatus::Succeeded,
            Outcome {
                error_code: Outcome::SUCCESSFUL,
                error_string: "Goal successfully reached!".into(),
            },
        ),
        Ending::Canceled => (
            GoalEndStatus::Canceled,
            Outcome {
                error_code: Outcome::SUCCESSFUL,
                error_string: "Goal canceled: holding the current position".into(),
            },
        ),
        Ending::PathViolated { joint } => aborted(
            Outcome::PATH_TOLERANCE_VIOLATED,
            format!("Aborted due to path tolerance violation (joint {joint} of the goal)"),
        ),
        Ending::GoalViolated { joint, late } => aborted(
            Outcome::GOAL_TOLERANCE_VIOLATED,
            format!(
                "Aborted due to goal_time_tolerance exceeding by {late} seconds (joint {joint} \
                 of the goal)"
            ),
        ),
        Ending::Preempted => aborted(
            Outcome::INVALID_GOAL,
            "Current goal preempted by new incoming action.".into(),
        ),
        Ending::OldHeader { late } => aborted(
            Outcome::OLD_HEADER_TIMESTAMP,
            format!("The trajectory's last point was {late} s before it arrived"),
        ),
        Ending::Reset => aborted(
            Outcome::INVALID_GOAL,
            "Current goal aborted: the model was reset".into(),
        ),
    }
}
