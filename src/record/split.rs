//! Split recordings: one run in numbered files, as rosbag2 splits a bag
//! (`--max-bag-duration`, `--max-bag-size`), each file replayable on its own.
//!
//! A run that is never split is one file, `<stem>.mcap`, byte for byte what it always was. A
//! run with a [`SplitPolicy`] writes a directory `<stem>/` where that file would have been,
//! holding `<stem>_0.mcap`, `<stem>_1.mcap`, ...: rosbag2's layout (a bag directory with
//! `<bag>_<index>.mcap`), so the files of one run stay together, a directory is one run
//! (`valve_sim replay DIR`), and the record directory keeps one entry per run.
//!
//! A new file starts at a step boundary, when the file in progress holds `max_duration` of
//! the run's time (the stamps: simulated time in `sim`, `lockstep` and `simulate` runs, wall
//! time in `wall`) or `max_size` bytes (as flushed), whichever comes first. Each file is a complete recording of its part of the run: the `valve_sim` record
//! with the parameters in force at its first step ([`info_at`]), then a
//! [`START_STATE`](super::start::START_STATE) record ([`Start`]): the run's id (the stem), the file's index, the step it
//! starts at and, from the second file on, the bank's full state at that step as exact bit
//! patterns, from which replay re-simulates. The final record of every file but the last says
//! which file the run continues in ([`CONTINUES`](super::start::CONTINUES)). Replay checks each seam: the next file's
//! start state is, bit for bit, the re-simulated state at the end of the file before it
//! (`record::verify::run_set`).

use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use crate::model::BankState;

use super::meta::{joint_params, RunInfo};
use super::recorder::{RecordOptions, Recorder, RecorderStats};
use super::start::Start;
use super::Error;

/// The longest `max_duration`, s (a week): `record_max_duration`'s range is [0, this].
pub const MAX_DURATION_S: f64 = 604_800.0;

/// When a run starts a new file; 0 in a field: never for that reason.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SplitPolicy {
    /// Simulated time a file holds at most, s.
    pub max_duration_s: f64,
    /// Bytes a file holds at most (checked as the recorder flushes, every 0.5 s).
    pub max_size: u64,
}

impl SplitPolicy {
    /// The policy, checked: `max_duration_s` in [0, [`MAX_DURATION_S`]] (the error names the
    /// node's parameter, the value and the range).
    pub fn new(max_duration_s: f64, max_size: u64) -> Result<Self, Error> {
        let d = max_duration_s;
        if !(0.0..=MAX_DURATION_S).contains(&d) {
            return Err(Error::Option {
                field: "record_max_duration",
                value: format!("{d:?}"),
                allowed: "[0, 604800] s (0: never split)",
            });
        }
        Ok(SplitPolicy {
            max_duration_s,
            max_size,
        })
    }

    /// Whether the run is split at all.
    pub fn splits(&self) -> bool {
        self.max_duration_s > 0.0 || self.max_size > 0
    }

    /// Whether a file that holds `elapsed_s` of the run's time and `bytes` bytes is full.
    pub fn due(&self, elapsed_s: f64, bytes: u64) -> bool {
        let by_time = self.max_duration_s > 0.0 && elapsed_s >= self.max_duration_s;
        by_time || (self.max_size > 0 && bytes >= self.max_size)
    }
}

/// `info` with the parameters and actuators in force in `state`: the `valve_sim` record of a
/// file that starts at `state`.
pub fn info_at(info: &RunInfo, state: &BankState) -> RunInfo {
    let mut info = info.clone();
    for (v, p) in info.valves.iter_mut().zip(&state.params) {
        v.params = p.clone();
    }
    if let Some(j) = info.joints.as_mut() {
        for (j, a) in j.joints.iter_mut().zip(&state.actuators) {
            j.params = joint_params(a);
        }
    }
    info
}

/// A split run being recorded: its policy, where its files go, the file in progress.
#[derive(Debug, Clone)]
pub struct SplitRun {
    policy: SplitPolicy,
    /// The run's directory, `<dir>/<stem>/`.
    dir: PathBuf,
    stem: String,
    /// Index of the file in progress, and the step it started at.
    index: u32,
    first_step: u64,
}

impl SplitRun {
    /// The split run whose unsplit recording would be `opts.dir` / `file_name` (module docs).
    pub fn new(opts: &RecordOptions, file_name: &str, policy: SplitPolicy) -> Self {
        let stem = file_name.strip_suffix(".mcap").unwrap_or(file_name);
        SplitRun {
            policy,
            dir: opts.dir.join(stem),
            stem: stem.to_string(),
            index: 0,
            first_step: 0,
        }
    }

    /// The name of file `index`: `<stem>_<index>.mcap`.
    pub fn file_name(&self, index: u32) -> String {
        format!("{}_{index}.mcap", self.stem)
    }

    /// The run's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `opts` for file `index` of the run.
    fn options(&self, opts: &RecordOptions, index: u32) -> RecordOptions {
        RecordOptions {
            dir: self.dir.clone(),
            file_name: Some(self.file_name(index)),
            ..opts.clone()
        }
    }

    /// The start of the file in progress (the first file's until the first split).
    fn start(&self, state: Option<&BankState>) -> Start {
        Start {
            run_id: self.stem.clone(),
            index: self.index,
            first_step: self.first_step,
            state: state.map(|s| BankState {
                params: Vec::new(),
                actuators: Vec::new(),
                ..s.clone()
            }),
        }
    }

    /// Creates the run's first file (its directory too) for run `info` with `create`
    /// ([`Recorder::create`] for a file).
    pub fn create<W: Write + Seek>(
        &self,
        opts: &RecordOptions,
        info: &RunInfo,
        create: Create<W>,
    ) -> Result<Recorder<W>, Error> {
        let mut r = create(&self.options(opts, 0), info)?;
        r.write_start(&self.start(None));
        Ok(r)
    }

    /// The step the file in progress starts at.
    pub fn first_step(&self) -> u64 {
        self.first_step
    }

    /// Whether the file in progress is full, holding `elapsed_s` of the run's time and `bytes`
    /// bytes (never while it holds no step).
    pub fn due(&self, elapsed_s: f64, bytes: u64) -> bool {
        elapsed_s > 0.0 && self.policy.due(elapsed_s, bytes)
    }

    /// Ends the file in progress at `state`, the bank's after `steps` steps of run `info`, and
    /// goes on in the next (made by `create`): it starts with `info` with `state`'s parameters
    /// ([`info_at`]) and `state`. Returns what the finished file holds. If the next file
    /// cannot be created, the file in progress goes on, the run is not split again, and the
    /// error is returned.
    pub fn rotate<W: Write + Seek>(
        &mut self,
        recorder: &mut Recorder<W>,
        (opts, info, create): (&RecordOptions, &RunInfo, Create<W>),
        state: &BankState,
        steps: u64,
    ) -> Result<RecorderStats, Error> {
        let next = self.options(opts, self.index + 1);
        let mut r = match create(&next, &info_at(info, state)) {
            Ok(r) => r,
            Err(e) => {
                self.policy = SplitPolicy::default();
                return Err(e);
            }
        };
        (self.index, self.first_step) = (self.index + 1, steps);
        r.write_start(&self.start(Some(state)));
        let mut done = std::mem::replace(recorder, r);
        done.set_continues(self.file_name(self.index));
        done.finish()
    }
}

/// How a split run makes each file: [`Recorder::create`] (or a test's recorder).
pub type Create<W> = fn(&RecordOptions, &RunInfo) -> Result<Recorder<W>, Error>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_duration_out_of_range_names_the_parameter_and_its_range() {
        let e = SplitPolicy::new(-1.0, 0).unwrap_err().to_string();
        assert!(
            e.contains("record_max_duration") && e.contains("604800"),
            "{e}"
        );
        assert!(!SplitPolicy::new(0.0, 0).unwrap().splits());
        let p = SplitPolicy::new(0.5, 0).unwrap();
        assert!(!p.due(0.499, u64::MAX) && p.due(0.5, 0));
        let p = SplitPolicy::new(0.0, 1000).unwrap();
        assert!(!p.due(1e9, 999) && p.due(0.0, 1000));
    }
}
