//! SIGINT and SIGTERM during a `simulate` run (Ctrl-C, `timeout`, a job scheduler): the run
//! stops at a whole tick and ends as a full run ends, with its CSV ending at a whole row and
//! its recording finalized (it replays: the run so far), then exits 128 + the signal's number
//! (130 after SIGINT, 143 after SIGTERM, as a shell reports a process the signal ended).
//!
//! The handler only notes which signal came (one atomic store, async-signal-safe); the loop
//! asks [`Interrupt::stop`] before each tick. The model knows nothing of it.

use std::io;
use std::process::ExitCode;
use std::sync::atomic::{AtomicI32, Ordering::Relaxed};

/// The signal that asked the run to stop (0: none yet).
static RECEIVED: AtomicI32 = AtomicI32::new(0);

extern "C" fn note(signal: libc::c_int) {
    RECEIVED.store(signal, Relaxed);
}

/// The signals that stop a run, with their names.
const SIGNALS: [(libc::c_int, &str); 2] = [(libc::SIGINT, "SIGINT"), (libc::SIGTERM, "SIGTERM")];

/// SIGINT and SIGTERM, caught for the rest of the process (one run per process).
pub struct Interrupt(());

impl Interrupt {
    /// Catches SIGINT and SIGTERM from now on.
    pub fn catch() -> io::Result<Self> {
        for (signal, _) in SIGNALS {
            // SAFETY: `note` is async-signal-safe (one atomic store); the sigaction is fully
            // initialised (zeroed, then the handler and an empty mask).
            let ok = unsafe {
                let mut action: libc::sigaction = std::mem::zeroed();
                action.sa_sigaction = note as extern "C" fn(libc::c_int) as libc::sighandler_t;
                action.sa_flags = libc::SA_RESTART;
                libc::sigemptyset(&mut action.sa_mask);
                libc::sigaction(signal, &action, std::ptr::null_mut()) == 0
            };
            if !ok {
                return Err(io::Error::last_os_error());
            }
        }
        Ok(Interrupt(()))
    }

    /// Whether a signal asked the run to stop (checked before each tick).
    pub fn stop(&self) -> bool {
        RECEIVED.load(Relaxed) != 0
    }

    /// The run's exit code once its outputs are finished: 0, or 128 + the signal's number
    /// after a signal, which one line on stderr names with the ticks run (`done` of `ticks`).
    pub fn exit_code(&self, done: u64, ticks: u64) -> ExitCode {
        let signal = RECEIVED.load(Relaxed);
        let Some((_, name)) = SIGNALS.iter().find(|(s, _)| *s == signal) else {
            return ExitCode::SUCCESS;
        };
        crate::console::line(format_args!(
            "valve_sim simulate: {name}: stopped after {done} of {ticks} ticks; the CSV and \
             the recording (unless --no-record) end at that tick, finished"
        ));
        ExitCode::from(128 + signal as u8)
    }
}
