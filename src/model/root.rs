//! A bracketed scalar root finder: the Illinois variant of regula falsi.
//!
//! For a function that is negative at the lower and non-negative at the upper end of a bracket
//! (the series flow model's residual, see [`super::orifice`]). Regula falsi keeps the root
//! bracketed, so it always converges; the Illinois modification (halving the stored value of
//! the end that stayed twice in a row) keeps it from converging one-sidedly. Allocation-free and
//! deterministic: the same function gives the same iterates, bit for bit.

/// Most function evaluations [`illinois`] makes (counting the ones that built the bracket).
pub const MAX_EVALUATIONS: u32 = 200;

/// An interval `[lo, hi]` with the function's values at both ends (`f_lo < 0 <= f_hi`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bracket {
    pub lo: f64,
    pub hi: f64,
    pub f_lo: f64,
    pub f_hi: f64,
}

impl Bracket {
    /// The bracket `[lo, hi]` narrowed to `guess ± d` where those points lie inside it, and the
    /// number of evaluations that took (0 to 2; the ends that were not replaced are evaluated
    /// too, but not counted).
    pub fn around(
        lo: f64,
        hi: f64,
        guess: f64,
        d: f64,
        mut f: impl FnMut(f64) -> f64,
    ) -> (Self, u32) {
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
}

/// The result of [`illinois`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Root {
    /// The last point evaluated (`x0`, or the bracket's midpoint, if none was).
    pub x: f64,
    /// Evaluations made, including the `evaluations` passed in.
    pub evaluations: u32,
}

/// Illinois regula falsi on `b`, starting the count at `evaluations`. `f` returns the residual
/// and whether it is small enough to stop. Stops when `f` says so, when the bracket is narrower
/// than `x_tol`, or after [`MAX_EVALUATIONS`].
pub fn illinois(
    b: Bracket,
    x0: f64,
    evaluations: u32,
    x_tol: f64,
    mut f: impl FnMut(f64) -> (f64, bool),
) -> Root {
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
    let mut n = evaluations;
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
    Root {
        x: best,
        evaluations: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_cube_root_of_two_inside_the_bracket() {
        let f = |x: f64| x * x * x - 2.0;
        let (b, n) = Bracket::around(0.0, 2.0, 1.2, 1e-3, f);
        assert_eq!(n, 2);
        assert!(b.f_lo < 0.0 && b.f_hi >= 0.0);
        let r = illinois(b, 1.2, n, 1e-14, |x| (f(x), f(x).abs() < 1e-15));
        assert!((r.x - 2f64.cbrt()).abs() < 1e-12, "{r:?}");
        assert!(r.evaluations < 40, "{r:?}");
    }

    #[test]
    fn a_guess_outside_the_bracket_falls_back_to_its_ends() {
        let (b, n) = Bracket::around(0.0, 1.0, f64::NAN, 0.1, |x| x - 0.25);
        assert_eq!((n, b.f_lo, b.f_hi), (0, -0.25, 0.75));
        let r = illinois(b, 7.0, n, 1e-12, |x| (x - 0.25, false));
        assert!((r.x - 0.25).abs() < 1e-12, "{r:?}");
    }
}
