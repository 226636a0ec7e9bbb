//! The linearised model (src/model/linear.rs): the spool mode against the known second-order
//! answer, Table 1 from the poles, and G(jw) against a small sine simulated with `Valve`.

use std::f64::consts::PI;

use valve_sim::model::analysis::{self, PAPER_INLET, PAPER_OUTLET};
use valve_sim::model::linear::{
    self, linearise, Complex, OperatingPoint, OUT_MASS_FLOW, OUT_POSITION, TABLE1_SETPOINT,
};
use valve_sim::model::{FrictionModel, SpoolDrive, Valve, ValveParams, DEFAULT_PRESET};

fn point(p: &ValveParams, setpoint_v: f64) -> OperatingPoint {
    OperatingPoint {
        setpoint_v,
        pressure_a_pa: p.exhaust_pressure,
        pressure_b_pa: p.exhaust_pressure,
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Sample rate of the time-domain runs, Hz: whole samples per period at 10, 50 and 150 Hz.
const SINE_RATE_HZ: f64 = 24_000.0;

/// Gain and phase of x and of the mass flow into A for `u0 + amp sin(2 pi f t)`, simulated with
/// `Valve`: the fundamental over whole periods after settling, divided by the setpoint's.
/// The command of tick k is the sine at the middle of its hold interval, so the zero-order
/// hold adds no delay; its fundamental is `sinc(w T / 2)` of the sine, divided out.
fn simulated_response(p: &ValveParams, u0: f64, amp: f64, f: f64) -> [(f64, f64); 2] {
    let mut valve = Valve::new(p.clone()).expect("valid");
    let dt = 1.0 / p.rate_hz;
    valve.command(u0);
    let settle = (0.3 * p.rate_hz) as usize;
    for _ in 0..settle {
        valve.step();
    }
    let x0 = valve.output().spool_position;
    let g0 = valve.output().mass_flow;
    let per_period = (p.rate_hz / f).round() as usize;
    // the sine's start transient dies out over the first 0.1 s (> 40 spool time constants)
    let skip = per_period * (0.1 * f).ceil() as usize;
    let periods = ((0.2 * f).ceil() as usize).max(2);
    let (mut sx, mut sg) = ([0.0; 2], [0.0; 2]);
    for k in 0..skip + per_period * periods {
        let t_mid = (k as f64 + 0.5) * dt;
        valve.command(u0 + amp * (2.0 * PI * f * t_mid).sin());
        let o = valve.step();
        if k < skip {
            continue;
        }
        let t = (k + 1) as f64 * dt;
        let (s, c) = (2.0 * PI * f * t).sin_cos();
        sx[0] += (o.spool_position - x0) * s;
        sx[1] += (o.spool_position - x0) * c;
        sg[0] += (o.mass_flow - g0) * s;
        sg[1] += (o.mass_flow - g0) * c;
    }
    let half = PI * f * dt;
    let zoh = half.sin() / half;
    let n = (per_period * periods) as f64;
    [sx, sg].map(|[s, c]| {
        let gain = 2.0 / n * s.hypot(c) / (amp * zoh);
        (gain, c.atan2(s))
    })
}

/// The default preset (dry friction off, as the linearisation has it) with a 1 m^3 chamber A,
/// so that chamber A stays at its operating pressure (exhaust, choked supply flow) while the
/// sine runs, at [`SINE_RATE_HZ`] with one RK4 step per tick.
fn sine_params() -> ValveParams {
    let mut p = ValveParams::preset(DEFAULT_PRESET).expect("preset");
    p.friction_model = FrictionModel::None;
    p.volume_a = 1.0;
    p.rate_hz = SINE_RATE_HZ;
    p.substeps = 1;
    p
}

/// G(jw) of the linearisation at 7 V against a 0.02 V sine simulated in the time domain, at
/// 10, 50 and 150 Hz: gain within 0.1 %, phase within 0.02 deg, for the spool position and the
/// mass flow into A. (Measured here: x within 2e-6 and 0.001 deg, the mass flow within 2e-4 and
/// 0.002 deg, the flow's curvature in x at 0.4 % of the stroke; a wrong B, a missing solenoid
/// lag or a Jacobian off by a percent fails.)
#[test]
fn frequency_response_matches_a_small_sine_in_the_time_domain() {
    let p = sine_params();
    let (u0, amp) = (7.0, 0.02);
    let l = linearise(&p, point(&p, u0)).expect("linearises");
    for f in [10.0, 50.0, 150.0] {
        let g = l.frequency_response(f).expect("not a pole");
        let sim = simulated_response(&p, u0, amp, f);
        for (out, name) in [(OUT_POSITION, "x"), (OUT_MASS_FLOW, "mass flow")] {
            let (gain, phase) = sim[out];
            let (lin_gain, lin_phase) = (g[out].norm(), g[out].arg());
            let dphi = (phase - lin_phase + PI).rem_euclid(2.0 * PI) - PI;
            assert!(
                rel(gain, lin_gain) < 1e-3,
                "{f} Hz {name}: gain {gain} vs {lin_gain}"
            );
            assert!(
                dphi.abs().to_degrees() < 0.02,
                "{f} Hz {name}: phase {phase} vs {lin_phase} rad"
            );
        }
    }
}

/// Without gas-dynamic forces the spool is `m x'' + f x' + k x = F_c`: its poles are
/// `omega_n = sqrt(k / m)`, `zeta = f / (2 sqrt(m k))`; the solenoid's pole is -1 / T_em.
/// Paper preset (zeta 0.25, lag-free solenoid: inert) and the default preset (T_em 0.2 ms) in
/// open loop (`spool_drive = open_loop`; its position loop adds an integral pole, see
/// [`position_loop_response_is_the_pi_loop_with_lag`]).
#[test]
fn spool_mode_is_sqrt_k_over_m_with_the_stated_damping() {
    for name in ["paper", DEFAULT_PRESET] {
        let mut p = ValveParams::preset(name).expect("preset");
        p.gas_dynamic_forces = false;
        p.spool_drive = SpoolDrive::OpenLoop;
        let (m, k, f) = (p.spool_mass, p.spring_stiffness, p.viscous_friction);
        let modes = linearise(&p, point(&p, 7.0)).expect("linearises").modes();
        let omega = 2.0 * PI * modes.spool.natural_frequency_hz;
        assert!(rel(omega, (k / m).sqrt()) < 1e-7, "{name}: omega_n {omega}");
        let zeta = f / (2.0 * (m * k).sqrt());
        assert!(
            rel(modes.spool.damping_ratio, zeta) < 1e-7,
            "{name}: zeta {} vs {zeta}",
            modes.spool.damping_ratio
        );
        match modes.solenoid {
            None => assert_eq!(
                p.t_em, 0.0,
                "{name}: the solenoid is inert only without lag"
            ),
            Some(s) => assert!(
                rel(s.re, -1.0 / p.t_em) < 1e-7 && s.im == 0.0,
                "{name}: {s}"
            ),
        }
        assert!(
            modes.chambers[1].is_none(),
            "{name}: chamber B is inert with one chamber"
        );
    }
}

/// Table 1's T_m and xi (with and without gas-dynamic forces) follow from the spool mode of
/// the `paper` preset's linearisation: T_m = 1 / omega_n, xi = 2 zeta, within 1e-7 (the
/// central differences' error; a gas-dynamic stiffness or damping off by 1 % moves T_m,gd by
/// 8e-6 and xi_gd by 3e-5).
#[test]
fn table1_follows_from_the_poles_of_the_paper_preset() {
    let p = ValveParams::preset("paper").expect("preset");
    let t = analysis::table1(&p, PAPER_INLET, PAPER_OUTLET);
    let l = linear::table1_from_poles(&p).expect("linearises");
    for (what, lin, table) in [
        ("T_m", l.t_m_s, t.t_m_s),
        ("xi", l.xi, t.xi),
        ("T_m,gd", l.t_m_gd_s, t.t_m_gd_s),
        ("xi,gd", l.xi_gd, t.xi_gd),
    ] {
        assert!(
            rel(lin, table) < 1e-7,
            "{what}: poles {lin} vs Table 1 {table}"
        );
    }
    assert_eq!(TABLE1_SETPOINT, 7.5);
}

/// An operating point outside the setpoint range or the pressures, or on an end stop, is refused
/// with the field, value and allowed range.
#[test]
fn operating_points_outside_the_range_are_refused() {
    let p = ValveParams::preset(DEFAULT_PRESET).expect("preset");
    let e = linearise(&p, point(&p, 10.5))
        .expect_err("setpoint")
        .to_string();
    assert!(
        e.contains("`setpoint` = 10.5") && e.contains("[0, 10] V"),
        "{e}"
    );
    let mut op = point(&p, 7.0);
    op.pressure_a_pa = 2.0 * p.supply_pressure;
    let e = linearise(&p, op).expect_err("pressure").to_string();
    assert!(
        e.contains("`pressure_a`") && e.contains("exhaust..supply"),
        "{e}"
    );
    let mut strong = p.clone();
    strong.k_em *= 2.0; // demand at 10 V twice the spring force at x_max
    let e = linearise(&strong, point(&p, 10.0))
        .expect_err("end stop")
        .to_string();
    assert!(e.contains("end stop"), "{e}");
}

/// Without gas-dynamic forces, setpoint -> x is `k_em / ((1 + j w T_em)(k - m w^2 + j w f))`:
/// G(jw) of the linearisation equals it within 1e-6 at 10, 100 and 1000 Hz, and the
/// small-signal -3 dB frequency is where its magnitude is 1/sqrt(2) of the 2 Hz value.
#[test]
fn position_response_is_the_known_second_order_with_lag() {
    let mut p = ValveParams::preset(DEFAULT_PRESET).expect("preset");
    p.gas_dynamic_forces = false;
    p.spool_drive = SpoolDrive::OpenLoop;
    let (m, k, f, t) = (p.spool_mass, p.spring_stiffness, p.viscous_friction, p.t_em);
    let exact = |hz: f64| {
        let w = 2.0 * PI * hz;
        let lag = Complex::new(1.0, w * t);
        let spool = Complex::new(k - m * w * w, w * f);
        Complex::new(p.k_em, 0.0) / (lag * spool)
    };
    let l = linearise(&p, point(&p, 7.0)).expect("linearises");
    for hz in [10.0, 100.0, 1000.0] {
        let g = l.frequency_response(hz).expect("not a pole")[OUT_POSITION];
        let e = exact(hz);
        assert!((g - e).norm() < 1e-6 * e.norm(), "{hz} Hz: {g} vs {e}");
    }
    let f3 = l.minus_3db_hz(OUT_POSITION).expect("falls off");
    let ratio = exact(f3).norm() / exact(linear::REFERENCE_HZ).norm();
    assert!(
        (ratio - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-5,
        "{f3} Hz: {ratio}"
    );
}

/// The default preset's position loop without gas-dynamic forces: `m x'' = D` with
/// `D = e + z / T_i - f x'`, `z' = e`, `e = F_c - k x` (away from the force limit), so setpoint -> x is
/// `k_em (1 + s T_i) / ((1 + s T_em)(m T_i s^3 + f T_i s^2 + k T_i s + k))`: G(jw) of the
/// linearisation equals it within 1e-6 at 1, 10, 100 and 1000 Hz (the integral pole enters).
#[test]
fn position_loop_response_is_the_pi_loop_with_lag() {
    let mut p = ValveParams::preset(DEFAULT_PRESET).expect("preset");
    assert_eq!(p.spool_drive, SpoolDrive::PositionLoop);
    p.gas_dynamic_forces = false;
    let (m, k, f, t, ti) = (
        p.spool_mass,
        p.spring_stiffness,
        p.viscous_friction,
        p.t_em,
        p.loop_integral_time,
    );
    let l = linearise(&p, point(&p, 7.0)).expect("linearises");
    for hz in [1.0, 10.0, 100.0, 1000.0] {
        let s = Complex::new(0.0, 2.0 * PI * hz);
        let loop_tf = (s * ti + 1.0) / (s * s * s * (m * ti) + s * s * (f * ti) + s * (k * ti) + k);
        let e = loop_tf * p.k_em / (s * t + 1.0);
        let g = l.frequency_response(hz).expect("not a pole")[OUT_POSITION];
        assert!((g - e).norm() < 1e-6 * e.norm(), "{hz} Hz: {g} vs {e}");
    }
}
