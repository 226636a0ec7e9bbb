//! The Newton series solve (model version 2) against the version-1 solve end to end: 60 s of
//! the `paper` preset (`series`; the one preset whose physics model version 2 left alone: the
//! MPYE presets' ports, flow force and masses changed with it) under a 0.5-50 Hz chirp, every
//! 50th output tick compared with what model version 1 produced,
//! `tests/golden/series_v1_chirp60.csv`, made with the version-1 binary (commit 6abd050) as
//! `valve_sim simulate --preset paper --input chirp:amplitude=4,f0=0.5,f1=50,end=60 --duration 60
//! --out X --no-record` (columns tick, spool position and velocity, mass flow, pressure A,
//! gas-dynamic force, every 50th tick).
//!
//! Tolerance: every signal within [`AGREEMENT`] of its largest magnitude over the run. The two
//! solves agree on p1 within 1.7e-10 (relative, `model::series_reference`), and the run moves
//! the outputs by at most 3e-9 of full scale (the mass flow; the pressure 2e-11, the spool 2e-12).

use std::io;

use valve_sim::cli::profile::Profile;
use valve_sim::cli::simulate::{run_ticks, ProfileCommand, TickSink};
use valve_sim::model::{Output, Valve, ValveParams};

/// Largest difference from version 1, relative to each signal's full scale.
const AGREEMENT: f64 = 1e-8;
const REFERENCE: &str = include_str!("golden/series_v1_chirp60.csv");

/// Keeps every 50th output tick's compared signals.
struct Every50(Vec<[f64; 6]>);

impl TickSink for Every50 {
    fn tick(&mut self, _: Option<&ProfileCommand>, o: &Output) -> io::Result<()> {
        if o.tick.is_multiple_of(50) {
            self.0.push([
                o.tick as f64,
                o.spool_position,
                o.spool_velocity,
                o.mass_flow,
                o.pressure_a,
                o.gas_dynamic_force,
            ]);
        }
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[test]
fn the_chirp_run_stays_within_the_solver_tolerance_of_model_version_1() {
    let reference: Vec<Vec<f64>> = REFERENCE
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    assert_eq!(reference.len(), 1200);
    let p = ValveParams::preset("paper").expect("preset");
    let mut valve = Valve::new(p).expect("valve");
    let profile: Profile = "chirp:amplitude=4,f0=0.5,f1=50,end=60"
        .parse()
        .expect("profile");
    let mut sink = Every50(Vec::new());
    run_ticks(&mut valve, &profile, 60_000, &mut sink).expect("run");
    assert_eq!(sink.0.len(), reference.len());
    let names = ["tick", "x", "v", "mass flow", "p_A", "F_gd"];
    for c in 0..6 {
        let scale = reference.iter().map(|r| r[c].abs()).fold(0.0, f64::max);
        let worst = sink
            .0
            .iter()
            .zip(&reference)
            .map(|(n, o)| (n[c] - o[c]).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= AGREEMENT * scale,
            "{}: {worst:e} off version 1 (full scale {scale:e})",
            names[c]
        );
    }
}
