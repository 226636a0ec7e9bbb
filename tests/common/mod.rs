//! Helpers shared by the integration tests: the `valve_sim` binary run as a user runs it, a
//! wait for a condition (with a time limit), and the FNV-1a hash that the golden outputs and
//! the recording format are pinned with.
#![allow(dead_code)] // each test binary uses a subset

use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// The binary under test, as cargo built it for the integration tests.
pub const BIN: &str = env!("CARGO_BIN_EXE_valve_sim");

/// A command of the binary under test, for arguments that are paths, a working directory or
/// other pipes; [`run`] for plain string arguments.
pub fn valve_sim() -> Command {
    Command::new(BIN)
}

/// Runs `valve_sim ARGS` to its end, stdout and stderr captured.
pub fn run(args: &[&str]) -> Output {
    valve_sim().args(args).output().expect("run valve_sim")
}

/// stdout and stderr of a run, as text.
pub fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// stderr of a run, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Polls `f` every 10 ms until it gives `Some`, and returns that; panics naming `what` when
/// `limit` has passed first.
pub fn wait_for<T>(what: &str, limit: Duration, mut f: impl FnMut() -> Option<T>) -> T {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(Instant::now() < deadline, "{what}: not within {limit:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// FNV-1a, 64 bit, fed with bytes or little-endian words.
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    pub fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    pub fn word(&mut self, w: u64) {
        self.bytes(&w.to_le_bytes());
    }

    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// The FNV-1a hash (64 bit) of `bytes`.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = Fnv1a::default();
    h.bytes(bytes);
    h.finish()
}
