//! Flow models of one metering edge: choked and subsonic flow against the formulas, continuity
//! in the pressure ratio, the series solver against its closed form, zero opening, reverse flow.

use valve_sim::model::gas::{CRITICAL_FLOW_CONSTANT, RHO_ANR, T_ANR};
use valve_sim::model::orifice::{series_p1_closed_form, Orifice, SIMPLE_CRITICAL_RATIO};
use valve_sim::model::{FlowModel, FlowRegime, ValveParams};

const T: f64 = 293.15;
const PU: f64 = 7.0e5;

/// The 1/8-HF preset on the paper's annulus port (area b x, throttle 2 = b x_max, mu1 1 -> 0.6,
/// its former x_max of 1.379 mm): these tests check the flow models' formulas, written for
/// that geometry (the round-hole preset geometry is checked below).
fn orifice(model: FlowModel) -> (ValveParams, Orifice) {
    let mut p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    for a in [
        "port_shape=annulus",
        "x_max=1.379e-3",
        "throttle2_area_ratio=1",
        "mu1_closed=1",
        "mu1_open=0.6",
    ] {
        p.set_assignment(a).unwrap();
    }
    let o = Orifice::new(&p, model);
    (p, o)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn choked_flow_is_independent_of_downstream_pressure_and_equals_critical_flow() {
    let (p, o) = orifice(FlowModel::Simple);
    let x = 0.7e-3;
    let critical = CRITICAL_FLOW_CONSTANT * p.mu * p.port_width * x * PU / T.sqrt();
    for r in [0.0, 0.1, 0.3, 0.45, SIMPLE_CRITICAL_RATIO] {
        let f = o.flow(x, PU, T, r * PU, T);
        assert!(
            rel(f.mass_flow, critical) < 1e-14,
            "simple r={r}: {f:?} vs {critical}"
        );
        assert_eq!(f.regime, FlowRegime::Choked);
    }
    let (p, o) = orifice(FlowModel::Iso6358);
    let critical = p.sonic_conductance * (x / p.x_max) * RHO_ANR * (T_ANR / T).sqrt() * PU;
    for r in [0.0, 0.1, 0.2, p.critical_ratio] {
        let f = o.flow(x, PU, T, r * PU, T);
        assert!(
            rel(f.mass_flow, critical) < 1e-14,
            "iso r={r}: {f:?} vs {critical}"
        );
        assert_eq!(f.regime, FlowRegime::Choked);
    }
}

#[test]
fn series_choked_flow_matches_analytic_critical_flow() {
    // Without channel loss and with throttle 2 choked: k1 pu 2 sqrt(r (1 - r)) = k2 p1 with
    // r = p1 / pu, so p1 = 4 k1^2 pu / (4 k1^2 + k2^2) and G = k2 p1.
    let (mut p, _) = orifice(FlowModel::Series);
    p.channel_loss = 0.0;
    let o = Orifice::new(&p, FlowModel::Series);
    let x = p.x_max;
    let c = CRITICAL_FLOW_CONSTANT * p.port_width / T.sqrt();
    let k1 = c * p.mu1_open * x;
    let k2 = c * p.mu2 * p.x_max;
    let p1 = 4.0 * k1 * k1 * PU / (4.0 * k1 * k1 + k2 * k2);
    assert!(
        p1 / PU > SIMPLE_CRITICAL_RATIO,
        "throttle 1 must be subsonic for this check"
    );
    let g = k2 * p1;
    for pd in [0.0, 0.1 * p1, 0.3 * p1, 0.49 * p1] {
        let f = o.flow(x, PU, T, pd, T);
        assert!(
            rel(f.mass_flow, g) < 1e-9,
            "pd={pd}: {} vs {g}",
            f.mass_flow
        );
        assert_eq!(f.regime, FlowRegime::Choked);
    }
}

#[test]
fn subsonic_flow_matches_the_formulas() {
    let x = 0.5e-3;
    let (p, o) = orifice(FlowModel::Simple);
    for r in [0.55f64, 0.7, 0.9, 0.99] {
        let g = CRITICAL_FLOW_CONSTANT * p.mu * p.port_width * x * PU / T.sqrt()
            * 2.0
            * (r * (1.0 - r)).sqrt();
        let f = o.flow(x, PU, T, r * PU, T);
        assert!(rel(f.mass_flow, g) < 1e-12, "simple r={r}");
        assert_eq!(f.regime, FlowRegime::Subsonic);
    }
    let (p, o) = orifice(FlowModel::Iso6358);
    for r in [0.3f64, 0.6, 0.95] {
        let y = (r - p.critical_ratio) / (1.0 - p.critical_ratio);
        let g = p.sonic_conductance
            * (x / p.x_max)
            * RHO_ANR
            * (T_ANR / T).sqrt()
            * PU
            * (1.0 - y * y).powf(p.iso_exponent);
        let f = o.flow(x, PU, T, r * PU, T);
        assert!(rel(f.mass_flow, g) < 1e-12, "iso r={r}");
        assert_eq!(f.regime, FlowRegime::Subsonic);
    }
}

#[test]
fn laminar_region_is_linear_and_vanishes_at_equal_pressure() {
    for m in FlowModel::ALL {
        let (p, o) = orifice(m);
        let r_l = p.laminar_ratio;
        let g = |r: f64| o.flow(p.x_max, PU, T, r * PU, T).mass_flow;
        assert_eq!(g(1.0), 0.0, "{m:?}");
        let (a, b) = (r_l + 0.25 * (1.0 - r_l), r_l + 0.5 * (1.0 - r_l));
        // linear in (1 - r): g(a) / g(b) = (1 - a) / (1 - b); in the series model the channel
        // loss (quadratic in G) adds a small nonlinearity
        let tol = if m == FlowModel::Series { 2e-2 } else { 1e-9 };
        let ratio = g(a) / g(b);
        assert!(rel(ratio, (1.0 - a) / (1.0 - b)) < tol, "{m:?}: {ratio}");
        assert_eq!(
            o.flow(p.x_max, PU, T, a * PU, T).regime,
            FlowRegime::Laminar
        );
    }
}

#[test]
fn every_model_is_continuous_in_the_pressure_ratio() {
    for m in FlowModel::ALL {
        let (p, o) = orifice(m);
        let g = |r: f64| o.flow(p.x_max, PU, T, r * PU, T).mass_flow;
        let gmax = g(0.0);
        let n = 200_000;
        let mut worst: f64 = 0.0;
        for i in 0..n {
            let (r0, r1) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
            worst = worst.max((g(r1) - g(r0)).abs() / gmax);
        }
        // the steepest legitimate change per step is the laminar slope times the step
        let laminar_slope = 2.0 * (1.0 / (1.0 - p.laminar_ratio)).sqrt();
        assert!(
            worst < 1.5 * laminar_slope / n as f64,
            "{m:?}: jump {worst}"
        );
        // and exactly at the switch points
        for r in [SIMPLE_CRITICAL_RATIO, p.critical_ratio, p.laminar_ratio] {
            let jump = (g(r + 1e-12) - g(r - 1e-12)).abs() / gmax;
            assert!(jump < 1e-8, "{m:?} at r={r}: {jump}");
        }
    }
}

#[test]
fn series_solver_agrees_with_the_closed_form_where_it_holds() {
    let (p, o) = orifice(FlowModel::Series);
    let c = CRITICAL_FLOW_CONSTANT * p.port_width / T.sqrt();
    let mut checked = 0;
    for frac in [0.2, 0.5, 0.8, 1.0] {
        for r in [0.75, 0.85, 0.95] {
            let x = frac * p.x_max;
            let k1 = c * o.mu1(x) * x;
            let k2 = c * p.mu2 * p.x_max;
            let pd = r * PU;
            let s = o.series_solve(k1, k2, PU, pd, T);
            let p2_ok = s.p2 > 0.0 && pd / s.p2 < p.laminar_ratio;
            if s.p1 / PU < p.laminar_ratio && p2_ok {
                let eps = 2.0 * p.channel_loss * k1 * k1 * valve_sim::model::gas::R_AIR * T
                    / (p.channel_area * p.channel_area);
                let closed = series_p1_closed_form(k1, k2, eps, PU, pd);
                assert!(
                    rel(s.p1, closed) < 1e-8,
                    "x={x} r={r}: {} vs {closed}",
                    s.p1
                );
                assert!(
                    s.iterations <= 4,
                    "closed-form start: {} evaluations",
                    s.iterations
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 8, "closed form checked only {checked} times");
}

#[test]
fn zero_opening_gives_zero_flow_and_reverse_flow_is_negative() {
    for m in FlowModel::ALL {
        let (p, o) = orifice(m);
        let z = o.flow(0.0, PU, T, 1e5, T);
        assert_eq!(z.mass_flow, 0.0);
        assert_eq!(z.regime, FlowRegime::Closed);
        let fwd = o.flow(0.5 * p.x_max, PU, T, 4e5, T).mass_flow;
        let rev = o.flow(0.5 * p.x_max, 4e5, T, PU, T).mass_flow;
        assert!(fwd > 0.0 && rev < 0.0, "{m:?}");
        if m != FlowModel::Series {
            assert_eq!(fwd, -rev, "{m:?}: single throttle is symmetric");
        } else {
            // reversed, the fully open throttle comes first: same order of magnitude
            assert!(rel(-rev, fwd) < 0.5, "{fwd} {rev}");
        }
    }
}

#[test]
fn round_holes_uncover_circular_segments() {
    use std::f64::consts::PI;
    use valve_sim::model::orifice::round_holes_area;
    let (n, d) = (8.0, 2.0e-3);
    let full = n * PI * d * d / 4.0;
    assert_eq!(round_holes_area(0.0, n, d), 0.0);
    assert_eq!(round_holes_area(-1e-3, n, d), 0.0);
    // half uncovered: half a circle per hole; fully uncovered (and beyond): the full circle
    assert!(rel(round_holes_area(0.5 * d, n, d), 0.5 * full) < 1e-15);
    assert!(rel(round_holes_area(d, n, d), full) < 1e-15);
    assert!(rel(round_holes_area(2.0 * d, n, d), full) < 1e-15);
    // a thin segment: area ~ (4/3) sqrt(d) s^1.5 per hole (the soft start of the curve)
    let s = 1e-4 * d;
    let thin = n * 4.0 / 3.0 * d.sqrt() * s.powf(1.5);
    assert!(rel(round_holes_area(s, n, d), thin) < 1e-3);
    // symmetric about half: A(s) + A(d - s) = full
    for t in [0.1, 0.25, 0.4] {
        let sum = round_holes_area(t * d, n, d) + round_holes_area((1.0 - t) * d, n, d);
        assert!(rel(sum, full) < 1e-12, "t={t}");
    }
}

#[test]
fn round_hole_ports_scale_the_models_by_the_uncovered_area() {
    let p = ValveParams::preset("mpye_5_1_4").unwrap();
    assert_eq!(p.get("port_shape").unwrap().to_string(), "round_holes");
    let o = Orifice::new(&p, FlowModel::Iso6358);
    let port = o.port;
    // fully open (the holes end at overlap + d < x_max): the sonic conductance itself
    let x_full = port.uncovered(p.hole_diameter);
    // the holes are fully uncovered at the end stop (overlap + d = x_max)
    assert!(rel(p.overlap + p.hole_diameter, p.x_max) < 1e-12);
    assert!(rel(port.uncovered(p.x_max - p.overlap), x_full) < 1e-9);
    assert!(rel(x_full, port.full_opening) < 1e-15);
    let g = o.flow(x_full, PU, T, 0.1 * PU, T).mass_flow;
    let choked = p.sonic_conductance * RHO_ANR * (T_ANR / T).sqrt() * PU;
    assert!(rel(g, choked) < 1e-14, "{g} vs {choked}");
    // half uncovered: half the flow
    let half = o.flow(port.uncovered(0.5 * p.hole_diameter), PU, T, 0.1 * PU, T);
    assert!(rel(half.mass_flow, 0.5 * choked) < 1e-12);
}
