//! A bracketed scalar root finder: Newton's method safeguarded by a bracket.
//!
//! For a non-decreasing function that is <= 0 at the lower and >= 0 at the upper end of a
//! bracket (the series flow model's residual, see [`super::orifice`]), with its derivative.
//! Every evaluation narrows the bracket by the sign of the value; the next point is the Newton
//! step from it when that lands strictly inside the bracket (and the slope is positive), the
//! bracket's midpoint otherwise. So it always converges (at worst by bisection), and from a good
//! start quadratically. The function's values at the ends are never needed: the bracket holds by
//! construction. Allocation-free and deterministic: the same function gives the same iterates,
//! bit for bit.

/// Most function evaluations [`newton`] makes.
pub const MAX_EVALUATIONS: u32 = 200;

/// One evaluation of the function for [`newton`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eval {
    /// The function's value.
    pub value: f64,
    /// Its derivative.
    pub slope: f64,
    /// Whether the value is small enough to stop here.
    pub done: bool,
}

/// The result of [`newton`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Root {
    /// The last point evaluated.
    pub x: f64,
    /// The Newton step from `x` that was due when it stopped because the step fell below the
    /// tolerance (0 when it stopped otherwise): the root is at `x + step` to second order, and
    /// a caller can carry quantities evaluated at `x` there to first order with their
    /// derivatives, at no further evaluation.
    pub step: f64,
    /// Evaluations made.
    pub evaluations: u32,
}

/// Newton's method on `[lo, hi]` (`f(lo) <= 0 <= f(hi)`, f non-decreasing) from `x0` (the
/// midpoint if `x0` is not inside). Stops at the evaluation `f` says is done, where the next
/// Newton step would be shorter than `x_tol`, when the bracket is narrower than `x_tol`, or
/// after [`MAX_EVALUATIONS`]. The last point evaluated is the answer, so the caller can keep
/// what it computed there.
pub fn newton(lo: f64, hi: f64, x0: f64, x_tol: f64, mut f: impl FnMut(f64) -> Eval) -> Root {
    let (mut lo, mut hi) = (lo, hi);
    let mut x = if x0 > lo && x0 < hi {
        x0
    } else {
        0.5 * (lo + hi)
    };
    let mut n = 0;
    loop {
        n += 1;
        let e = f(x);
        if e.done || n >= MAX_EVALUATIONS {
            break;
        }
        if e.value < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        if hi - lo <= x_tol {
            break;
        }
        let step = e.value / e.slope;
        if e.slope > 0.0 && step.abs() <= x_tol {
            return Root {
                x,
                step: -step,
                evaluations: n,
            };
        }
        x = if e.slope > 0.0 && x - step > lo && x - step < hi {
            x - step
        } else {
            0.5 * (lo + hi)
        };
    }
    Root {
        x,
        step: 0.0,
        evaluations: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(x: f64) -> Eval {
        Eval {
            value: x * x * x - 2.0,
            slope: 3.0 * x * x,
            done: false,
        }
    }

    #[test]
    fn finds_the_cube_root_of_two_quadratically() {
        let r = newton(0.0, 2.0, 1.2, 1e-14, cube);
        assert!((r.x - 2f64.cbrt()).abs() < 1e-14, "{r:?}");
        assert!(r.evaluations <= 7, "{r:?}");
    }

    #[test]
    fn a_start_outside_the_bracket_or_a_flat_function_falls_back_to_bisection() {
        // from x0 = 7 (outside) the start is the midpoint 0.5; slope 0 forces bisection
        let f = |x: f64| Eval {
            value: if x < 0.25 { -1.0 } else { 1.0 },
            slope: 0.0,
            done: false,
        };
        let r = newton(0.0, 1.0, 7.0, 1e-12, f);
        assert!((r.x - 0.25).abs() < 1e-12, "{r:?}");
        assert!(r.evaluations >= 38 && r.evaluations <= 42, "{r:?}");
        // a Newton step leaving the bracket is replaced by the midpoint: x^3 - 2 from 0.01
        // steps far beyond 2 first
        let r = newton(0.0, 2.0, 0.01, 1e-14, cube);
        assert!((r.x - 2f64.cbrt()).abs() < 1e-14, "{r:?}");
    }

    #[test]
    fn stops_where_the_function_says_it_is_done() {
        let f = |x: f64| Eval {
            value: x - 0.3,
            slope: 1.0,
            done: true,
        };
        assert_eq!(
            newton(0.0, 1.0, 0.9, 1e-12, f),
            Root {
                x: 0.9,
                step: 0.0,
                evaluations: 1
            }
        );
    }
}
