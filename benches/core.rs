//! The node's loop core (`node::rt::core`, sans-IO: no DDS, no clock) stepping a valve terminal
//! of N = 1, 10, 40 default valves (series flow model, 1 kHz): one tick of the whole bank with
//! its per-valve watchdogs, counters and tick events, as the node's loop thread runs it. With
//! `tests/bench/terminal.sh` (the node over DDS) it splits a tick's cost into the model, the
//! loop's bookkeeping and publishing; the slope over N is the marginal cost of a valve.
//!
//! Run: `cargo bench --bench core -- --warm-up-time 1 --measurement-time 4`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ros2_client::ParameterValue;
use valve_sim::msgs::Time;
use valve_sim::node::params::{ClockMode, Config};
use valve_sim::node::ros_args::{Origin, ParamAssignment};
use valve_sim::node::rt::core::{Command, Core};

/// A lock-step terminal of `n` valves `v0`.. with every valve's setpoint at 7.5 V.
fn terminal(n: usize) -> Core {
    let names = (0..n).map(|i| format!("v{i}")).collect();
    let assignment = ParamAssignment {
        name: "valves".into(),
        value: ParameterValue::StringArray(names),
        origin: Origin::CommandLine,
    };
    let (mut config, _) = Config::from_assignments(&[assignment]).expect("a terminal");
    config.node.clock_mode = ClockMode::Lockstep;
    let spec = config.bank_spec().expect("a bank");
    let mut core = Core::new(&spec, config.settings());
    let command = Command {
        valve: 0,
        value: f64::NAN,
        receive_time: Time::default(),
        source_time: None,
    };
    core.command_all(vec![7.5; n], command, &mut Vec::new());
    core
}

fn tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("core_tick_1khz_series");
    for n in [1, 10, 40] {
        let mut core = terminal(n);
        let mut out = Vec::with_capacity(4 * n + 8);
        g.bench_function(format!("{n}_valves"), |b| {
            b.iter(|| {
                out.clear();
                core.step_tick(&mut out);
                black_box(out.len())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, tick);
criterion_main!(benches);
