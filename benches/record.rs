//! Recording benchmark: what recording costs and which chunk compression to use.
//!
//! For each compression (zstd, lz4, none) and two inputs, records 60 s at 1 kHz of the default
//! preset through the real [`Recorder`] (lossless, called inline and polled every 1024 ticks,
//! as `simulate`'s writer thread calls it) into a temporary directory, and prints messages/s,
//! MB/s written, bytes per tick on disk and the CPU time the recording took (the model's
//! outputs are computed beforehand, outside the measurement).
//! - `node-like`: a setpoint change every 0.5 s (what a node run with a client looks like).
//! - `sine`: a new setpoint every tick (what `simulate` records for sine/chirp profiles).
//!
//! Run: `cargo bench --bench record` (prints a table; no assertions).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use valve_sim::model::{Output, Valve, ValveParams};
use valve_sim::record::{
    CommandOrigin, CommandRecord, Compression, RecordOptions, Recorder, RunInfo,
};

const TICKS: u64 = 60_000;
const PERIOD_NS: i64 = 1_000_000;

/// Process CPU time (user + system) from /proc/self/stat.
fn cpu() -> Duration {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .map_or("", |(_, r)| r)
        .split_whitespace()
        .collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0)
    };
    // utime and stime are fields 14 and 15 of proc(5): 11 and 12 after the command name.
    Duration::from_millis((ticks(11) + ticks(12)) * 10)
}

fn setpoint(input: &str, i: u64) -> f64 {
    match input {
        "sine" => 5.0 + 4.0 * (i as f64 * 2.0 * std::f64::consts::PI * 7.0 / 1000.0).sin(),
        _ => [7.5, 2.5, 6.0, 4.0][(i / 500 % 4) as usize],
    }
}

/// Runs the model over the input; returns the outputs and the commands (step, value).
fn model_run(input: &str) -> (Vec<Output>, Vec<(u64, f64)>) {
    let mut valve = Valve::new(ValveParams::preset("mpye_5_1_8_hf").unwrap()).unwrap();
    let mut last = f64::NAN;
    let mut outs = Vec::with_capacity(TICKS as usize);
    let mut cmds = Vec::new();
    for i in 0..TICKS {
        let v = setpoint(input, i);
        if v.to_bits() != last.to_bits() {
            valve.command(v);
            cmds.push((i, v));
            last = v;
        }
        outs.push(valve.step());
    }
    (outs, cmds)
}

fn main() {
    let dir = std::env::temp_dir().join(format!("valve_sim_bench_{}", std::process::id()));
    let info = RunInfo::simulate(
        ValveParams::preset("mpye_5_1_8_hf").unwrap(),
        BTreeMap::new(),
    );
    println!(
        "{:10} {:5} {:>9} {:>10} {:>8} {:>10} {:>9} {:>11}",
        "input", "comp", "messages", "msg/s", "MB/s", "bytes/tick", "file MB", "CPU ms/60s"
    );
    for input in ["node-like", "sine"] {
        let (outs, cmds) = model_run(input);
        for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
            let _ = std::fs::remove_dir_all(&dir);
            let opts = RecordOptions {
                dir: dir.clone(),
                file_name: Some("bench.mcap".into()),
                compression,
                ..RecordOptions::default()
            };
            let (cpu0, t0) = (cpu(), Instant::now());
            let mut rec = Recorder::create(&opts, &info).unwrap();
            let mut c = cmds.iter().peekable();
            for (i, out) in outs.iter().enumerate() {
                let step = i as u64;
                while let Some((s, v)) = c.next_if(|(s, _)| *s == step) {
                    rec.command(&CommandRecord {
                        step: *s,
                        receive_time_ns: step as i64 * PERIOD_NS,
                        source_time_ns: step as i64 * PERIOD_NS,
                        voltage: *v,
                        origin: CommandOrigin::Profile,
                    });
                }
                rec.tick(step, out, (step as i64 + 1) * PERIOD_NS);
                if (step + 1).is_multiple_of(1024) {
                    rec.poll(Instant::now());
                }
            }
            let stats = rec.finish().unwrap();
            let (wall, cpu_used) = (t0.elapsed(), cpu() - cpu0);
            let bytes = std::fs::metadata(dir.join("bench.mcap")).unwrap().len();
            let secs = wall.as_secs_f64();
            println!(
                "{:10} {:5} {:>9} {:>10.0} {:>8.2} {:>10.1} {:>9.2} {:>11}",
                input,
                compression,
                stats.messages_written,
                stats.messages_written as f64 / secs,
                bytes as f64 / 1e6 / secs,
                bytes as f64 / TICKS as f64,
                bytes as f64 / 1e6,
                cpu_used.as_millis()
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
