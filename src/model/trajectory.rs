//! Joint trajectories for position-mode joints: a goal's points validated once
//! ([`Trajectory::new`]), sampled every output tick into joint targets ([`Trajectory::sample`]),
//! and the tolerances that decide how a goal ends ([`Tolerances`], [`Trajectory::verdict`]).
//! The semantics are those of ros2_controllers' `joint_trajectory_controller` (JTC), so a
//! `control_msgs/FollowJointTrajectory` client (MoveIt) sees what it expects.
//!
//! Units: s; m, m/s, m/s^2 (cylinder); rad, rad/s, rad/s^2 (muscle pair).
//!
//! # Interpolation
//! Time `t` runs from the goal's start. The first segment goes from the joint's state when the
//! goal starts (position and velocity, acceleration 0) to the first point at its
//! `time_from_start`; each further segment from one point to the next. A segment's polynomial
//! is chosen by what its end points give, as JTC's `interpolate_between_points` does:
//!
//! ```text
//! positions only                   linear:  p(s) = p_a + (p_b - p_a) s / T,  v = (p_b - p_a) / T
//! positions, velocities            cubic Hermite: p, v at both ends
//! positions, velocities, accels    quintic: p, v, a at both ends
//! ```
//!
//! (`s` the time into the segment, `T` its length.) A segment of length 0 (a first point at
//! `time_from_start` 0) is its end point. After the last point the sample is the last point,
//! with its velocity (0 unless given: a goal must end at rest) and no acceleration.
//!
//! # Tolerances
//! Per joint, as `control_msgs/JointTolerance`: a value > 0 is the tolerance, 0 keeps the
//! default, -1 erases it (no check); other negative values are refused. Defaults (JTC's): no
//! path tolerance, goal position unchecked, goal velocity 0.01 (`stopped_velocity_tolerance`),
//! `goal_time_tolerance` 0 (wait as long as it takes). Acceleration tolerances are accepted
//! but never violated: the joint reports no measured acceleration (JTC checks acceleration
//! errors only with an acceleration state interface).
//!
//! Every sample is deterministic and allocation-free: the caller owns the output slices.

use thiserror::Error;

use super::control::JointTarget;
use crate::model::{BankSpec, JointSpec};

/// JTC's `stopped_velocity_tolerance` default: the goal velocity tolerance when none is given.
pub const STOPPED_VELOCITY_TOLERANCE: f64 = 0.01;
/// The tolerance value that erases a default (`control_msgs/JointTolerance`).
pub const ERASE_TOLERANCE: f64 = -1.0;
/// The largest end velocity that counts as "at rest" (JTC compares with f32 epsilon).
const AT_REST: f64 = f32::EPSILON as f64;

/// One point of a goal as a client sends it (`trajectory_msgs/JointTrajectoryPoint`), one value
/// per named joint in each non-empty vector.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointDraft {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    pub effort: Vec<f64>,
    /// Seconds since the goal's start.
    pub time_from_start: f64,
}

/// One joint's tolerance as a client sends it (`control_msgs/JointTolerance`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ToleranceDraft {
    pub name: String,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// A goal as a client sends it: the joints by name, the points and the tolerances.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrajectoryDraft {
    pub joint_names: Vec<String>,
    pub points: Vec<PointDraft>,
    pub path_tolerance: Vec<ToleranceDraft>,
    pub goal_tolerance: Vec<ToleranceDraft>,
    /// Seconds; 0 = the default.
    pub goal_time_tolerance: f64,
}

/// Why a goal was refused. [`TrajectoryError::joints`] tells the joint errors (the goal names a
/// joint the bank cannot drive) from the malformed goals.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrajectoryError {
    #[error("joint_names is empty: name at least one joint")]
    NoJoints,
    #[error("joint_names: `{name}` is not a joint of this node (joints: {known})")]
    UnknownJoint { name: String, known: String },
    #[error(
        "joint_names: joint `{name}` is not in position mode (set its valves' `control` to \
         `position`)"
    )]
    NotPositionControlled { name: String },
    #[error("joint_names: `{name}` is named twice")]
    DuplicateJoint { name: String },
    #[error("points is empty: give at least one point")]
    NoPoints,
    #[error(
        "points[{point}].{field} has {len} values: expected {expected} (one per joint name){}",
        if *optional { " or none" } else { "" }
    )]
    WrongSize {
        point: usize,
        field: &'static str,
        len: usize,
        expected: usize,
        optional: bool,
    },
    #[error("points[{point}].effort is not empty: position-mode joints take no effort points")]
    Effort { point: usize },
    #[error("points[{point}].{field}[{joint}] = {value}: not finite")]
    NotFinite {
        point: usize,
        field: &'static str,
        joint: usize,
        value: f64,
    },
    #[error(
        "points[{point}].positions[{joint}] = {value} for joint `{name}`: outside its range \
         {lo} ..= {hi}"
    )]
    OutOfRange {
        point: usize,
        joint: usize,
        name: String,
        value: f64,
        lo: f64,
        hi: f64,
    },
    #[error(
        "points[{point}].time_from_start = {time} s: must be > points[{}].time_from_start = \
         {previous} s (strictly increasing)",
        point - 1
    )]
    TimeNotIncreasing {
        point: usize,
        time: f64,
        previous: f64,
    },
    #[error("points[0].time_from_start = {time} s: must be >= 0 and finite")]
    NegativeTime { time: f64 },
    #[error(
        "points[{point}].velocities[{joint}] = {value}: the last point's velocity must be 0 \
         (the joint ends at rest)"
    )]
    MovingAtEnd {
        point: usize,
        joint: usize,
        value: f64,
    },
    #[error("{field}: joint `{name}` is not a joint of the trajectory")]
    ToleranceJoint { field: &'static str, name: String },
    #[error(
        "{field}: joint `{name}` {what} = {value}: allowed > 0 (the tolerance), 0 (the default) \
         or -1 (none)"
    )]
    Tolerance {
        field: &'static str,
        name: String,
        what: &'static str,
        value: f64,
    },
    #[error(
        "goal_time_tolerance = {value} s: allowed > 0 (the tolerance), 0 (the default) or -1 \
         (none)"
    )]
    GoalTime { value: f64 },
}

impl TrajectoryError {
    /// Whether the goal names a joint the bank cannot drive (unknown, or not in position mode),
    /// rather than being malformed.
    pub fn joints(&self) -> bool {
        matches!(
            self,
            TrajectoryError::UnknownJoint { .. } | TrajectoryError::NotPositionControlled { .. }
        )
    }
}

/// A joint's tolerance in force: 0 = no check.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tolerance {
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

impl Tolerance {
    /// Whether `error` (desired - actual position and velocity) is within this tolerance.
    pub fn holds(&self, error: &Sample) -> bool {
        let within = |tol: f64, e: f64| tol <= 0.0 || e.abs() <= tol;
        within(self.position, error.position) && within(self.velocity, error.velocity)
    }
}

/// The tolerances of one goal, per joint of the trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerances {
    pub path: Vec<Tolerance>,
    pub goal: Vec<Tolerance>,
    /// Seconds past the last point's time the goal may take to come within `goal`; 0 = no
    /// limit.
    pub goal_time: f64,
}

/// A position, velocity and acceleration of one joint: a sample of a trajectory, or an error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

impl Sample {
    /// The target a servo takes from this sample (velocity as feed-forward, no effort).
    pub fn target(&self) -> JointTarget {
        JointTarget {
            position: self.position,
            velocity: self.velocity,
            effort: 0.0,
        }
    }
}

/// How a segment is interpolated (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    Linear,
    Cubic,
    Quintic,
}

/// How a goal stands after a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Still running (before the last point, or after it within `goal_time`).
    Running,
    /// Joint `joint` (index in the trajectory) left its path tolerance.
    PathViolated { joint: usize },
    /// Every joint within its goal tolerance after the last point.
    Succeeded,
    /// Joint `joint` still outside its goal tolerance `goal_time` after the last point.
    GoalViolated { joint: usize },
}

/// A validated goal: the bank's joints it drives, its points (knots) and tolerances.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Bank joint indices, in the goal's order.
    joints: Vec<usize>,
    /// Each point's time from the start, s; strictly increasing.
    times: Vec<f64>,
    /// `knots[point * joints + joint]`.
    knots: Vec<Sample>,
    /// Per point: how the segment ending at it is interpolated.
    kinds: Vec<Interpolation>,
    tolerances: Tolerances,
}

impl Trajectory {
    /// Validates `draft` against the bank's `joints` (`position_mode(joint)`: whether joint
    /// `joint` is in position mode).
    pub fn new(
        draft: &TrajectoryDraft,
        joints: &[JointSpec],
        position_mode: impl Fn(usize) -> bool,
    ) -> Result<Self, TrajectoryError> {
        let names = &draft.joint_names;
        if names.is_empty() {
            return Err(TrajectoryError::NoJoints);
        }
        let mut indices = Vec::with_capacity(names.len());
        for (i, name) in names.iter().enumerate() {
            let Some(j) = joints.iter().position(|s| &s.name == name) else {
                let known: Vec<&str> = joints.iter().map(|s| s.name.as_str()).collect();
                return Err(TrajectoryError::UnknownJoint {
                    name: name.clone(),
                    known: known.join(", "),
                });
            };
            if !position_mode(j) {
                return Err(TrajectoryError::NotPositionControlled { name: name.clone() });
            }
            if names[..i].contains(name) {
                return Err(TrajectoryError::DuplicateJoint { name: name.clone() });
            }
            indices.push(j);
        }
        if draft.points.is_empty() {
            return Err(TrajectoryError::NoPoints);
        }
        let n = names.len();
        let mut times = Vec::with_capacity(draft.points.len());
        let mut knots = Vec::with_capacity(draft.points.len() * n);
        let mut kinds = Vec::with_capacity(draft.points.len());
        for (point, p) in draft.points.iter().enumerate() {
            check_time(point, p.time_from_start, times.last().copied())?;
            times.push(p.time_from_start);
            let size = |field, v: &[f64], optional| {
                let fits = v.len() == n || (optional && v.is_empty());
                match fits {
                    true => Ok(()),
                    false => Err(TrajectoryError::WrongSize {
                        point,
                        field,
                        len: v.len(),
                        expected: n,
                        optional,
                    }),
                }
            };
            size("positions", &p.positions, false)?;
            size("velocities", &p.velocities, true)?;
            size("accelerations", &p.accelerations, true)?;
            if !p.effort.is_empty() {
                return Err(TrajectoryError::Effort { point });
            }
            for (field, v) in [
                ("positions", &p.positions),
                ("velocities", &p.velocities),
                ("accelerations", &p.accelerations),
            ] {
                if let Some((joint, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                    return Err(TrajectoryError::NotFinite {
                        point,
                        field,
                        joint,
                        value,
                    });
                }
            }
            for (joint, (&value, &j)) in p.positions.iter().zip(&indices).enumerate() {
                let (lo, hi) = joints[j].actuator.limits().unwrap_or((f64::MIN, f64::MAX));
                if !(lo..=hi).contains(&value) {
                    return Err(TrajectoryError::OutOfRange {
                        point,
                        joint,
                        name: names[joint].clone(),
                        value,
                        lo,
                        hi,
                    });
                }
            }
            let at = |v: &[f64], joint: usize| v.get(joint).copied().unwrap_or(0.0);
            knots.extend((0..n).map(|joint| Sample {
                position: p.positions[joint],
                velocity: at(&p.velocities, joint),
                acceleration: at(&p.accelerations, joint),
            }));
            kinds.push(
                match (p.velocities.is_empty(), p.accelerations.is_empty()) {
                    (false, false) => Interpolation::Quintic,
                    (false, true) => Interpolation::Cubic,
                    (true, _) => Interpolation::Linear,
                },
            );
        }
        let last = draft.points.len() - 1;
        if let Some((joint, &value)) = draft.points[last]
            .velocities
            .iter()
            .enumerate()
            .find(|(_, v)| v.abs() > AT_REST)
        {
            return Err(TrajectoryError::MovingAtEnd {
                point: last,
                joint,
                value,
            });
        }
        let tolerances = Tolerances::new(draft, n)?;
        Ok(Trajectory {
            joints: indices,
            times,
            knots,
            kinds,
            tolerances,
        })
    }

    /// Validates `draft` against the joints of `bank` (a joint is in position mode when its
    /// valves' `control` is).
    pub fn on_bank(draft: &TrajectoryDraft, bank: &BankSpec) -> Result<Self, TrajectoryError> {
        Self::new(draft, bank.joints(), |j| bank.is_position_controlled(j))
    }

    /// The bank's joints this trajectory drives, in its order.
    pub fn joints(&self) -> &[usize] {
        &self.joints
    }

    /// The time of the last point, s since the start.
    pub fn duration(&self) -> f64 {
        *self.times.last().expect("at least one point")
    }

    /// The tolerances in force.
    pub fn tolerances(&self) -> &Tolerances {
        &self.tolerances
    }

    /// How the segment ending at point `point` is interpolated.
    pub fn interpolation(&self, point: usize) -> Interpolation {
        self.kinds[point]
    }

    /// The point the trajectory heads for at `t` (the last one from its time on).
    pub fn heading_for(&self, t: f64) -> usize {
        self.times
            .partition_point(|&k| k <= t)
            .min(self.times.len() - 1)
    }

    /// Samples every joint at `t` s since the start into `out` (one per joint), the first
    /// segment starting from `start` (each joint's state at the start; module docs).
    ///
    /// # Panics
    /// If `start` or `out` has not one entry per joint.
    pub fn sample(&self, t: f64, start: &[Sample], out: &mut [Sample]) {
        let n = self.joints.len();
        assert!(start.len() == n && out.len() == n, "one entry per joint");
        // The first point whose time is after t: the segment that ends at it.
        let next = self.times.partition_point(|&k| k <= t);
        if next == self.times.len() {
            let last = &self.knots[(next - 1) * n..];
            for (o, k) in out.iter_mut().zip(last) {
                *o = Sample {
                    acceleration: 0.0,
                    ..*k
                };
            }
            return;
        }
        let (t_a, a): (f64, &[Sample]) = match next {
            0 => (0.0, start),
            i => (self.times[i - 1], &self.knots[(i - 1) * n..i * n]),
        };
        let b = &self.knots[next * n..(next + 1) * n];
        let span = self.times[next] - t_a;
        let s = (t - t_a).clamp(0.0, span);
        for ((o, a), b) in out.iter_mut().zip(a).zip(b) {
            *o = interpolate(self.kinds[next], a, b, span, s);
        }
    }

    /// How the goal stands at `t` s since the start, the joints at `actual` (position and
    /// velocity) and the trajectory's sample `desired` (JTC's order: a path violation first,
    /// then, from the last point's time on, the goal tolerance within `goal_time`). `first`:
    /// the goal's first sample, whose path is checked even when it is past the last point.
    pub fn verdict(&self, t: f64, first: bool, desired: &[Sample], actual: &[Sample]) -> Verdict {
        let before_last = t < self.duration();
        let error = |j: usize| Sample {
            position: desired[j].position - actual[j].position,
            velocity: desired[j].velocity - actual[j].velocity,
            acceleration: 0.0,
        };
        let tol = &self.tolerances;
        if before_last || first {
            if let Some(joint) = (0..self.joints.len()).find(|&j| !tol.path[j].holds(&error(j))) {
                return Verdict::PathViolated { joint };
            }
        }
        if before_last {
            return Verdict::Running;
        }
        match (0..self.joints.len()).find(|&j| !tol.goal[j].holds(&error(j))) {
            None => Verdict::Succeeded,
            Some(joint) if tol.goal_time > 0.0 && t - self.duration() > tol.goal_time => {
                Verdict::GoalViolated { joint }
            }
            Some(_) => Verdict::Running,
        }
    }
}

/// The point `point`'s time after `previous`'s.
fn check_time(point: usize, time: f64, previous: Option<f64>) -> Result<(), TrajectoryError> {
    match previous {
        None if !(time >= 0.0 && time.is_finite()) => Err(TrajectoryError::NegativeTime { time }),
        Some(previous) if !(time > previous && time.is_finite()) => {
            Err(TrajectoryError::TimeNotIncreasing {
                point,
                time,
                previous,
            })
        }
        _ => Ok(()),
    }
}

impl Tolerances {
    /// The tolerances of `draft` for its `n` joints over JTC's defaults (module docs).
    fn new(draft: &TrajectoryDraft, n: usize) -> Result<Self, TrajectoryError> {
        let goal_time =
            resolve(0.0, draft.goal_time_tolerance).ok_or(TrajectoryError::GoalTime {
                value: draft.goal_time_tolerance,
            })?;
        let default_goal = Tolerance {
            velocity: STOPPED_VELOCITY_TOLERANCE,
            ..Tolerance::default()
        };
        let mut t = Tolerances {
            path: vec![Tolerance::default(); n],
            goal: vec![default_goal; n],
            goal_time,
        };
        for (field, given, into) in [
            ("path_tolerance", &draft.path_tolerance, &mut t.path),
            ("goal_tolerance", &draft.goal_tolerance, &mut t.goal),
        ] {
            for g in given {
                let Some(j) = draft.joint_names.iter().position(|n| n == &g.name) else {
                    return Err(TrajectoryError::ToleranceJoint {
                        field,
                        name: g.name.clone(),
                    });
                };
                let d = &mut into[j];
                for (what, slot, value) in [
                    ("position", &mut d.position, g.position),
                    ("velocity", &mut d.velocity, g.velocity),
                    ("acceleration", &mut d.acceleration, g.acceleration),
                ] {
                    *slot = resolve(*slot, value).ok_or_else(|| TrajectoryError::Tolerance {
                        field,
                        name: g.name.clone(),
                        what,
                        value,
                    })?;
                }
            }
        }
        Ok(t)
    }
}

/// JTC's `resolve_tolerance_source`: > 0 the value, 0 the default, -1 none (0); else `None`.
fn resolve(default: f64, given: f64) -> Option<f64> {
    if given > 0.0 && given.is_finite() {
        Some(given)
    } else if given == 0.0 {
        Some(default)
    } else if (given - ERASE_TOLERANCE).abs() < f32::EPSILON as f64 {
        Some(0.0)
    } else {
        None
    }
}

/// One joint's sample `s` s into a segment of length `span` from `a` to `b`.
fn interpolate(kind: Interpolation, a: &Sample, b: &Sample, span: f64, s: f64) -> Sample {
    if span <= 0.0 {
        return *b;
    }
    let (p0, v0, a0, p1, v1, a1) = (
        a.position,
        a.velocity,
        a.acceleration,
        b.position,
        b.velocity,
        b.acceleration,
    );
    // Coefficients c[k] of p(s) = sum c[k] s^k.
    let c: [f64; 6] = match kind {
        Interpolation::Linear => [p0, (p1 - p0) / span, 0.0, 0.0, 0.0, 0.0],
        Interpolation::Cubic => {
            let (t2, t3) = (span * span, span * span * span);
            [
                p0,
                v0,
                (3.0 * (p1 - p0) - (2.0 * v0 + v1) * span) / t2,
                (2.0 * (p0 - p1) + (v0 + v1) * span) / t3,
                0.0,
                0.0,
            ]
        }
        Interpolation::Quintic => {
            let t = span;
            let (t2, t3, t4, t5) = (t * t, t * t * t, t * t * t * t, t * t * t * t * t);
            let dp = p1 - p0;
            [
                p0,
                v0,
                0.5 * a0,
                (20.0 * dp - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t2) / (2.0 * t3),
                (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t2)
                    / (2.0 * t4),
                (12.0 * dp - 6.0 * (v1 + v0) * t + (a1 - a0) * t2) / (2.0 * t5),
            ]
        }
    };
    let (s2, s3, s4) = (s * s, s * s * s, s * s * s * s);
    Sample {
        position: c[0] + c[1] * s + c[2] * s2 + c[3] * s3 + c[4] * s4 + c[5] * s4 * s,
        velocity: c[1] + 2.0 * c[2] * s + 3.0 * c[3] * s2 + 4.0 * c[4] * s3 + 5.0 * c[5] * s4,
        acceleration: 2.0 * c[2] + 6.0 * c[3] * s + 12.0 * c[4] * s2 + 20.0 * c[5] * s3,
    }
}

#[cfg(test)]
mod tests;
