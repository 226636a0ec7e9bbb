//! The spool drive (`spool_drive`, src/model/drive.rs): the MPYE presets' position loop
//! rejects the flow force, its drive force stays within `drive_force_max`, and its integral
//! does not wind up while the drive is saturated.

use valve_sim::model::gas::P_ATM;
use valve_sim::model::{Output, ValveParams, PRESETS};

/// A preset at 10 V with choked flow 7 -> 1 bar into a 1 m^3 chamber A (it stays choked:
/// the largest valve, ~0.04 kg/s, raises its 1.2 kg of air by < 2 % in the run) and B
/// venting; the outputs of `ticks` ticks.
fn choked_full_stroke(
    name: &str,
    set: &[(&str, &str)],
    ticks: usize,
) -> (ValveParams, Vec<Output>) {
    let mut p = ValveParams::preset(name).unwrap();
    p.supply_pressure = 7.0e5;
    p.exhaust_pressure = P_ATM;
    p.chambers = 2;
    p.volume_a = 1.0;
    p.dead_volume_a = 0.0;
    for (k, v) in set {
        p.set_str(k, v).unwrap();
    }
    let mut valve = valve_sim::model::Valve::new(p.clone()).unwrap();
    valve.command(10.0);
    let out = (0..ticks).map(|_| valve.step()).collect();
    (p, out)
}

fn mpye_presets() -> impl Iterator<Item = &'static str> {
    PRESETS.iter().copied().filter(|n| *n != "paper")
}

#[test]
fn position_loop_holds_full_stroke_against_the_choked_flow_force() {
    for name in mpye_presets() {
        let (p, out) = choked_full_stroke(name, &[], 500);
        let last = out.last().unwrap();
        assert!(
            last.pressure_a < 1.05e5,
            "{name}: chamber A no longer near 1 bar"
        );
        assert!(last.gas_dynamic_force > 0.0, "{name}: no flow force");
        assert!(
            last.spool_position >= 0.99 * p.x_max,
            "{name}: spool at {:.2} % of x_max",
            100.0 * last.spool_position / p.x_max
        );
        // The same valve open loop stops short (the defect the loop fixes): the test can fail.
        let (p, out) = choked_full_stroke(name, &[("spool_drive", "open_loop")], 500);
        let x = out.last().unwrap().spool_position;
        assert!(x < 0.99 * p.x_max, "{name} open loop: {x}");
    }
}

#[test]
fn position_loop_drive_force_never_exceeds_its_limit() {
    for name in mpye_presets() {
        let p = ValveParams::preset(name).unwrap();
        // A limit well below the 2 k_sp x_max of the preset, above the flow force: the step
        // from the centre to 10 V saturates the drive.
        let limit = 0.4 * p.spring_stiffness * p.x_max;
        let (p, out) = choked_full_stroke(name, &[("drive_force_max", &limit.to_string())], 500);
        let peak = out
            .iter()
            .map(|o| o.control_force.abs())
            .fold(0.0, f64::max);
        assert!(peak <= limit, "{name}: drive force {peak} > {limit}");
        assert!(
            peak >= 0.999 * limit,
            "{name}: the limit was never reached ({peak})"
        );
        let x = out.last().unwrap().spool_position;
        assert!(x >= 0.99 * p.x_max, "{name}: {x} with the lower limit");
    }
}

#[test]
fn saturated_loop_does_not_wind_up() {
    // 5 -> 7.5 V with the drive limited to 0.1 k_sp x_max: the proportional demand alone
    // (0.5 k_sp x_max) saturates it for most of the move. Conditional integration keeps z
    // from growing meanwhile: the spool overshoots by 7.0 % (zeta = 0.7 gives 4.6 %, the
    // integral's share and the slew the rest); integrating through the saturation (no
    // anti-windup) overshoots by 14.2 %.
    for name in mpye_presets() {
        let mut p = ValveParams::preset(name).unwrap();
        for (k, v) in [("gas_dynamic_forces", "off"), ("friction_model", "none")] {
            p.set_str(k, v).unwrap();
        }
        p.drive_force_max = 0.1 * p.spring_stiffness * p.x_max;
        let x_set = p.k_em * 2.5 / p.spring_stiffness;
        let mut valve = valve_sim::model::Valve::new(p).unwrap();
        valve.command(7.5);
        let peak = (0..500)
            .map(|_| valve.step().spool_position)
            .fold(0.0, f64::max);
        assert!(
            peak < 1.08 * x_set,
            "{name}: overshoot {:.1} %",
            100.0 * (peak / x_set - 1.0)
        );
    }
}
