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
use valve_sim::model::JointTarget;
use valve_sim::msgs::Time;
use valve_sim::node::params::{ClockMode, Config};
use valve_sim::node::ros_args::{Origin, ParamAssignment};
use valve_sim::node::rt::core::{Command, Core};

fn assign(name: &str, value: ParameterValue) -> ParamAssignment {
    ParamAssignment {
        name: name.into(),
        value,
        origin: Origin::CommandLine,
    }
}

/// The lock-step loop core of the node configured by `assignments`.
fn core_of(assignments: &[ParamAssignment]) -> Core {
    let (mut config, _) = Config::from_assignments(assignments).expect("a configuration");
    config.node.clock_mode = ClockMode::Lockstep;
    let spec = config.bank_spec().expect("a bank");
    Core::new(&spec, config.settings())
}

/// A lock-step terminal of `n` valves `v0`.. with every valve's setpoint at 7.5 V.
fn terminal(n: usize) -> Core {
    let names = (0..n).map(|i| format!("v{i}")).collect();
    let mut core = core_of(&[assign("valves", ParameterValue::StringArray(names))]);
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

/// The muscle-pair elbow (10 substeps) held at rest, by its valves closed at 5 V (`control` =
/// `voltage`) or by its servo holding 0 rad (`position`): the same still plant, so the
/// difference is the servo's and the two pressure loops' cost per tick.
fn elbow(control: &str) -> Core {
    let strings =
        |v: &[&str]| ParameterValue::StringArray(v.iter().map(|s| s.to_string()).collect());
    let string = |s: &str| ParameterValue::String(s.into());
    let mut assignments = vec![
        assign("valves", strings(&["flexor", "extensor"])),
        assign("joints", strings(&["elbow"])),
        assign("elbow.actuator", string("muscle_pair")),
        assign("elbow.valves", strings(&["flexor", "extensor"])),
        assign("substeps", ParameterValue::Integer(10)),
    ];
    for v in ["flexor", "extensor"] {
        assignments.push(assign(&format!("{v}.chambers"), ParameterValue::Integer(1)));
        assignments.push(assign(&format!("{v}.control"), string(control)));
    }
    let mut core = core_of(&assignments);
    let command = |valve, value| Command {
        valve,
        value,
        receive_time: Time::default(),
        source_time: None,
    };
    if control == "voltage" {
        core.command(command(0, 5.0), &mut Vec::new());
        core.command(command(1, 5.0), &mut Vec::new());
    } else {
        let target = JointTarget {
            position: 0.0,
            ..Default::default()
        };
        core.target(0, target, Time::default(), None, &mut Vec::new());
    }
    core
}

fn control(c: &mut Criterion) {
    let mut g = c.benchmark_group("core_tick_1khz_elbow");
    for mode in ["voltage", "position"] {
        let mut core = elbow(mode);
        let mut out = Vec::with_capacity(16);
        g.bench_function(mode, |b| {
            b.iter(|| {
                out.clear();
                core.step_tick(&mut out);
                black_box(out.len())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, tick, control);
criterion_main!(benches);
