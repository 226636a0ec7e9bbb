//! Model benchmarks:
//! - one 1 kHz output tick (all substeps) per flow model on the default preset, with the spool
//!   moving and the chamber filling (a sine setpoint), goals < 2 us simple/iso6358, < 10 us series;
//! - a headless `simulate` of 60 s at 1 kHz of the default preset as it is (its flow model) with
//!   no output at all, into a CSV that is discarded and into a real file in a temporary
//!   directory, goal < 0.3 s.
//!
//! Run: `cargo bench --bench model -- --warm-up-time 1 --measurement-time 3`

use std::fs::File;
use std::hint::black_box;
use std::io::{self, BufWriter};

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use valve_sim::cli::profile::Profile;
use valve_sim::cli::simulate::{run_ticks, CsvSink};
use valve_sim::model::{FlowModel, ParamValue, Valve, ValveParams, DEFAULT_PRESET};

fn params(model: FlowModel) -> ValveParams {
    let mut p = ValveParams::preset(DEFAULT_PRESET).expect("default preset");
    p.set("flow_model", &ParamValue::Str(model.to_string()))
        .expect("flow model");
    p
}

const MODELS: [FlowModel; 3] = [FlowModel::Simple, FlowModel::Series, FlowModel::Iso6358];

fn tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("tick_1khz");
    for model in MODELS {
        let p = params(model);
        assert_eq!(p.rate_hz, 1000.0, "the default preset ticks at 1 kHz");
        let profile: Profile = "sine:amplitude=4,freq=7".parse().expect("profile");
        let mut valve = Valve::new(p).expect("valid preset");
        // Cycle through a 1 s sine so every tick has a new command and the flow changes
        // direction (valve reset each cycle keeps the chamber in a representative state).
        let mut i = 0u64;
        g.bench_function(model.to_string(), |b| {
            b.iter(|| {
                if i == 1000 {
                    valve.reset();
                    i = 0;
                }
                valve.command(profile.voltage_at(i as f64 * 1e-3));
                i += 1;
                black_box(valve.step())
            })
        });
    }
    g.finish();
}

const SIM_TICKS: u64 = 60_000;

fn simulate(c: &mut Criterion) {
    let profile: Profile = "chirp:amplitude=4,f0=0.5,f1=50,end=60"
        .parse()
        .expect("profile");
    let mut g = c.benchmark_group("simulate_60s_1khz");
    g.sample_size(10);
    let default = ValveParams::preset(DEFAULT_PRESET).expect("default preset");
    let fresh = || Valve::new(default.clone()).expect("valid preset");
    // The model and profile alone (no sink), to separate the CSV's share.
    g.bench_function("no_output", |b| {
        b.iter_batched(
            fresh,
            |mut valve| {
                run_ticks(
                    &mut valve,
                    &profile,
                    SIM_TICKS,
                    &mut None::<CsvSink<io::Sink>>,
                )
                .expect("no sink")
            },
            BatchSize::PerIteration,
        )
    });
    g.bench_function("csv_discarded", |b| {
        b.iter_batched(
            fresh,
            |mut valve| {
                let mut sink = CsvSink::new(io::sink()).expect("header");
                run_ticks(&mut valve, &profile, SIM_TICKS, &mut sink).expect("sink");
            },
            BatchSize::PerIteration,
        )
    });
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.csv");
    g.bench_function("csv_file", |b| {
        b.iter_batched(
            fresh,
            |mut valve| {
                let file = File::create(&path).expect("create");
                let mut sink =
                    CsvSink::new(BufWriter::with_capacity(1 << 16, file)).expect("header");
                run_ticks(&mut valve, &profile, SIM_TICKS, &mut sink).expect("write");
            },
            BatchSize::PerIteration,
        )
    });
    g.finish();
}

criterion_group!(benches, tick, simulate);
criterion_main!(benches);
