//! The loop's part of `~/follow_joint_trajectory`: the active goal, sampled every tick into its
//! joints' targets (handed on as inputs through [`Core::target`], so a recording replays
//! them), checked against its tolerances ([`Trajectory::verdict`]) and reported to the action
//! server ([`Report`]): feedback at [`FEEDBACK_HZ`] of the node's clock, and how it ended.
//!
//! Time is the node's clock, the ticks' stamps: system time in `wall`, simulated time in `sim`
//! and `lockstep`. A goal stamped 0 starts at the first tick after it arrives; one stamped
//! later starts at the first tick at or after its stamp (its joints hold their targets until
//! then), and one whose last point lies before the tick it arrives at ends at once as
//! [`Ending::OldHeader`]. The joints' states at the start are the first segment's start.
//!
//! A new goal preempts the active one ([`Ending::Preempted`]); a cancel, a path or a goal
//! violation hold each joint where it is (target = its position, no velocity), a success holds
//! the last point, as ros2_controllers' joint_trajectory_controller does.

use crate::model::trajectory::{Sample, Trajectory, Verdict};
use crate::model::JointTarget;
use crate::msgs::Time;

use super::{Core, Effect};

/// Feedback rate in the node's clock, Hz (JTC's `action_monitor_rate` is 20).
pub const FEEDBACK_HZ: f64 = 50.0;

/// A validated goal handed to the loop.
#[derive(Debug, Clone)]
pub struct Goal {
    /// The action server's name for it, in its reports.
    pub id: u64,
    pub trajectory: Trajectory,
    /// `header.stamp`: `None` (stamp 0) starts at the next tick.
    pub start: Option<Time>,
}

/// How a goal ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ending {
    Succeeded,
    /// Joint `joint` (index in the goal) left its path tolerance.
    PathViolated {
        joint: usize,
    },
    /// Joint `joint` was still outside its goal tolerance `late` s after the last point.
    GoalViolated {
        joint: usize,
        late: f64,
    },
    Canceled,
    /// A new goal took its place.
    Preempted,
    /// Its last point was `late` s before the tick it arrived at.
    OldHeader {
        late: f64,
    },
    /// The model was reset under it.
    Reset,
}

/// One sample of the active goal: per joint (in the goal's order) desired, actual and error
/// (desired - actual).
#[derive(Debug, Clone, PartialEq)]
pub struct Feedback {
    pub id: u64,
    pub stamp: Time,
    /// The point the trajectory is heading for.
    pub index: usize,
    pub desired: Vec<Sample>,
    pub actual: Vec<Sample>,
}

/// What the loop tells the action server.
#[derive(Debug, Clone, PartialEq)]
pub enum Report {
    Feedback(Feedback),
    Ended { id: u64, ending: Ending },
}

/// The goal being run.
#[derive(Debug)]
pub(super) struct Active {
    goal: Goal,
    /// Stamp (ns) of the trajectory's time 0, fixed at the first tick.
    start_ns: Option<i64>,
    start_state: Vec<Sample>,
    desired: Vec<Sample>,
    actual: Vec<Sample>,
    samples: u64,
}

impl Core {
    /// Runs `goal` from the next tick on, ending the active one ([`Ending::Preempted`]).
    pub fn follow(&mut self, goal: Goal, out: &mut Vec<Effect>) {
        self.end_follow(Ending::Preempted, out);
        let n = goal.trajectory.joints().len();
        self.follow = Some(Active {
            goal,
            start_ns: None,
            start_state: vec![Sample::default(); n],
            desired: vec![Sample::default(); n],
            actual: vec![Sample::default(); n],
            samples: 0,
        });
    }

    /// Cancels goal `id` if it is the active one: its joints hold where they are.
    pub fn cancel_follow(&mut self, id: u64, out: &mut Vec<Effect>) {
        if self.follow.as_ref().is_some_and(|a| a.goal.id == id) {
            self.end_follow(Ending::Canceled, out);
        }
    }

    /// Ends the active goal, if any, with `ending`; every ending but a success (and a reset,
    /// after which the servos hold their rest position) holds the joints where they are.
    pub(super) fn end_follow(&mut self, ending: Ending, out: &mut Vec<Effect>) {
        let Some(active) = self.follow.take() else {
            return;
        };
        let hold = !matches!(ending, Ending::Succeeded | Ending::Reset);
        if hold && active.start_ns.is_some() {
            let stamp = self.counts.last_stamp;
            for &j in active.goal.trajectory.joints() {
                let target = JointTarget {
                    position: self.bank.joint_states()[j].position,
                    ..JointTarget::default()
                };
                self.target(j, target, stamp, None, out);
            }
        }
        out.push(Effect::Follow(Report::Ended {
            id: active.goal.id,
            ending,
        }));
    }

    /// The active goal's part of the tick stamped `stamp`, before the bank steps: its sample
    /// becomes its joints' targets; its verdict may end it.
    pub(super) fn follow_tick(&mut self, stamp: Time, out: &mut Vec<Effect>) {
        let Some(mut a) = self.follow.take() else {
            return;
        };
        let now = stamp.to_nanos();
        let trajectory = &a.goal.trajectory;
        let start_ns = match (a.start_ns, a.goal.start) {
            (Some(s), _) => s,
            (None, None) => now,
            (None, Some(at)) => {
                let at = at.to_nanos();
                let late = (now - at) as f64 * 1e-9 - trajectory.duration();
                if late > 0.0 {
                    self.follow = Some(a);
                    return self.end_follow(Ending::OldHeader { late }, out);
                }
                if now < at {
                    self.follow = Some(a);
                    return;
                }
                at
            }
        };
        let states = self.bank.joint_states();
        for ((s, o), &j) in a
            .start_state
            .iter_mut()
            .zip(&mut a.actual)
            .zip(trajectory.joints())
        {
            *o = Sample {
                position: states[j].position,
                velocity: states[j].velocity,
                acceleration: 0.0,
            };
            if a.start_ns.is_none() {
                *s = *o;
            }
        }
        a.start_ns = Some(start_ns);
        let t = (now - start_ns) as f64 * 1e-9;
        trajectory.sample(t, &a.start_state, &mut a.desired);
        let verdict = trajectory.verdict(t, a.samples == 0, &a.desired, &a.actual);
        let every = (self.rate_hz / FEEDBACK_HZ).round().max(1.0) as u64;
        if a.samples % every == 0 {
            out.push(Effect::Follow(Report::Feedback(Feedback {
                id: a.goal.id,
                stamp,
                index: trajectory.heading_for(t),
                desired: a.desired.clone(),
                actual: a.actual.clone(),
            })));
        }
        a.samples += 1;
        let ending = match verdict {
            Verdict::Running => None,
            Verdict::Succeeded => Some(Ending::Succeeded),
            Verdict::PathViolated { joint } => Some(Ending::PathViolated { joint }),
            Verdict::GoalViolated { joint } => Some(Ending::GoalViolated {
                joint,
                late: t - trajectory.duration(),
            }),
        };
        let n = a.desired.len();
        self.follow = Some(a);
        if matches!(ending, None | Some(Ending::Succeeded)) {
            for i in 0..n {
                let a = self.follow.as_ref().expect("the active goal");
                let (j, s) = (a.goal.trajectory.joints()[i], a.desired[i]);
                self.target(j, s.target(), stamp, None, out);
            }
        }
        if let Some(e) = ending {
            self.end_follow(e, out);
        }
    }
}

#[cfg(test)]
mod tests;
