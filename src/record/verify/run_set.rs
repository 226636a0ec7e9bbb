//! Replay of a split run (`record::split`): every file re-simulated on its own from its start
//! state, then every seam checked.
//!
//! A file's [`START_STATE`](crate::record::start::START_STATE) record puts the re-simulation's
//! bank in the state it was in at the file's first step (`State::start`): its parameters are
//! the file's `valve_sim` record's, its dynamic state the record's bits. So a file of a split
//! run replays alone like any other recording.
//!
//! The files of a run, in any order, are sorted by index and must be one run: the same run id,
//! consecutive indices, each file but the last continuing in the next (the name its final
//! record gives). At each seam the next file's start state must be, bit for bit, the state the
//! re-simulation of the file before it ended in, after as many steps as the next file starts
//! at, with the same parameters in force. A directory ([`files_of`]) is a whole run: its first
//! file is file 0 and its last does not continue, so a file missing at either end is found as
//! one missing in between is.

use std::path::{Path, PathBuf};

use crate::model::BankState;

use super::{verify, Divergence, Error, Outcome, Report, State};
use crate::record::start::{loop_floats, servo_floats, Start};

/// What the replay of a split run checked: each file's report, in index order.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    pub files: Vec<(PathBuf, Report)>,
}

/// Result of the replay of a split run.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    /// Every file reproduced bit for bit and every seam joins.
    Identical(RunReport),
    /// File `.0` diverged (the files before it in the set are in the report).
    Diverged(PathBuf, Box<Divergence>, RunReport),
    /// File `.0` lost inputs while recording: it is verified up to there, and the run's later
    /// files and seams are not checked.
    InputsLost(PathBuf, RunReport),
}

/// The recordings (`*.mcap`) in `dir`, by name.
pub fn files_of(dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let read = |source| Error::Open {
        path: dir.to_path_buf(),
        source,
    };
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(read)? {
        let path = entry.map_err(read)?.path();
        if path.extension().is_some_and(|e| e == "mcap") {
            files.push(path);
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(Error::Seam(format!(
            "`{}` holds no recording (*.mcap)",
            dir.display()
        )));
    }
    Ok(files)
}

/// Replays the files `paths` of one split run (module docs); `whole`: they are the whole run
/// (a directory's), from file 0 to the last.
pub fn verify_run(
    paths: &[PathBuf],
    whole: bool,
    allow_truncated: bool,
) -> Result<RunOutcome, Error> {
    let mut files = Vec::new();
    for path in paths {
        match verify(path, allow_truncated)? {
            Outcome::Identical(r) => files.push((path.clone(), r)),
            Outcome::Diverged(d, r) => {
                files.push((path.clone(), r));
                return Ok(RunOutcome::Diverged(path.clone(), d, RunReport { files }));
            }
            Outcome::InputsLost(r) => {
                files.push((path.clone(), r));
                return Ok(RunOutcome::InputsLost(path.clone(), RunReport { files }));
            }
        }
    }
    let start = |(path, r): &(PathBuf, Report)| {
        r.start.clone().ok_or_else(|| {
            Error::Seam(format!(
                "`{}` is not a file of a split run (it has no start record)",
                path.display()
            ))
        })
    };
    let mut keyed = (files.into_iter())
        .map(|f| Ok((start(&f)?.index, f)))
        .collect::<Result<Vec<_>, Error>>()?;
    keyed.sort_by_key(|(index, _)| *index);
    let files: Vec<(PathBuf, Report)> = keyed.into_iter().map(|(_, f)| f).collect();
    let (first, last) = (&files[0], &files[files.len() - 1]);
    let (run, first_index) = (start(first)?.run_id, start(first)?.index);
    if whole && first_index != 0 {
        return Err(Error::Seam(format!(
            "run `{run}` starts with file {first_index} (`{}`): file 0 is missing",
            first.0.display()
        )));
    }
    for pair in files.windows(2) {
        seam(&pair[0], &pair[1], &run)?;
    }
    if let (true, Some(next)) = (whole, &last.1.continues) {
        return Err(Error::Seam(format!(
            "`{}` continues in `{next}`, which is missing",
            last.0.display()
        )));
    }
    Ok(RunOutcome::Identical(RunReport { files }))
}

/// Checks the seam between file `a` and file `b` of run `run`.
fn seam((a, ra): &(PathBuf, Report), (b, rb): &(PathBuf, Report), run: &str) -> Result<(), Error> {
    let (sa, sb) = (ra.start.as_ref(), rb.start.as_ref());
    let (sa, sb) = (sa.expect("checked"), sb.expect("checked"));
    let name = |p: &Path| p.display().to_string();
    let fail = |reason: String| {
        Err(Error::Seam(format!(
            "`{}` to `{}`: {reason}",
            name(a),
            name(b)
        )))
    };
    if sb.run_id != run {
        return fail(format!(
            "they are files of two runs, `{run}` and `{}`",
            sb.run_id
        ));
    }
    if sb.index != sa.index + 1 {
        return fail(format!(
            "file {} follows file {}: file {} is missing",
            sb.index,
            sa.index,
            sa.index + 1
        ));
    }
    let next = b.file_name().map(|n| n.to_string_lossy().into_owned());
    if ra.continues != next {
        return fail(format!(
            "the first says the run continues in {:?}",
            ra.continues.as_deref().unwrap_or("no file")
        ));
    }
    if ra.steps != sb.first_step {
        return fail(format!(
            "the first ends after step {}, the second starts at step {}",
            ra.steps, sb.first_step
        ));
    }
    let (Some(end), Some(state)) = (&ra.end_state, &sb.state) else {
        return fail("the second carries no start state".into());
    };
    match differs(end, state) {
        None => Ok(()),
        Some(what) => fail(format!(
            "the second's start state is not the state the first ends in: {what} differs"
        )),
    }
}

/// The first part of `b` that is not `a`'s to the bit.
fn differs(a: &BankState, b: &BankState) -> Option<String> {
    if a.valves.len() != b.valves.len() || a.joints.len() != b.joints.len() {
        return Some("the number of valves or joints".into());
    }
    for (i, (x, y)) in a.valves.iter().zip(&b.valves).enumerate() {
        if x.words() != y.words() {
            return Some(format!("valve {i}'s state"));
        }
        if a.params[i] != b.params[i] {
            return Some(format!("valve {i}'s parameters"));
        }
    }
    for (j, (x, y)) in a.joints.iter().zip(&b.joints).enumerate() {
        if (x.0.to_bits(), x.1.to_bits()) != (y.0.to_bits(), y.1.to_bits()) {
            return Some(format!("joint {j}'s mechanism"));
        }
        if a.actuators[j] != b.actuators[j] {
            return Some(format!("joint {j}'s actuator"));
        }
    }
    // A start record written before the loops carries none of their states.
    let bits = |xs: &mut dyn Iterator<Item = f64>| xs.map(f64::to_bits).collect::<Vec<_>>();
    let loops = |s: &BankState| bits(&mut s.pressure_loops.iter().flat_map(loop_floats));
    if !b.pressure_loops.is_empty() && loops(a) != loops(b) {
        return Some("a valve's pressure loop".into());
    }
    let servos = |s: &BankState| bits(&mut s.servos.iter().flat_map(servo_floats));
    if !b.servos.is_empty() && servos(a) != servos(b) {
        return Some("a joint's target or servo".into());
    }
    None
}

impl State {
    /// A [`Start`] record: the bank takes its state (with the parameters the file's `valve_sim`
    /// record put in force) and the re-simulation goes on from its first step.
    pub(super) fn start(&mut self, mut start: Start) -> Result<(), Error> {
        let path = self.path.clone();
        let bad = |reason: String| Error::StartState { path, reason };
        let Some(bank) = self.bank.as_mut() else {
            return Err(bad("it comes before the run metadata".into()));
        };
        if self.steps > 0 || self.report.messages_checked > 0 || !self.pending.is_empty() {
            return Err(bad("it comes after messages".into()));
        }
        match start.state.as_mut() {
            Some(s) => {
                s.params = bank.params().to_vec();
                s.actuators = bank.joints().iter().map(|j| j.actuator).collect();
                bank.restore(s).map_err(|e| bad(e.to_string()))?;
            }
            None if start.first_step > 0 => {
                return Err(bad(format!(
                    "the file starts at step {} but carries no state",
                    start.first_step
                )));
            }
            None => start.state = Some(bank.state()),
        }
        self.steps = start.first_step;
        self.last_step = start.first_step;
        self.limit = self.limit.saturating_add(start.first_step);
        self.report.steps = start.first_step;
        self.report.start = Some(start);
        Ok(())
    }
}
