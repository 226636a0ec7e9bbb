//! The assembled valve: spool step response, chamber filling, mass conservation and the first
//! law for the adiabatic chamber, mirror-image ports, RK4 order, determinism, commands, runtime
//! parameter changes, stability checks, and a property test over arbitrary setpoint histories.

use proptest::prelude::*;
use valve_sim::model::chamber::compact_wall_area;
use valve_sim::model::gas::{CRITICAL_FLOW_CONSTANT, KAPPA, R_AIR};
use valve_sim::model::{
    CommandOutcome, ConfigError, FlowModel, FlowRegime, Output, ThermoProcess, Valve, ValveParams,
    PRESETS,
};

fn preset(name: &str) -> ValveParams {
    ValveParams::preset(name).unwrap()
}

fn set(p: &mut ValveParams, assignments: &[&str]) {
    for a in assignments {
        p.set_assignment(a).unwrap();
    }
}

fn run(valve: &mut Valve, voltage: f64, ticks: usize) -> Vec<Output> {
    valve.command(voltage);
    (0..ticks).map(|_| valve.step()).collect()
}

/// A linear spool: no gas-dynamic forces, no dry friction, no lag.
fn linear_spool(model: &str) -> ValveParams {
    let mut p = preset(model);
    set(
        &mut p,
        &["gas_dynamic_forces=off", "friction_model=none", "t_em=0"],
    );
    p
}

#[test]
fn spool_step_response_matches_the_second_order_solution() {
    let mut p = linear_spool("mpye_5_1_8_hf");
    // eq. (8) as the paper has it: the spring, no integral action (the MPYE presets' position
    // loop adds a third, slow pole: tests/model_drive.rs)
    set(
        &mut p,
        &["rate_hz=10000", "substeps=4", "spool_drive=open_loop"],
    );
    let (m, k, f) = (p.spool_mass, p.spring_stiffness, p.viscous_friction);
    let wn = (k / m).sqrt();
    let zeta = f / (2.0 * (m * k).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let x_ss = p.k_em * 1.0 / k;
    let mut valve = Valve::new(p.clone()).unwrap();
    let out = run(&mut valve, 6.0, 2000);
    let mut peak: f64 = 0.0;
    for o in &out {
        let t = o.time_s;
        let analytic = x_ss
            * (1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin()));
        assert!(
            (o.spool_position - analytic).abs() < 1e-6 * x_ss,
            "t={t}: {} vs {analytic}",
            o.spool_position
        );
        peak = peak.max(o.spool_position);
    }
    let overshoot = peak / x_ss - 1.0;
    let analytic_overshoot = (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    assert!(
        (overshoot - analytic_overshoot).abs() < 1e-3,
        "{overshoot} vs {analytic_overshoot}"
    );
    // settled within 2 % after 4.6 / (zeta wn)
    let settle_tick = (4.6 / (zeta * wn) * 10_000.0).ceil() as usize;
    for o in &out[settle_tick..] {
        assert!((o.spool_position / x_ss - 1.0).abs() < 0.02);
    }
}

#[test]
fn chamber_fills_linearly_through_a_fixed_choked_opening() {
    let mut p = linear_spool("mpye_5_1_8_hf");
    set(
        &mut p,
        &[
            "flow_model=simple",
            // the annulus port (A = b s), the geometry of the formula below
            "port_shape=annulus",
            "leak_opening=0",
            "volume_a=0.005",
            "dead_volume_a=0",
        ],
    );
    p.k_em *= 1.5; // 10 V drives the spool onto its end stop: a fixed opening
    let mut valve = Valve::new(p.clone()).unwrap();
    let out = run(&mut valve, 10.0, 400);
    let (t1, t2) = (100, 300);
    for o in &out[t1..=t2] {
        assert_eq!(o.spool_position, p.x_max);
        assert_eq!(o.flow_regime, FlowRegime::Choked);
        assert!(o.pressure_a < 0.5 * p.supply_pressure);
    }
    let g =
        CRITICAL_FLOW_CONSTANT * p.mu * p.port_width * (p.x_max - p.overlap) * p.supply_pressure
            / p.supply_temperature.sqrt();
    let rate = R_AIR * p.ambient_temperature * g / p.volume_a;
    let dt = (t2 - t1) as f64 / p.rate_hz;
    let rise = out[t2].pressure_a - out[t1].pressure_a;
    assert!(
        (rise / (rate * dt) - 1.0).abs() < 1e-9,
        "{rise} vs {}",
        rate * dt
    );
    assert!((out[t1].mass_flow / g - 1.0).abs() < 1e-12);
}

/// The chamber states and the flows of its two edges at one output tick.
#[derive(Debug, Clone, Copy)]
struct ChamberSample {
    /// kg/s into the chamber through the supply edge, and into it through the exhaust edge.
    g_supply: f64,
    g_exhaust: f64,
    temperature: f64,
    mass: f64,
    pressure: f64,
}

/// Runs a setpoint history through a two-chamber valve and samples both chambers at the start
/// and after every output tick.
fn sampled_run(p: &ValveParams, history: &[(f64, usize)]) -> Vec<[ChamberSample; 2]> {
    let mut valve = Valve::new(p.clone()).unwrap();
    let sample = |valve: &Valve, o: &Output| {
        let (t, m) = (valve.chamber_temperatures(), valve.chamber_masses());
        let g = o.edge_mass_flow;
        [
            ChamberSample {
                g_supply: g[0],
                g_exhaust: -g[1],
                temperature: t[0],
                mass: m[0],
                pressure: o.pressure_a,
            },
            ChamberSample {
                g_supply: g[2],
                g_exhaust: -g[3],
                temperature: t[1],
                mass: m[1],
                pressure: o.pressure_b,
            },
        ]
    };
    let mut samples = vec![sample(&valve, &valve.output())];
    for &(u, ticks) in history {
        valve.command(u);
        for _ in 0..ticks {
            let o = valve.step();
            samples.push(sample(&valve, &o));
        }
    }
    samples
}

/// Trapezoidal integral of `f` over samples at spacing `dt`, and a bound on its error. On an
/// interval where the slope of `f` changes by J (smoothly, or at a kink: an edge opening, an
/// end stop, a flow-regime boundary) the rule errs by at most J dt^2 / 8, and the second
/// differences of the samples around it add up to J dt; so the error is at most dt/8 times
/// the sum of their magnitudes (to leading order in dt).
fn trapezoid(f: &[f64], dt: f64) -> (f64, f64) {
    let integral = f.windows(2).map(|w| 0.5 * (w[0] + w[1])).sum::<f64>() * dt;
    let curvature: f64 = f.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).abs()).sum();
    (integral, dt / 8.0 * curvature)
}

/// Fill, vent, hold at the closed centre and reverse: every edge flows both ways.
const BALANCE_HISTORY: [(f64, usize); 6] = [
    (8.0, 1600),
    (1.0, 1200),
    (6.5, 1400),
    (5.0, 800),
    (3.0, 1000),
    (9.5, 1200),
];

fn balance_params(process: ThermoProcess) -> ValveParams {
    let mut p = preset("mpye_5_1_8_hf");
    // 20 kHz output ticks (one RK4 step each) so that the test's quadrature is fine
    set(&mut p, &["chambers=2", "rate_hz=20000", "substeps=1"]);
    p.thermo_process = process;
    p
}

/// Continuity: the mass change of each chamber is the integral of the net flow through its two
/// edges as observed at the output ticks, to the bound on the quadrature's error.
fn mass_balance(process: ThermoProcess) {
    let p = balance_params(process);
    let samples = sampled_run(&p, &BALANCE_HISTORY);
    let dt = 1.0 / p.rate_hz;
    for c in 0..2 {
        let net: Vec<f64> = samples
            .iter()
            .map(|s| s[c].g_supply + s[c].g_exhaust)
            .collect();
        let (inflow, err) = trapezoid(&net, dt);
        let (first, last) = (samples[0][c], samples[samples.len() - 1][c]);
        let gain = last.mass - first.mass;
        let moved: f64 = net.iter().map(|g| g.abs()).sum::<f64>() * dt;
        assert!(moved > 1e-4, "chamber {c}: too little flow ({moved:e} kg)");
        assert!(
            (gain - inflow).abs() <= err + 1e-12 * moved,
            "chamber {c}: mass gain {gain:e} kg, integrated net inflow {inflow:e} kg \
             (quadrature error bound {err:e} kg)"
        );
    }
}

#[test]
fn mass_is_conserved_isothermal() {
    mass_balance(ThermoProcess::Isothermal);
}

#[test]
fn mass_is_conserved_adiabatic_and_polytropic() {
    mass_balance(ThermoProcess::Adiabatic);
    mass_balance(ThermoProcess::Polytropic);
}

/// First law for the adiabatic chamber (fixed volume, no heat, no work): the enthalpy carried
/// in, cp T_in per kg entering (supply temperature through the supply edge, ambient through
/// the exhaust edge) and cp T per kg leaving at the chamber temperature T, integrated over the
/// output ticks, equals the change of the internal energy cv m T = p V / (kappa - 1).
/// Tolerance: the bound on the test's trapezoidal quadrature (RK4's own error, O(h^4), and
/// rounding are far smaller); it is about 1e-4 of the energy moved, while an energy equation
/// without the inflow enthalpy (inflow at the chamber temperature, or outflow at the inflow
/// temperature) misses by 40 % or more.
#[test]
fn adiabatic_chamber_obeys_the_first_law() {
    let p = balance_params(ThermoProcess::Adiabatic);
    let cp = KAPPA * R_AIR / (KAPPA - 1.0);
    let samples = sampled_run(&p, &BALANCE_HISTORY);
    let dt = 1.0 / p.rate_hz;
    let enthalpy = |g: f64, t_in: f64, t: f64| cp * g * if g > 0.0 { t_in } else { t };
    for c in 0..2 {
        let h: Vec<f64> = samples
            .iter()
            .map(|s| {
                let s = s[c];
                enthalpy(s.g_supply, p.supply_temperature, s.temperature)
                    + enthalpy(s.g_exhaust, p.ambient_temperature, s.temperature)
            })
            .collect();
        let (inflow, err) = trapezoid(&h, dt);
        let (first, last) = (samples[0][c], samples[samples.len() - 1][c]);
        let volume = p.chamber_volume(c == 1);
        let gain = (last.pressure - first.pressure) * volume / (KAPPA - 1.0);
        let moved: f64 = h.iter().map(|x| x.abs()).sum::<f64>() * dt;
        let t_max = samples.iter().map(|s| s[c].temperature).fold(0.0, f64::max);
        assert!(
            t_max > p.supply_temperature + 20.0,
            "chamber {c} never heated: {t_max} K"
        );
        assert!(
            (gain - inflow).abs() <= err + 1e-12 * moved,
            "chamber {c}: internal energy gain {gain:e} J, integrated enthalpy inflow \
             {inflow:e} J (quadrature error bound {err:e} J)"
        );
    }
}

/// First law with wall heat: as above plus the heat through the wall, h A_w (T_amb - T) with
/// the compact-cylinder wall area of the fixed chamber, integrated the same way. The test fails
/// if the heat term is missing (it is about 10 % of the energy moved at this h), has the wrong
/// sign or the wrong factor (kappa - 1) / V.
#[test]
fn adiabatic_chamber_with_wall_heat_obeys_the_first_law() {
    let mut p = balance_params(ThermoProcess::Adiabatic);
    p.heat_transfer = 2000.0;
    let cp = KAPPA * R_AIR / (KAPPA - 1.0);
    let samples = sampled_run(&p, &BALANCE_HISTORY);
    let dt = 1.0 / p.rate_hz;
    let enthalpy = |g: f64, t_in: f64, t: f64| cp * g * if g > 0.0 { t_in } else { t };
    for c in 0..2 {
        let volume = p.chamber_volume(c == 1);
        let area = compact_wall_area(volume);
        let (mut flows, mut heat) = (Vec::new(), Vec::new());
        for s in &samples {
            let s = s[c];
            flows.push(
                enthalpy(s.g_supply, p.supply_temperature, s.temperature)
                    + enthalpy(s.g_exhaust, p.ambient_temperature, s.temperature),
            );
            heat.push(p.heat_transfer * area * (p.ambient_temperature - s.temperature));
        }
        let (h_in, h_err) = trapezoid(&flows, dt);
        let (q_in, q_err) = trapezoid(&heat, dt);
        let (first, last) = (samples[0][c], samples[samples.len() - 1][c]);
        let gain = (last.pressure - first.pressure) * volume / (KAPPA - 1.0);
        let moved: f64 = flows.iter().map(|x| x.abs()).sum::<f64>() * dt;
        assert!(
            q_in.abs() > 0.02 * moved,
            "chamber {c}: too little heat {q_in:e} J"
        );
        assert!(
            (gain - h_in - q_in).abs() <= h_err + q_err + 1e-12 * moved,
            "chamber {c}: internal energy gain {gain:e} J, enthalpy {h_in:e} J + heat {q_in:e} J \
             (quadrature error bound {:e} J)",
            h_err + q_err
        );
    }
}

/// Filling a 100 cm^3 chamber 1 -> 7 bar through the 1/8 HF valve (10 V step): the
/// open-system polytropic form with n = kappa is the adiabatic energy balance bit for bit, and
/// with n = 1.2 neither its temperature nor its pressure passes the adiabatic run's at any tick
/// (the closed-system law p / rho^n reached 511 K at n = 1.4 and pressures above the adiabatic
/// curve at n = 1.2, review D3). The adiabatic filling ends at the 388 K of the review's
/// energy balance (the limit kappa T_in = 410 K is approached only from vacuum).
#[test]
fn polytropic_filling_never_exceeds_the_adiabatic_temperature_or_pressure() {
    let fill = |process: &str, n: &str| {
        let mut p = preset("mpye_5_1_8_hf");
        set(
            &mut p,
            &[
                &format!("thermo_process={process}"),
                &format!("polytropic_exponent={n}"),
                "volume_a=0.0001",
                "dead_volume_a=0",
            ],
        );
        let mut valve = Valve::new(p).unwrap();
        valve.command(10.0);
        (0..200)
            .map(|_| {
                let o = valve.step();
                (o.pressure_a, valve.chamber_temperatures()[0])
            })
            .collect::<Vec<_>>()
    };
    let adiabatic = fill("adiabatic", "1.2");
    let kappa = fill("polytropic", "1.4");
    let n12 = fill("polytropic", "1.2");
    for ((a, k), n) in adiabatic.iter().zip(&kappa).zip(&n12) {
        assert_eq!(a.0.to_bits(), k.0.to_bits());
        assert_eq!(a.1.to_bits(), k.1.to_bits());
        // the pressure while rising (at the end both settle at the supply pressure, where
        // the cooler, denser polytropic gas may lead by a few Pa)
        let rising = a.0 < 0.95 * 701_325.0;
        assert!(
            (n.0 <= a.0 || !rising) && n.1 <= a.1 + 1e-9,
            "{n:?} above adiabatic {a:?}"
        );
    }
    let (p_end, t_end) = *adiabatic.last().unwrap();
    assert!(p_end > 6.9e5, "{p_end}");
    assert!(
        (370.0..400.0).contains(&t_end),
        "adiabatic end temperature {t_end} K"
    );
    let t_max = n12.iter().map(|s| s.1).fold(0.0, f64::max);
    assert!(t_max < 1.2 * 293.15 + 1e-9, "n = 1.2 reached {t_max} K");
}

/// Wall heat: after an adiabatic filling the closed valve (no leakage, closed centre: constant
/// mass and volume) lets the chamber cool as dT/dt = (T_amb - T) / tau, tau = m c_v / (h A_w).
/// Over one tau the excess temperature falls to 1/e of its value (to RK4's accuracy), and the
/// chamber ends at ambient.
#[test]
fn wall_heat_relaxes_the_temperature_to_ambient_with_the_stated_time_constant() {
    let mut p = preset("mpye_5_1_8_hf");
    set(
        &mut p,
        &[
            "thermo_process=adiabatic",
            "heat_transfer=50",
            "leak_opening=0",
            "t_em=0",
        ],
    );
    let mut valve = Valve::new(p.clone()).unwrap();
    run(&mut valve, 10.0, 15);
    run(&mut valve, 5.0, 30);
    let t0 = valve.chamber_temperatures()[0];
    let m = valve.chamber_masses()[0];
    assert!(t0 > p.ambient_temperature + 10.0, "{t0}");
    let cv = R_AIR / (KAPPA - 1.0);
    let tau = m * cv / (p.heat_transfer * compact_wall_area(p.chamber_volume(false)));
    let ticks = (tau * p.rate_hz).round() as usize;
    let elapsed = ticks as f64 / p.rate_hz;
    run(&mut valve, 5.0, ticks);
    assert_eq!(valve.chamber_masses()[0], m, "the closed chamber lost mass");
    let ratio =
        (valve.chamber_temperatures()[0] - p.ambient_temperature) / (t0 - p.ambient_temperature);
    let expected = (-elapsed / tau).exp();
    assert!(
        (ratio / expected - 1.0).abs() < 1e-4,
        "{ratio} vs {expected} (tau {tau} s)"
    );
    run(&mut valve, 5.0, 20 * ticks);
    assert!((valve.chamber_temperatures()[0] - p.ambient_temperature).abs() < 1e-3);
}

#[test]
fn adiabatic_filling_heats_the_chamber() {
    let mut p = preset("mpye_5_1_8_hf");
    set(&mut p, &["thermo_process=adiabatic"]);
    let mut valve = Valve::new(p.clone()).unwrap();
    run(&mut valve, 10.0, 20);
    assert!(valve.chamber_temperatures()[0] > p.ambient_temperature + 20.0);
}

#[test]
fn the_two_ports_are_mirror_images_around_5_v() {
    let mut p = preset("mpye_5_1_8_hf");
    set(&mut p, &["chambers=2"]);
    for d in [0.3, 1.5, 4.0] {
        let mut up = Valve::new(p.clone()).unwrap();
        let mut down = Valve::new(p.clone()).unwrap();
        let a = run(&mut up, 5.0 + d, 300);
        let b = run(&mut down, 5.0 - d, 300);
        for (a, b) in a.iter().zip(&b) {
            let tol = |x: f64| 1e-9 * x.abs().max(1e-12);
            assert!((a.spool_position + b.spool_position).abs() <= tol(a.spool_position));
            assert!((a.pressure_a - b.pressure_b).abs() <= 1e-9 * a.pressure_a);
            assert!((a.pressure_b - b.pressure_a).abs() <= 1e-9 * a.pressure_b);
            for (i, j) in [(0, 2), (1, 3), (2, 0), (3, 1)] {
                let (x, y) = (a.edge_mass_flow[i], b.edge_mass_flow[j]);
                assert!(
                    (x - y).abs() <= 1e-9 * x.abs().max(1e-9),
                    "edge {i}: {x} vs {y}"
                );
            }
        }
        // 0.3 V (6 % of the stroke) is inside the MPYE presets' 10 % overlap: only the
        // clearance leaks, so the port fills only outside it
        let last = a.last().unwrap();
        let open = d / 5.0 > p.overlap / p.x_max;
        assert!(
            !open || (last.pressure_a > 4e5 && last.pressure_b < 2e5),
            "{d}: {last:?}"
        );
    }
}

#[test]
fn rk4_error_drops_sixteenfold_when_the_step_halves() {
    let mut p = linear_spool("mpye_5_1_8_hf");
    set(&mut p, &["t_em=0.0005", "rate_hz=500"]);
    let final_position = |substeps: i64| {
        let mut q = p.clone();
        q.substeps = substeps;
        let mut valve = Valve::new(q).unwrap();
        run(&mut valve, 6.0, 3).last().unwrap().spool_position
    };
    let reference = final_position(640);
    let e1 = (final_position(10) - reference).abs();
    let e2 = (final_position(20) - reference).abs();
    let ratio = e1 / e2;
    assert!(
        (13.0..19.0).contains(&ratio),
        "error ratio {ratio} ({e1} / {e2})"
    );
}

#[test]
fn two_identical_runs_are_bitwise_identical() {
    for model in FlowModel::ALL {
        let mut p = preset("mpye_5_1_8_hf");
        p.flow_model = model;
        let go = || {
            let mut v = Valve::new(p.clone()).unwrap();
            let mut out = Vec::new();
            for (i, u) in [7.5, f64::NAN, 2.0, 11.0, 5.0].into_iter().enumerate() {
                out.extend(run(&mut v, u, 50 + i));
            }
            out
        };
        let (a, b) = (go(), go());
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(format!("{x:?}"), format!("{y:?}"));
            assert_eq!(x.pressure_a.to_bits(), y.pressure_a.to_bits());
            assert_eq!(x.spool_position.to_bits(), y.spool_position.to_bits());
        }
    }
}

#[test]
fn commands_are_clamped_or_rejected_and_counted() {
    let mut v = Valve::new(preset("mpye_5_1_8_hf")).unwrap();
    assert_eq!(v.command(7.0), CommandOutcome::Accepted);
    assert_eq!(v.command(f64::NAN), CommandOutcome::Rejected);
    let o = v.step();
    assert_eq!((o.command_voltage, o.applied_voltage), (7.0, 7.0));
    assert_eq!(v.command(-3.0), CommandOutcome::Clamped);
    assert_eq!(v.command(f64::INFINITY), CommandOutcome::Rejected);
    let o = v.step();
    assert_eq!((o.command_voltage, o.applied_voltage), (-3.0, 0.0));
    assert_eq!((o.clamped_commands, o.rejected_commands), (1, 2));
    assert_eq!(v.command(1e9), CommandOutcome::Clamped);
    assert_eq!(v.step().applied_voltage, 10.0);
    v.reset();
    let o = v.output();
    assert_eq!((o.tick, o.clamped_commands, o.applied_voltage), (0, 0, 5.0));
}

#[test]
fn closed_centre_holds_the_chamber_and_zero_lag_works() {
    let mut p = preset("mpye_5_1_8_hf");
    set(&mut p, &["t_em=0"]);
    let mut v = Valve::new(p).unwrap();
    run(&mut v, 10.0, 100);
    let o = run(&mut v, 5.0, 200);
    let last = o.last().unwrap();
    assert_eq!(last.flow_regime, FlowRegime::Closed);
    assert!(last.spool_position.abs() < 0.05 * v.params().x_max);
    // leakage only: the chamber barely moves over 0.1 s
    assert!((o[199].pressure_a - o[99].pressure_a).abs() < 0.05 * last.pressure_a);
}

#[test]
fn supply_pressure_changes_at_run_time_keep_the_state() {
    let p = preset("mpye_5_1_8_hf");
    let mut v = Valve::new(p.clone()).unwrap();
    let before = run(&mut v, 10.0, 500).last().copied().unwrap();
    assert!((before.pressure_a / p.supply_pressure - 1.0).abs() < 1e-3);
    let mut q = p.clone();
    q.set_str("supply_pressure", "801325").unwrap();
    v.update_params(q).unwrap();
    let first = v.step();
    assert!((first.pressure_a - before.pressure_a).abs() < 0.02 * before.pressure_a);
    assert_eq!(first.tick, before.tick + 1);
    let after = run(&mut v, 10.0, 500).last().copied().unwrap();
    assert!(
        (after.pressure_a / 801_325.0 - 1.0).abs() < 1e-3,
        "{after:?}"
    );
}

#[test]
fn invalid_and_unstable_parameter_sets_are_rejected_with_the_cause() {
    let mut p = preset("mpye_5_1_8_hf");
    let e = p.set_str("supply_pressure", "2e7").unwrap_err();
    assert!(
        e.to_string().contains("supply_pressure") && e.to_string().contains("20000000"),
        "{e}"
    );
    assert_eq!(p, preset("mpye_5_1_8_hf"), "a failed set changes nothing");
    assert!(matches!(
        p.set_str("overlap", "1"),
        Err(ConfigError::OutOfRange { .. })
    ));
    assert!(matches!(
        p.set_str("x_max", "abc"),
        Err(ConfigError::Parse { .. })
    ));
    assert!(matches!(
        p.set_str("nope", "1"),
        Err(ConfigError::Unknown(_))
    ));
    set(
        &mut p,
        &["t_em=0", "volume_a=1e-8", "dead_volume_a=0", "substeps=1"],
    );
    let e = Valve::new(p.clone()).unwrap_err();
    assert!(matches!(e, ConfigError::Unstable(_)));
    assert!(e.to_string().contains("chamber A"), "{e}");
    let mut ok = Valve::new(preset("mpye_5_1_8_hf")).unwrap();
    assert!(ok.update_params(p).is_err());
    assert_eq!(ok.params(), &preset("mpye_5_1_8_hf"));
}

#[test]
fn every_preset_and_flow_model_is_stable_at_1_khz() {
    for name in PRESETS {
        for model in FlowModel::ALL {
            let mut p = preset(name);
            p.flow_model = model;
            p.chambers = 2;
            assert_eq!(p.rate_hz, 1000.0);
            let mut v = Valve::new(p.clone()).unwrap_or_else(|e| panic!("{name}: {e}"));
            for u in [10.0, 0.0, 7.0, 5.0] {
                for o in run(&mut v, u, 150) {
                    assert!(o.pressure_a.is_finite() && o.spool_position.is_finite());
                    assert!(
                        o.pressure_a <= p.supply_pressure && o.pressure_a >= p.exhaust_pressure
                    );
                }
            }
        }
    }
}

fn setpoint() -> impl Strategy<Value = f64> {
    prop_oneof![
        0.0..10.0f64,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(-3.0),
        Just(1e9),
        Just(5.0),
        any::<f64>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn any_setpoint_history_keeps_outputs_finite_and_pressures_bounded(
        history in prop::collection::vec((setpoint(), 1usize..40), 1..12),
        model in 0usize..3,
        two in any::<bool>(),
    ) {
        let mut p = preset("mpye_5_1_8_hf");
        p.flow_model = FlowModel::ALL[model];
        p.chambers = if two { 2 } else { 1 };
        let mut v = Valve::new(p.clone()).unwrap();
        for (u, ticks) in history {
            for o in run(&mut v, u, ticks) {
                let fields = [o.time_s, o.command_voltage, o.applied_voltage, o.control_force,
                    o.spool_position, o.spool_velocity, o.opening, o.mass_flow, o.volume_flow,
                    o.standard_volume_flow, o.pressure_a, o.pressure_b, o.gas_dynamic_force];
                prop_assert!(fields.iter().chain(&o.edge_mass_flow).all(|x| x.is_finite()), "{o:?}");
                for pr in [o.pressure_a, o.pressure_b] {
                    prop_assert!(pr >= p.exhaust_pressure && pr <= p.supply_pressure, "{o:?}");
                }
                prop_assert!(o.opening.abs() <= 1.0);
                prop_assert!((0.0..=10.0).contains(&o.applied_voltage));
            }
        }
    }
}
