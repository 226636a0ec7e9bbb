//! `trajectory: FILE.yaml` of a `simulate --terminal` description: a joint trajectory (the
//! points of a `FollowJointTrajectory` goal) that drives the terminal's position-mode joints,
//! sampled every tick by the node's own sampler ([`Trajectory::sample`]), so a servo's gains are
//! tuned headless on the trajectories MoveIt will send. The file (a path relative to the
//! description's directory):
//!
//! ```yaml
//! joint_names: [elbow]
//! points:
//!   - positions: [0.2]           # m or rad, one per joint
//!     time_from_start: 0.5       # s since the run's start
//!   - positions: [0.3]
//!     velocities: [0.0]          # optional: cubic; with accelerations: quintic
//!     accelerations: [0.0]
//!     time_from_start: 1.0
//! ```
//!
//! The trajectory starts at time 0 from the joints' rest states, and its last point holds
//! after its time; it is validated once against the bank, by the rules of a goal
//! ([`crate::model::trajectory`]). A recording holds every sample handed to the bank, as the
//! node records the targets of a goal: the run replays bit for bit.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::ticks::{given_before_step, hand_to, LoopInput, LoopSetpoint};
use crate::model::trajectory::{PointDraft, Sample, Trajectory, TrajectoryDraft, TrajectoryError};
use crate::model::{Bank, BankSpec};

/// Why a trajectory file was refused.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("trajectory `{path}`: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("trajectory `{path}`: {source}")]
    Yaml {
        path: PathBuf,
        source: serde_yaml_ng::Error,
    },
    #[error("trajectory `{path}`: {source}")]
    Invalid {
        path: PathBuf,
        source: TrajectoryError,
    },
}

/// A point as the file gives it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PointEntry {
    positions: Vec<f64>,
    #[serde(default)]
    velocities: Vec<f64>,
    #[serde(default)]
    accelerations: Vec<f64>,
    time_from_start: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileEntries {
    joint_names: Vec<String>,
    points: Vec<PointEntry>,
}

/// A validated trajectory and its sampling state.
#[derive(Debug, Clone)]
pub struct Follow {
    trajectory: Trajectory,
    start: Vec<Sample>,
    samples: Vec<Sample>,
}

/// Reads and validates trajectory file `path` against `bank`.
pub fn load(path: &Path, bank: &BankSpec) -> Result<Follow, Error> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let file: FileEntries = serde_yaml_ng::from_str(&text).map_err(|source| Error::Yaml {
        path: path.to_path_buf(),
        source,
    })?;
    let draft = TrajectoryDraft {
        joint_names: file.joint_names,
        points: (file.points.into_iter())
            .map(|p| PointDraft {
                positions: p.positions,
                velocities: p.velocities,
                accelerations: p.accelerations,
                effort: vec![],
                time_from_start: p.time_from_start,
            })
            .collect(),
        ..Default::default()
    };
    let trajectory = Trajectory::on_bank(&draft, bank).map_err(|source| Error::Invalid {
        path: path.to_path_buf(),
        source,
    })?;
    let n = trajectory.joints().len();
    Ok(Follow {
        trajectory,
        start: vec![Sample::default(); n],
        samples: vec![Sample::default(); n],
    })
}

impl Follow {
    /// Before tick `i`'s step (at `i / rate_hz` s): the sample becomes each joint's target, each
    /// handed to `given` too (in the order the bank received them). The first call takes the
    /// joints' states as the start.
    pub fn before_step(
        &mut self,
        bank: &mut Bank,
        i: u64,
        rate_hz: f64,
        mut given: impl FnMut(&LoopInput),
    ) {
        let joints = self.trajectory.joints();
        if i == 0 {
            for (s, &j) in self.start.iter_mut().zip(joints) {
                let state = bank.joint_states()[j];
                *s = Sample {
                    position: state.position,
                    velocity: state.velocity,
                    acceleration: 0.0,
                };
            }
        }
        let (effective_tick, time_s) = given_before_step(rate_hz, i);
        self.trajectory
            .sample(time_s, &self.start, &mut self.samples);
        for (s, &joint) in self.samples.iter().zip(joints) {
            let setpoint = LoopSetpoint::Target {
                joint,
                target: s.target(),
            };
            hand_to(bank, setpoint);
            given(&LoopInput {
                effective_tick,
                time_s,
                setpoint,
            });
        }
    }
}
