//! A split recording's seams in the node (`record_max_duration`, `record_max_size`;
//! `record::split`): the recording thread decides that the file in progress is full, the
//! real-time loop hands over the bank's state at the next tick boundary, and the recording
//! thread goes on in the next file from exactly that state.
//!
//! The loop owns the bank, so the state has to come from it. [`Seam`] is what the two share: a
//! request flag and one state buffer. The recording thread sets the flag ([`Seam::request`]);
//! after its next step the loop sees it, fills the buffer with [`Bank::snapshot_into`] (no
//! allocation: the buffer is reused, and the lock is only tried, never waited for) and hands
//! [`Event::Seam`] to the record input sink right after that step's outputs and before any
//! input of the next step. The recording thread holds the inputs after that event until it has
//! written every output before the seam (they come through the output sink); then it finalizes
//! the file and opens the next one, which starts with the buffer's state
//! ([`NodeSplit::at_seam`]).
//!
//! [`Event::Seam`]: super::sink::Event::Seam

use std::io::{Seek, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use ros2_client::ros2::LogLevel;

use crate::model::{Bank, BankState};
use crate::record::recorder::SyncedFile;
use crate::record::split::{Create, SplitPolicy, SplitRun};
use crate::record::{with_causes, Error, RecordOptions, Recorder, RunInfo};

/// What the loop and the recording thread share (module docs).
#[derive(Debug, Default)]
pub struct Seam {
    requested: AtomicBool,
    state: Mutex<BankState>,
}

impl Seam {
    /// The recording thread: asks for the bank's state after the loop's next step.
    pub fn request(&self) {
        self.requested.store(true, Ordering::Release);
    }

    /// The loop, after a step: if a state was asked for, writes `bank`'s into the buffer and
    /// returns true (then the loop hands over [`Event::Seam`](super::sink::Event::Seam)). If
    /// the recording thread holds the buffer just now, the next step tries again.
    pub fn offer(&self, bank: &Bank) -> bool {
        if !self.requested.load(Ordering::Acquire) {
            return false;
        }
        let Ok(mut state) = self.state.try_lock() else {
            return false;
        };
        bank.snapshot_into(&mut state);
        self.requested.store(false, Ordering::Release);
        true
    }

    /// The recording thread: `f` of the last state the loop handed over.
    pub fn with_state<R>(&self, f: impl FnOnce(&BankState) -> R) -> R {
        match self.state.lock() {
            Ok(s) => f(&s),
            Err(poisoned) => f(&poisoned.into_inner()),
        }
    }
}

/// The recording of run `info` with `opts`: its file (the first of a split run if `policy`
/// splits) and, for a split run, its recording thread's side.
pub fn open(
    opts: &RecordOptions,
    info: &RunInfo,
    policy: SplitPolicy,
) -> Result<(Recorder, Option<NodeSplit<SyncedFile>>), Error> {
    if !policy.splits() {
        return Ok((Recorder::create(opts, info)?, None));
    }
    let name = (opts.file_name.clone())
        .unwrap_or_else(|| RecordOptions::default_file_name(info, chrono::Utc::now()));
    let (split, recorder) = NodeSplit::start(opts, info, (&name, policy), Recorder::create)?;
    Ok((recorder, Some(split)))
}

/// The recording thread's side of a split run.
pub struct NodeSplit<W: Write + Seek> {
    run: SplitRun,
    opts: RecordOptions,
    info: RunInfo,
    create: Create<W>,
    seam: Arc<Seam>,
    /// Stamp of the first tick of the file in progress, ns.
    file_start_ns: Option<i64>,
    /// Whether a state has been asked for and its seam not reached yet.
    requested: bool,
    /// What to log: each finished file, a file that could not be created.
    notes: Vec<(LogLevel, String)>,
}

impl<W: Write + Seek> NodeSplit<W> {
    /// Starts split run `run` of `info` with `opts`: its first file, made by `create`, and the
    /// seam the loop hands its states through.
    pub fn start(
        opts: &RecordOptions,
        info: &RunInfo,
        (file_name, policy): (&str, SplitPolicy),
        create: Create<W>,
    ) -> Result<(Self, Recorder<W>), Error> {
        let run = SplitRun::new(opts, file_name, policy);
        let recorder = run.create(opts, info, create)?;
        let split = NodeSplit {
            run,
            opts: opts.clone(),
            info: info.clone(),
            create,
            seam: Arc::new(Seam::default()),
            file_start_ns: None,
            requested: false,
            notes: Vec::new(),
        };
        Ok((split, recorder))
    }

    /// The seam for the loop.
    pub fn seam(&self) -> Arc<Seam> {
        self.seam.clone()
    }

    /// After the recording thread wrote up to a tick stamped `stamp_ns` into a file of
    /// `bytes` bytes: asks the loop for a state if the file is full.
    pub fn request_if_due(&mut self, stamp_ns: i64, bytes: u64) {
        if stamp_ns == 0 {
            return; // no tick yet
        }
        let start = *self.file_start_ns.get_or_insert(stamp_ns);
        let elapsed_s = (stamp_ns - start) as f64 * 1e-9;
        if !self.requested && self.run.due(elapsed_s, bytes) {
            self.seam.request();
            self.requested = true;
        }
    }

    /// The loop's state after `steps` steps, the last of them stamped `stamp_ns`, has
    /// arrived: `recorder`'s file is finalized, the next takes its place.
    pub fn at_seam(&mut self, recorder: &mut Recorder<W>, steps: u64, stamp_ns: i64) {
        self.requested = false;
        self.file_start_ns = Some(stamp_ns);
        let made = (&self.opts, &self.info, self.create);
        let rotated =
            (self.seam.clone()).with_state(|state| self.run.rotate(recorder, made, state, steps));
        let note = match rotated {
            Ok(done) => (
                LogLevel::Info,
                format!(
                    "{} finalized ({} ticks); the run goes on in {}",
                    done.path.display(),
                    done.ticks_written,
                    recorder.path().display()
                ),
            ),
            Err(e) => (
                LogLevel::Error,
                format!(
                    "cannot start the next file of the split run, recording on in {} (not \
                     split again): {}",
                    recorder.path().display(),
                    with_causes(&e)
                ),
            ),
        };
        self.notes.push(note);
    }

    /// What happened since the last call, to log.
    pub fn take_notes(&mut self) -> Vec<(LogLevel, String)> {
        std::mem::take(&mut self.notes)
    }
}
