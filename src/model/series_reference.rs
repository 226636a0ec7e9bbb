//! Test only: the series solve as it was up to model version 1 (bracketed Illinois regula
//! falsi, the reference the Newton solve of [`super::orifice`] is checked against), and that
//! check: over a grid of openings, pressures and both flow directions through the two
//! throttles, for every preset, the two solves agree on p1 within
//! [`P1_AGREEMENT`] (relative) and on the mass flow within [`FLOW_AGREEMENT`].

use super::gas::{CRITICAL_FLOW_CONSTANT, R_AIR};
use super::orifice::{series_p1_tolerance, Orifice, SeriesSolution, SERIES_RESIDUAL_TOLERANCE};
use super::params::{FlowModel, ValveParams};
use super::presets::PRESETS;

/// Agreement of p1 between the two solves, relative to the upstream pressure pu: version 1
/// stopped on a bracket of 1e-10 pu, so where p1 is a small fraction of pu (round-hole ports
/// nearly closed behind a wide throttle 2: p1 = 0.05 pu) its p1 is good to ~2e-9 of p1 only.
const P1_AGREEMENT: f64 = 1e-9;
/// Agreement of the mass flow, relative to the flow, where the version-1 solve converged.
const FLOW_AGREEMENT: f64 = 1e-8;
/// A solve has converged when its relative residual |G2 - G1| / G1 is below this. Version 1
/// stopped on a bracket of 1e-10 pu, which leaves residuals up to 40 % where one throttle
/// drops less than a pascal (pressure ratio 0.999999): the flows are compared only where it
/// converged; the new solve is checked against its own tolerance everywhere.
const CONVERGED: f64 = 1e-9;

/// Most evaluations the reference makes.
const MAX_EVALUATIONS: u32 = 200;

/// An interval with the residual at both ends (`f_lo < 0 <= f_hi`).
struct Bracket {
    lo: f64,
    hi: f64,
    f_lo: f64,
    f_hi: f64,
}

/// The version-1 bracket: `[lo, hi]` narrowed to `guess ± d`, and the evaluations counted.
fn around(lo: f64, hi: f64, guess: f64, d: f64, f: impl Fn(f64) -> f64) -> (Bracket, u32) {
    let mut b = Bracket {
        lo,
        hi,
        f_lo: f64::NAN,
        f_hi: f64::NAN,
    };
    let mut evaluations = 0;
    if guess.is_finite() {
        for p in [guess - d, guess + d] {
            if p > b.lo && p < b.hi {
                evaluations += 1;
                let v = f(p);
                if v < 0.0 {
                    (b.lo, b.f_lo) = (p, v);
                } else {
                    (b.hi, b.f_hi) = (p, v);
                }
            }
        }
    }
    if b.f_lo.is_nan() {
        b.f_lo = f(b.lo);
    }
    if b.f_hi.is_nan() {
        b.f_hi = f(b.hi);
    }
    (b, evaluations)
}

/// The version-1 Illinois iteration; returns the last point evaluated and the count.
fn illinois(b: Bracket, x0: f64, mut n: u32, x_tol: f64, f: impl Fn(f64) -> (f64, bool)) -> f64 {
    let Bracket {
        mut lo,
        mut hi,
        mut f_lo,
        mut f_hi,
    } = b;
    let mut best = if x0 > lo && x0 < hi {
        x0
    } else {
        0.5 * (lo + hi)
    };
    let mut side = 0i8;
    while n < MAX_EVALUATIONS && hi - lo > x_tol {
        n += 1;
        let mut p = if f_hi != f_lo {
            (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        } else {
            0.5 * (lo + hi)
        };
        if !(p > lo && p < hi) {
            p = 0.5 * (lo + hi);
        }
        let (v, done) = f(p);
        best = p;
        if done {
            break;
        }
        if v < 0.0 {
            (lo, f_lo) = (p, v);
            if side == -1 {
                f_hi *= 0.5;
            }
            side = -1;
        } else {
            (hi, f_hi) = (p, v);
            if side == 1 {
                f_lo *= 0.5;
            }
            side = 1;
        }
    }
    best
}

/// The version-1 series solve (`Orifice::series_solve` up to model version 1).
fn reference_solve(o: &Orifice, k1: f64, k2: f64, pu: f64, pd: f64, t: f64) -> SeriesSolution {
    let channel_outlet = |p1: f64, g: f64| {
        if p1 <= 0.0 {
            return 0.0;
        }
        p1 - o.channel_loss * g * g * R_AIR * t / (2.0 * p1 * o.channel_area * o.channel_area)
    };
    let residual = |p1: f64| {
        let g1 = o.throttle(k1, pu, p1).0;
        let p2 = channel_outlet(p1, g1);
        (o.throttle(k2, p2, pd).0 - g1, g1, p2)
    };
    if k1 <= 0.0 || pu <= pd {
        return SeriesSolution::no_flow(pu);
    }
    let guess = o.series_guess(k1, k2, pu, pd, o.channel_coefficient(t)).0;
    let (bracket, n) = around(pd, pu, guess, 1e-7 * (pu - pd), |p| residual(p).0);
    let p1 = illinois(bracket, guess, n, 1e-10 * pu, |p| {
        let (f, g1, _) = residual(p);
        (f, f.abs() <= 1e-12 * g1.abs())
    });
    let (_, g1, p2) = residual(p1);
    SeriesSolution {
        mass_flow: g1.max(0.0),
        p1,
        p2,
        iterations: 0,
    }
}

#[test]
fn the_newton_solve_agrees_with_the_version_1_solve() {
    const T: f64 = 293.15;
    let ratios = [
        0.0, 0.05, 0.2, 0.4, 0.5, 0.52, 0.6, 0.75, 0.9, 0.97, 0.99, 0.995, 0.998, 0.9985, 0.999,
        0.9992, 0.9995, 0.9999, 0.999_99, 0.999_999,
    ];
    let fractions = [1e-4, 1e-3, 0.01, 0.03, 0.1, 0.3, 0.6, 0.9, 1.0];
    let (mut worst_p1, mut worst_g, mut cases) = (0.0f64, 0.0f64, 0);
    let mut evaluations = 0u32;
    for name in PRESETS {
        let p = ValveParams::preset(name).expect("preset");
        let o = Orifice::new(&p, FlowModel::Series);
        let c = CRITICAL_FLOW_CONSTANT * p.port_width / T.sqrt();
        for frac in fractions {
            let x = frac * p.x_max;
            let (k_meter, k_full) = (c * o.mu1(x) * x, c * p.mu2 * p.x_max);
            for (k1, k2) in [(k_meter, k_full), (k_full, k_meter)] {
                for pu in [1.5e5f64, 4.0e5, 7.01325e5] {
                    for r in ratios {
                        let pd = (r * pu).max(1.0);
                        let new = o.series_solve(k1, k2, pu, pd, T);
                        let old = reference_solve(&o, k1, k2, pu, pd, T);
                        let dp1 = (new.p1 - old.p1).abs() / pu;
                        let dg = (new.mass_flow - old.mass_flow).abs() / old.mass_flow;
                        let res_new = residual(&o, k1, k2, pu, pd, new.p1, T).abs();
                        let res_old = residual(&o, k1, k2, pu, pd, old.p1, T).abs();
                        let case = format!(
                            "{name} x/x_max {frac} k1 {k1:e} k2 {k2:e} pu {pu} r {r}: new {new:?} \
                             old {old:?}, residuals {res_new:e} {res_old:e}"
                        );
                        assert!(dp1 <= P1_AGREEMENT, "p1: {case}");
                        // the stated tolerance, against the root found by bisection to the float
                        let off = (new.p1 - exact_root(&o, k1, k2, pu, pd, T)).abs();
                        assert!(
                            res_new <= 2.0 * SERIES_RESIDUAL_TOLERANCE
                                || off <= 2.0 * series_p1_tolerance(pu, pd),
                            "tolerance: {case}, off the root by {off:e} Pa"
                        );
                        if res_old <= CONVERGED {
                            assert!(dg <= FLOW_AGREEMENT, "flow: {case}");
                            worst_g = worst_g.max(dg);
                        }
                        worst_p1 = worst_p1.max(dp1);
                        evaluations += new.iterations;
                        cases += 1;
                    }
                }
            }
        }
    }
    println!(
        "{cases} cases: max |dp1|/pu {worst_p1:.2e}, max |dG|/G {worst_g:.2e} (where version 1 converged), \
         {:.2} evaluations per solve",
        f64::from(evaluations) / f64::from(cases)
    );
}

/// Relative residual (G2 - G1) / G1 of eq. (6) at p1, evaluated as version 1 did.
fn residual(o: &Orifice, k1: f64, k2: f64, pu: f64, pd: f64, p1: f64, t: f64) -> f64 {
    let g1 = o.throttle(k1, pu, p1).0;
    let p2 =
        p1 - o.channel_loss * g1 * g1 * R_AIR * t / (2.0 * p1 * o.channel_area * o.channel_area);
    (o.throttle(k2, p2, pd).0 - g1) / g1
}

/// The root of the residual by bisection on its sign down to adjacent floats.
fn exact_root(o: &Orifice, k1: f64, k2: f64, pu: f64, pd: f64, t: f64) -> f64 {
    let (mut lo, mut hi) = (pd, pu);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if residual(o, k1, k2, pu, pd, mid, t) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}
