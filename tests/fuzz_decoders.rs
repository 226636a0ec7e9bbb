//! Fuzzing every decoder that takes outside bytes, in-process: a fixed-seed budget
//! of damaged inputs per decoder (a few seconds), every kept regression input under
//! `tests/fuzz/regressions/`, the bugs the campaign found, and the long campaign itself
//! (`#[ignore]`d; `tests/fuzz/campaign.sh` runs it and prints its figures).

#[path = "fuzz/harness.rs"]
mod harness;
mod record_common;

use std::path::{Path, PathBuf};

use harness::{campaign, peak_rss_kib, regressions, Decoder};
use record_common::{record, rewrite_messages};
use valve_sim::msgs::{Float64, StepRequest, TriggerRequest};
use valve_sim::record::verify::{verify, Outcome};
use valve_sim::record::{cdr, Compression, Error};

/// Recordings of 400 steps (commands, a parameter change, a reset), each compression.
fn recordings(dir: &Path) -> Vec<Vec<u8>> {
    [Compression::Zstd, Compression::Lz4, Compression::None]
        .into_iter()
        .enumerate()
        .map(|(i, c)| std::fs::read(record(&dir.join(i.to_string()), c, 400).0).unwrap())
        .collect()
}

fn decoders(dir: &Path) -> Vec<Decoder> {
    use ros2_client::rcl_interfaces::GetParametersRequest;
    let text = |t: &str| vec![t.as_bytes().to_vec()];
    vec![
        Decoder {
            name: "mcap",
            seeds: recordings(dir),
            run: harness::mcap,
        },
        Decoder {
            name: "cdr_command",
            seeds: vec![cdr::encode(&Float64 { data: 7.5 })],
            run: harness::cdr_command,
        },
        Decoder {
            name: "cdr_services",
            seeds: vec![
                cdr::encode(&StepRequest {
                    command_voltage: 6.0,
                    ticks: 10,
                    ..StepRequest::default()
                }),
                cdr::encode(&StepRequest {
                    command_voltage: f64::NAN,
                    ticks: 1,
                    command_voltages: vec![1.0, f64::NAN],
                    pressure_setpoints: vec![3e5, f64::NAN],
                    joint_names: vec!["elbow".into()],
                    joint_positions: vec![0.5],
                    joint_velocities: vec![],
                    joint_efforts: vec![2.0],
                }),
                cdr::encode(&TriggerRequest::default()),
                cdr::encode(&GetParametersRequest {
                    names: vec!["supply_pressure".into(), "preset".into()],
                }),
            ],
            run: harness::cdr_services,
        },
        Decoder {
            name: "params_yaml",
            seeds: text(
                "/**:\n  ros__parameters:\n    supply_pressure: 6.0e5\n    preset: mpye_5_1_8_hf\n\
                 /left/valve:\n  ros__parameters:\n    rate_hz: 500\n    flags: [1, 2, 3]\n",
            ),
            run: harness::params_yaml,
        },
        Decoder {
            name: "ros_args",
            seeds: text(
                "--ros-args -r __node:=valve -r __ns:=/left -r cmd:=/x -p supply_pressure:=5.5e5 \
                 -p preset:=mpye_5_1_8_hf -p l:=[1,2] --log-level valve:=debug -- --ros-args",
            ),
            run: harness::ros_args_text,
        },
        Decoder {
            name: "csv_profile",
            seeds: text("t,voltage\n# ramp\n0,5\n0.25,7.5\n0.5,2.5e0\n1.0,10\n"),
            run: harness::csv_profile,
        },
    ]
}

#[test]
fn fuzz_budget_every_decoder_ends_in_time_without_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    for dec in decoders(dir) {
        let cases = if dec.name == "mcap" { 150 } else { 500 };
        let t = campaign(&dec, cases, 12, &dir.join("cases"));
        assert!(
            t.failures.is_empty(),
            "{}: {:?}",
            dec.name,
            t.failures.keys().collect::<Vec<_>>()
        );
    }
}

#[test]
fn fuzz_regressions_every_kept_input_ends_in_time_without_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    for dec in decoders(dir) {
        let failed = regressions(&dec, &dir.join("cases"));
        assert!(failed.is_empty(), "{}: {failed:?}", dec.name);
    }
}

/// Run `verify` on its own thread: `None` if it is still running after the limit.
fn verify_bounded(path: PathBuf, allow_truncated: bool) -> Option<Result<Outcome, Error>> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(verify(&path, allow_truncated));
    });
    rx.recv_timeout(harness::LIMIT).ok()
}

#[test]
fn replay_of_a_step_beyond_the_file_is_corruption_not_an_endless_re_simulation() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (clean, _) = record(dir, Compression::Zstd, 400);
    let bad = dir.join("bad.mcap");
    // A valid file (fresh CRCs) whose one `state` message claims a step 2^31 ahead.
    rewrite_messages(&clean, &bad, |topic, h, _| {
        if topic.ends_with("/state") && h.sequence == 200 {
            h.sequence += 1 << 31;
        }
    });
    for allow in [false, true] {
        match verify_bounded(bad.clone(), allow) {
            Some(Err(Error::StepBeyondFile { step, limit, .. })) => {
                assert_eq!(step, 200 + (1 << 31));
                assert!(limit <= 800, "limit {limit}");
            }
            None => panic!("replay still running after {:?}", harness::LIMIT),
            Some(other) => panic!("expected StepBeyondFile, got {other:?}"),
        }
    }
}

#[test]
fn replay_of_a_damaged_chunk_is_corruption_naming_the_chunk_not_a_divergence() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (clean, _) = record(dir, Compression::None, 400);
    let mut b = std::fs::read(&clean).unwrap();
    // The first chunk (opcode 6) with messages; flip the last byte (the last field) of a
    // message in its middle, so that the messages before it are read and compared first.
    let len = |b: &[u8], at: usize| u64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap());
    let (mut at, mut chunk) = (8, 0);
    let message_ends = loop {
        let end = at + 9 + len(&b, at) as usize;
        let mut ends = Vec::new();
        if b[at] == 6 {
            let mut inner = at + 9 + 40; // times, sizes, CRC, no compression, records length
            while inner < end {
                let next = inner + 9 + len(&b, inner) as usize;
                if b[inner] == 5 {
                    ends.push(next);
                }
                inner = next;
            }
            if !ends.is_empty() {
                break ends;
            }
            chunk += 1;
        }
        at = end;
    };
    b[message_ends[message_ends.len() / 2] - 1] ^= 0x01;
    let bad = dir.join("bad.mcap");
    std::fs::write(&bad, &b).unwrap();
    for allow in [false, true] {
        match verify_bounded(bad.clone(), allow) {
            Some(Err(e)) => {
                let named = matches!(e, Error::BadChunk { chunk: c, offset, .. }
                    if c == chunk && offset == at as u64);
                assert!(named, "expected chunk {chunk} at byte {at}, got {e:?}");
                let text = format!("chunk {chunk} (the chunk record at byte {at})");
                assert!(e.to_string().contains(&text), "{e}");
            }
            other => panic!("expected BadChunk, got {other:?}"),
        }
    }
}

/// The long campaign: `FUZZ_CASES` (default 10 000) damaged inputs per decoder; prints cases,
/// unique failures, total and worst time per case and peak memory, and keeps each failing
/// input under `target/fuzz-failures/<decoder>/`.
#[test]
#[ignore = "long campaign: tests/fuzz/campaign.sh"]
fn fuzz_campaign() {
    let cases = std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let seed = std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let keep = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-failures");
    println!("decoder       cases  failures  total s  worst ms  peak RSS MiB");
    let mut failures = 0;
    for dec in decoders(dir) {
        let t = campaign(&dec, cases, seed, &dir.join("cases"));
        for (k, (why, input)) in t.failures.iter().enumerate() {
            let d = keep.join(dec.name);
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join(format!("failure-{k}")), input).unwrap();
            println!("  {}: {why}", dec.name);
        }
        failures += t.failures.len();
        println!(
            "{:12} {:6} {:9} {:8.1} {:9.1} {:13.1}",
            dec.name,
            t.cases,
            t.failures.len(),
            t.total.as_secs_f64(),
            t.worst.as_secs_f64() * 1e3,
            peak_rss_kib() as f64 / 1024.0
        );
    }
    assert_eq!(
        failures,
        0,
        "unique failures (inputs in {})",
        keep.display()
    );
}
