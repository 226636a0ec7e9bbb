//! Structured fuzzing of every decoder that takes outside bytes, with what stable Rust offers:
//! proptest-generated damage (bit flips, 8-byte overwrites, truncation, random bytes, corrupted
//! record lengths, splices) applied to valid seeds, every case run in-process on its own thread
//! with a time limit. A case fails if it panics or does not end within [`LIMIT`]; every result
//! must be a typed `Ok`/`Err`.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use valve_sim::cli::profile::Profile;
use valve_sim::msgs::{Float64, StepRequest, TriggerRequest};
use valve_sim::node::ros_args::RosArgs;
use valve_sim::record::reader::{scan, Reader};
use valve_sim::record::verify::{verify, Outcome};
use valve_sim::record::{cdr, Error};

/// A case that runs longer than this is a hang.
pub const LIMIT: Duration = Duration::from_secs(10);

/// One kind of damage; positions are taken modulo the input length.
#[derive(Debug, Clone)]
pub enum Damage {
    Flip {
        at: usize,
        bit: u8,
    },
    Overwrite {
        at: usize,
        bytes: [u8; 8],
    },
    Truncate {
        at: usize,
    },
    Random {
        at: usize,
        bytes: Vec<u8>,
    },
    /// The length field of the n-th top-level MCAP record (or 8 bytes at `n` elsewhere).
    RecordLength {
        n: usize,
        len: u64,
    },
    /// Copy `len` bytes from `from` and insert them at `to`.
    Splice {
        from: usize,
        len: usize,
        to: usize,
    },
}

fn one_damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        4 => (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Damage::Flip { at, bit }),
        2 => (any::<usize>(), any::<[u8; 8]>()).prop_map(|(at, bytes)| Damage::Overwrite { at, bytes }),
        1 => any::<usize>().prop_map(|at| Damage::Truncate { at }),
        1 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..64))
            .prop_map(|(at, bytes)| Damage::Random { at, bytes }),
        1 => (any::<usize>(), prop_oneof![any::<u64>(), 0u64..4096])
            .prop_map(|(n, len)| Damage::RecordLength { n, len }),
        1 => (any::<usize>(), 1usize..4096, any::<usize>())
            .prop_map(|(from, len, to)| Damage::Splice { from, len, to }),
    ]
}

/// One to three kinds of damage.
pub fn damages() -> impl Strategy<Value = Vec<Damage>> {
    prop::collection::vec(one_damage(), 1..4)
}

/// Offsets of the top-level MCAP records (after the 8 magic bytes).
fn record_starts(b: &[u8]) -> Vec<usize> {
    let mut at = 8;
    let mut out = Vec::new();
    while at + 9 <= b.len() {
        out.push(at);
        let len = u64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap());
        match usize::try_from(len)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
        {
            Some(next) if next > at => at = next,
            _ => break,
        }
    }
    out
}

/// Overwrite `b` at `at` with `bytes` (as many as fit).
fn put(b: &mut [u8], at: usize, bytes: &[u8]) {
    let end = (at + bytes.len()).min(b.len());
    b[at..end].copy_from_slice(&bytes[..end - at]);
}

/// `input` with `damage` applied in order.
pub fn apply(input: &[u8], damage: &[Damage]) -> Vec<u8> {
    let mut b = input.to_vec();
    for d in damage {
        if b.is_empty() {
            break;
        }
        let n = b.len();
        match d {
            Damage::Flip { at, bit } => b[at % n] ^= 1 << bit,
            Damage::Overwrite { at, bytes } => put(&mut b, at % n, bytes),
            Damage::Truncate { at } => b.truncate(at % n),
            Damage::Random { at, bytes } => put(&mut b, at % n, bytes),
            Damage::RecordLength { n: i, len } => {
                let starts = record_starts(&b);
                let at = match starts.len() {
                    0 => i % n,
                    k => starts[i % k] + 1,
                };
                put(&mut b, at, &len.to_le_bytes());
            }
            Damage::Splice { from, len, to } => {
                let from = from % n;
                let piece = b[from..(from + len).min(n)].to_vec();
                let to = to % n;
                b.splice(to..to, piece);
            }
        }
    }
    b
}

/// A decoder under test: its name (also its folder under `tests/fuzz/regressions/`), valid
/// inputs to damage, and how one input (written to `path` first) is run.
pub struct Decoder {
    pub name: &'static str,
    pub seeds: Vec<Vec<u8>>,
    /// `Err` is a result that is typed but breaks a bound (e.g. work out of proportion).
    pub run: fn(&Path, &[u8]) -> Result<(), String>,
}

/// Recordings: `replay --info` (the scan), `replay` and `replay --allow-truncated` (verify,
/// whose re-simulation may not exceed what the file holds), and `--publish`'s record reader.
pub fn mcap(path: &Path, _: &[u8]) -> Result<(), String> {
    let messages = scan(path).map_or(0, |s| s.messages);
    for allow in [false, true] {
        if let Ok(Outcome::Identical(r) | Outcome::Diverged(_, r)) = verify(path, allow) {
            if r.steps > 2 * messages {
                return Err(format!(
                    "{} steps re-simulated for {messages} messages",
                    r.steps
                ));
            }
        }
    }
    if let Ok(mut r) = Reader::open(path) {
        while let Ok(Some(_)) = r.next_record() {}
    }
    Ok(())
}

/// CDR of an incoming `command_voltage` (std_msgs/Float64).
pub fn cdr_command(_: &Path, b: &[u8]) -> Result<(), String> {
    let _: Result<Float64, Error> = cdr::decode(b);
    Ok(())
}

/// CDR of the service requests the node serves.
pub fn cdr_services(_: &Path, b: &[u8]) -> Result<(), String> {
    use ros2_client::rcl_interfaces::{GetParametersRequest, SetParametersRequest};
    let _: Result<StepRequest, Error> = cdr::decode(b);
    let _: Result<TriggerRequest, Error> = cdr::decode(b);
    let _: Result<SetParametersRequest, Error> = cdr::decode(b);
    let _: Result<GetParametersRequest, Error> = cdr::decode(b);
    Ok(())
}

fn ros_args(args: &[String]) {
    if let Ok(a) = RosArgs::parse(args, None) {
        let _ = a.parameter_assignments();
        let _ = a.fully_qualified_name();
    }
}

/// A `--params-file` YAML file.
pub fn params_yaml(path: &Path, _: &[u8]) -> Result<(), String> {
    let p = path.display().to_string();
    ros_args(&["--ros-args".into(), "--params-file".into(), p]);
    Ok(())
}

/// `--ros-args` (the input split into arguments at spaces).
pub fn ros_args_text(_: &Path, b: &[u8]) -> Result<(), String> {
    let text = String::from_utf8_lossy(b);
    ros_args(&text.split(' ').map(str::to_string).collect::<Vec<_>>());
    Ok(())
}

/// `simulate --input csv:FILE` profiles.
pub fn csv_profile(path: &Path, b: &[u8]) -> Result<(), String> {
    if let Ok(p) = Profile::from_csv(path, &String::from_utf8_lossy(b)) {
        for t in [-1.0, 0.0, 0.5, 1e9, f64::NAN] {
            let _ = p.voltage_at(t);
        }
    }
    Ok(())
}

/// What a failure was: a panic (with its message), a hang, or a broken bound.
fn outcome(
    run: fn(&Path, &[u8]) -> Result<(), String>,
    path: PathBuf,
    input: Vec<u8>,
) -> Result<(), String> {
    std::fs::write(&path, &input).expect("scratch file");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(|| run(&path, &input)).unwrap_or_else(|p| {
            let text = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("panic: {text}"))
        });
        if r.is_ok() {
            let _ = std::fs::remove_file(&path);
        }
        let _ = tx.send(r);
    });
    match rx.recv_timeout(LIMIT) {
        Ok(r) => r,
        Err(RecvTimeoutError::Timeout) => Err(format!("hang (over {LIMIT:?})")),
        Err(RecvTimeoutError::Disconnected) => Err("panic".into()),
    }
}

/// What a campaign over one decoder saw.
#[derive(Debug, Default)]
pub struct Tally {
    pub cases: u64,
    /// Failure text -> the first input that produced it.
    pub failures: std::collections::BTreeMap<String, Vec<u8>>,
    pub total: Duration,
    pub worst: Duration,
}

/// Run `cases` damaged inputs through `dec` from a fixed `seed`, scratch files in `dir`.
pub fn campaign(dec: &Decoder, cases: u64, seed: u8, dir: &Path) -> Tally {
    std::fs::create_dir_all(dir).expect("scratch dir");
    let mut runner = TestRunner::new_with_rng(
        Config {
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
    );
    let strategy = (0..dec.seeds.len(), damages());
    let mut t = Tally::default();
    for case in 0..cases {
        let (i, damage) = strategy.new_tree(&mut runner).expect("strategy").current();
        let input = apply(&dec.seeds[i], &damage);
        let start = Instant::now();
        let r = outcome(
            dec.run,
            dir.join(format!("{}-{case}", dec.name)),
            input.clone(),
        );
        let dt = start.elapsed();
        t.cases += 1;
        t.total += dt;
        t.worst = t.worst.max(dt);
        if let Err(e) = r {
            t.failures.entry(e).or_insert(input);
        }
    }
    t
}

/// Run every kept regression input of `dec` (`tests/fuzz/regressions/<name>/*`); the failures.
pub fn regressions(dec: &Decoder, dir: &Path) -> Vec<(PathBuf, String)> {
    std::fs::create_dir_all(dir).expect("scratch dir");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz/regressions")
        .join(dec.name);
    let Ok(entries) = std::fs::read_dir(&root) else {
        return Vec::new();
    };
    let mut failed = Vec::new();
    for (k, e) in entries.flatten().enumerate() {
        let input = std::fs::read(e.path()).expect("regression case");
        if let Err(why) = outcome(dec.run, dir.join(format!("{}-reg{k}", dec.name)), input) {
            failed.push((e.path(), why));
        }
    }
    failed
}

/// Peak resident memory of this process, KiB (Linux; 0 elsewhere).
pub fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        })
        .unwrap_or(0)
}
