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
//! [`START_STATE`] record ([`Start`]): the run's id (the stem), the file's index, the step it
//! starts at and, from the second file on, the bank's full state at that step as exact bit
//! patterns, from which replay re-simulates. The final record of every file but the last says
//! which file the run continues in ([`CONTINUES`]). Replay checks each seam: the next file's
//! start state is, bit for bit, the re-simulated state at the end of the file before it
//! (`record::verify::run_set`).

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use crate::model::{BankState, ValveState, STATE_WORDS};

use super::meta::{joint_params, RunInfo};
use super::recorder::{RecordOptions, Recorder, RecorderStats};
use super::Error;

/// Name of the metadata record that says where in its run a file of a split run starts.
pub const START_STATE: &str = "valve_sim.start_state";

/// Key of the final metadata record of a split run's file that is not its last: the name of
/// the next file.
pub const CONTINUES: &str = "continues";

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

/// Where a file of a split run starts (module docs): the [`START_STATE`] record.
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    /// The run's id: the stem its files are named after.
    pub run_id: String,
    pub index: u32,
    /// Steps completed before the file's first step.
    pub first_step: u64,
    /// The bank's dynamic state after `first_step` steps (`None` in the first file: at rest);
    /// its parameters and actuators are those of the file's `valve_sim` record.
    pub state: Option<BankState>,
}

/// One state word as text: the 16 hex digits of its bits.
fn word(bits: u64) -> String {
    format!("{bits:016x}")
}

/// `valve.<i>`: the integrator, the setpoints, the counters ([`ValveState::words`]).
fn valve_words(v: &ValveState) -> String {
    v.words().map(word).join(",")
}

fn parse_words(key: &str, text: &str, n: usize) -> Result<Vec<u64>, Error> {
    let bad = || Error::Foreign {
        path: START_STATE.into(),
        reason: format!("`{key}` = `{text}` is not {n} comma-separated 16-digit hex words"),
    };
    let words = (text.split(','))
        .map(|w| match w.len() {
            16 => u64::from_str_radix(w, 16).map_err(|_| bad()),
            _ => Err(bad()),
        })
        .collect::<Result<Vec<u64>, _>>()?;
    (words.len() == n).then_some(words).ok_or_else(bad)
}

impl Start {
    /// The [`START_STATE`] record.
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::from([
            ("run_id".to_string(), self.run_id.clone()),
            ("file_index".to_string(), self.index.to_string()),
            ("first_step".to_string(), self.first_step.to_string()),
        ]);
        if let Some(s) = &self.state {
            m.insert("valves".into(), s.valves.len().to_string());
            m.insert("joints".into(), s.joints.len().to_string());
            for (i, v) in s.valves.iter().enumerate() {
                m.insert(format!("valve.{i}"), valve_words(v));
            }
            for (j, (q, qd)) in s.joints.iter().enumerate() {
                let w = [q, qd].map(|x| word(x.to_bits())).join(",");
                m.insert(format!("joint.{j}"), w);
            }
        }
        m
    }

    /// Parse a [`START_STATE`] record.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self, Error> {
        let get = |k: &str| {
            m.get(k)
                .ok_or_else(|| Error::MetaMissing(format!("{START_STATE}: {k}")))
        };
        let number = |k: &str| -> Result<u64, Error> {
            let t = get(k)?;
            t.parse().map_err(|_| Error::Foreign {
                path: START_STATE.into(),
                reason: format!("`{k}` = `{t}` is not a whole number"),
            })
        };
        let index = u32::try_from(number("file_index")?).map_err(|_| Error::Foreign {
            path: START_STATE.into(),
            reason: "`file_index` is beyond 2^32".into(),
        })?;
        let state = match m.contains_key("valves") {
            false => None,
            true => {
                let mut s = BankState::default();
                for i in 0..number("valves")? {
                    let key = format!("valve.{i}");
                    let w = parse_words(&key, get(&key)?, STATE_WORDS)?;
                    let w: [u64; STATE_WORDS] = w.try_into().expect("checked by parse_words");
                    s.valves.push(ValveState::from_words(&w));
                }
                for j in 0..number("joints")? {
                    let key = format!("joint.{j}");
                    let w = parse_words(&key, get(&key)?, 2)?;
                    s.joints.push((f64::from_bits(w[0]), f64::from_bits(w[1])));
                }
                Some(s)
            }
        };
        Ok(Start {
            run_id: get("run_id")?.clone(),
            index,
            first_step: number("first_step")?,
            state,
        })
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
    fn a_start_state_reads_back_bit_for_bit() {
        let v = ValveState {
            integrator: [1e-3, -0.0, f64::MIN_POSITIVE, 1.5, 6e5, 2.5, 1e5, 3.0],
            command_voltage: 12.0,
            applied_voltage: 10.0,
            tick: 7,
            clamped: 1,
            rejected: u64::MAX,
        };
        let start = Start {
            run_id: "valve_sim_x".into(),
            index: 3,
            first_step: 12_345,
            state: Some(BankState {
                valves: vec![v, ValveState::default()],
                joints: vec![(0.1, -f64::EPSILON)],
                ..BankState::default()
            }),
        };
        let back = Start::from_metadata(&start.to_metadata()).unwrap();
        let bits = |s: &Start| {
            let st = s.state.as_ref().unwrap();
            let v: Vec<u64> = st.valves[0].integrator.map(f64::to_bits).to_vec();
            (v, st.joints[0].1.to_bits())
        };
        assert_eq!(bits(&back), bits(&start));
        assert_eq!(back, start);
    }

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
