//! Actuator benchmarks: one 1 kHz output tick (10 RK4 substeps) of the default valve driving a
//! DSNU-25 cylinder and of two valves driving the DMSP-20 muscle pair, with a sine setpoint, beside
//! the same valve on its fixed chambers at the same substeps (the cost of the coupling).
//!
//! Run: `cargo bench --bench actuator -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use valve_sim::cli::profile::Profile;
use valve_sim::model::actuator::cylinder::Cylinder;
use valve_sim::model::actuator::joint::MusclePair;
use valve_sim::model::{Actuated, Actuator, ValveParams, DEFAULT_PRESET};

fn valve(chambers: i64) -> ValveParams {
    let mut p = ValveParams::preset(DEFAULT_PRESET).expect("default preset");
    p.chambers = chambers;
    p.substeps = 10;
    p
}

fn tick(c: &mut Criterion) {
    let profile: Profile = "sine:amplitude=4,freq=3".parse().expect("profile");
    let mut g = c.benchmark_group("actuated_tick_1khz_10_substeps");
    let systems = [
        ("fixed", vec![valve(2)], Actuator::Fixed),
        (
            "cylinder",
            vec![valve(2)],
            Actuator::Cylinder(Cylinder::dsnu_25()),
        ),
        (
            "muscle_pair",
            vec![valve(1), valve(1)],
            Actuator::MusclePair(MusclePair::dmsp_20()),
        ),
    ];
    for (name, params, actuator) in systems {
        let mut sys = Actuated::new(&params, actuator).expect("stable system");
        let mut i = 0u64;
        g.bench_function(name, |b| {
            b.iter(|| {
                if i == 1000 {
                    sys.reset();
                    i = 0;
                }
                let u = profile.voltage_at(i as f64 * 1e-3);
                sys.command(0, u);
                sys.command(1, 10.0 - u);
                i += 1;
                black_box(sys.step())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, tick);
criterion_main!(benches);
