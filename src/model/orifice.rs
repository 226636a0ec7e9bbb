//! Flow through one metering edge of the spool: the three flow models, overlap and leakage.
//!
//! Units: mass flow kg/s, pressure Pa absolute, temperature K, lengths m.
//! Every function here is signed: flow from side `a` to side `b` is positive, reverse flow
//! (p_b > p_a) is negative and computed with the roles of the two sides exchanged.
//!
//! # Opening, overlap, leakage
//! The edge's geometric opening is `s = ±x - overlap` (the sign chosen per edge so that the
//! edge opens when the spool moves its way). Mid-position leakage flows through the radial
//! clearance of the sealing land; we model it as an equivalent opening in parallel with the
//! edge (departure: the paper has no leakage):
//!
//! ```text
//! x_eff = s + x_leak                          s > 0 (edge open)
//! x_eff = x_leak * l_seal / (l_seal - s)      s <= 0 (edge covered by |s| of land)
//! ```
//!
//! continuous at s = 0; the leakage falls off like the inverse of the sealing length, as the
//! conductance of a clearance does. `x_eff` replaces `x_v` in eqs. (5)-(7).
//!
//! # Port geometry: the uncovered area ([`Port`], parameter `port_shape`)
//! Every model works with an *equivalent opening* `x = A / b` (m), so that `b x` is the
//! uncovered area A whatever the port's shape; the formulas below are the paper's with x_v
//! replaced by it, and the leakage above is added to it.
//!
//! * `annulus` (the paper, and the `paper` preset): a full annulus of width b, `A = b s`:
//!   the area grows linearly from the edge on.
//! * `round_holes`: `n` drilled circular holes of diameter d in the sleeve (`port_holes`,
//!   `hole_diameter`); the edge past the holes' near rim by s uncovers a circular segment
//!   of each ([`round_holes_area`]):
//!
//!   ```text
//!   A(s) = n (d^2 / 4) [acos(1 - 2t) - 2 (1 - 2t) sqrt(t (1 - t))],   t = clamp(s / d, 0, 1)
//!   ```
//!
//!   soft at first (A ~ (4/3) n sqrt(d) s^1.5 for a thin segment), nearly linear around
//!   t = 1/2, saturating at the full area `A_full = n pi d^2 / 4` when s = d.
//!
//! The fully open port is `A_full / b` for round holes and x_max for the annulus (the
//! paper's full opening): it is the reference of the ISO 6358 scaling (the sonic conductance
//! is that of the fully open valve, scaled by A(x) / A_full, b_c held constant), of mu1's
//! variation and of throttle 2 (`throttle2_area_ratio` times it).
//!
//! **What the catalogue implies about the port geometry.** Festo's normalised flow against
//! the setpoint (6 -> 5 bar; [`super::presets::FESTO_FLOW_CHARACTERISTIC`]) is 1 % at 5.36 V
//! (7.2 % of the stroke), 10.8 % at 6.2 V, 40 % at 7.12 V, 67 % at 8.16 V and reaches 100 %
//! just before 10 V: a dead band, a start growing faster than linear (like s^1.5), a linear
//! middle and a saturation near full stroke. An annulus with a small overlap gives a curve
//! that is linear from the dead band on and, behind a throttle 2 sized to the open edge,
//! concave (the two equal orifices in series saturate: 37 % at 6.2 V). The S-shape is that of
//! circular holes uncovered by the spool edge: with the overlap `o` and the hole diameter `d`
//! as fractions of x_max, the catalogue points pin o ~ 0.10 (the edge reaches the holes at
//! 10 % of the stroke; below it only the clearance leaks, which supplies the ~1 % at 5.36 V)
//! and d ~ 0.90 (the holes are fully uncovered at the end stop: the flow saturates just
//! before 10 V), with o + d ~ 1. The throttle behind the holes (the sleeve's channel exit)
//! must be clearly larger than the holes (here 1.5 x their area) or it flattens the upper
//! half of the curve; mu of the holes is then constant (0.7), not falling with the opening.
//! The absolute size then follows from the nominal flow: `n mu pi d^2 / 4` is the valve's
//! effective area (about 26 mm^2 for the 1/4 valve), e.g. 8 holes of 2.6 mm with a stroke of
//! 2.9 mm. The presets' values and the resulting fit are in [`super::presets`].
//!
//! # `simple`: eqs. (3)-(5)
//! `G = C * mu * b * x_eff * p_a / sqrt(theta_a) * f(p_b / p_a)` with the paper's elliptic flow
//! function `f(r) = 2 sqrt(r (1 - r))`, `f = 1` when choked.
//! **The step of f at r = 0.528.** Eq. (4) switches at the isentropic critical ratio 0.528, where
//! the ellipse gives 2 sqrt(0.528 * 0.472) = 0.99844, a 0.16 % step. The ellipse reaches 1 (with
//! zero slope) at r = 0.5, so **we switch at r = 0.5** ([`SIMPLE_CRITICAL_RATIO`]): f is then
//! continuous with a continuous first derivative (smooth for RK4), and the deviation from the
//! isentropic nozzle (which is an approximation anyway) is below 0.2 %.
//!
//! # Laminar region (all three models)
//! For r above `laminar_ratio` (default 0.999, the ISO 6358-1:2013 value) the flow is laminar
//! and linear in the pressure difference: `f(r) = f(r_l) (1 - r) / (1 - r_l)`, continuous at
//! r_l. The elliptic and ISO curves have an infinite slope at r = 1, which would make the
//! chamber equation non-Lipschitz near pressure equalisation: the linear region gives RK4 a
//! finite eigenvalue there, which [`super::valve`]'s stability check bounds.
//!
//! # `series`: eqs. (6)-(7)
//! Throttle 1 (the metering edge, opening x_eff, coefficient mu1), the channel with loss
//! coefficient xi_ch and cross-section A_ch, throttle 2 (fully open, opening x_max, mu2; in
//! general `throttle2_area_ratio` times the fully open port, the paper's x_max for the
//! annulus with ratio 1):
//!
//! ```text
//! G1 = C mu1 b x_eff p_a / sqrt(theta) f(p1 / p_a)
//! p2 = p1 - xi_ch G^2 R theta / (2 p1 A_ch^2)         (rho = p1 / (R theta), v = G / (rho A_ch))
//! G2 = C mu2 b x_max p2 / sqrt(theta) f(p_b / p2)      (the paper prints f(p2/p2): a typo)
//! G1 = G2 = G
//! ```
//!
//! * **Which mu varies.** The paper says both "mu2 = 1 because aperture 2 is fully opened" and
//!   "mu2 decreases from 1 to 0.6 while aperture 2 is opening"; the second sentence can only be
//!   about aperture 1, the metering edge (the explanation it gives, the jet from window 1 into the
//!   narrow channel, is about aperture 1). **Decision:** mu2 is constant (`mu2`, default 1) and
//!   mu1 varies linearly with the opening, from `mu1_closed` at x = 0 to `mu1_open` at the
//!   fully open port (1 -> 0.6 as the paper states, in the `paper` preset). The MPYE presets
//!   hold mu1 constant: a falling mu1 double-counts the channel restriction that the series
//!   model already has, and mu = 1 at small openings is unphysical.
//! * **Solving for p1.** The residual `G2(p2(p1)) - G1(p1)` is monotone non-decreasing in p1, is
//!   <= 0 at p1 = p_b and >= 0 at p1 = p_a, so the root lies in [p_b, p_a]. We start from the
//!   closed-form solution of the regime the flow is in (throttle 1 choked; throttle 1 subsonic
//!   with throttle 2 choked; both subsonic: eq. 7), exact outside the laminar region, and
//!   finish with Newton's method on the analytic derivative, safeguarded by that bracket
//!   (bisection where a step would leave it; [`super::root`]). Tolerance: |G2 - G1| <= 1e-12 G1
//!   ([`SERIES_RESIDUAL_TOLERANCE`]), or the next step below 1e-12 (p_a - p_b) plus 4 units of
//!   roundoff of p_a ([`series_p1_tolerance`]). Typically 1 evaluation (1.4 on average over the
//!   default preset's chirp, at most 5). Correct at zero opening (G = 0), choked or not, and in
//!   reverse flow (apertures in the reverse order). Up to model version 1 the solver was
//!   bracketed Illinois regula falsi stopping at a bracket of 1e-10 p_a (loose where a throttle
//!   drops less than a pascal); the two agree on p1 within 1.7e-10 (relative) over a grid of
//!   openings and pressures (test `model::series_reference`).
//! * **The closed form (7)** follows from the system when both throttles are subsonic and the
//!   channel loss is linearised in the same way; we re-derived it ([`series_p1_closed_form`]):
//!   `p1 = 1/2 {p_a - K(1+eps) p_b + sqrt((p_a - K(1+eps) p_b)^2 + 4 K (p_b + eps p_a) p_b)}`,
//!   `K = (mu2 x_max / (mu1 x))^2`, `eps = 2 C^2 R xi_ch mu1^2 b^2 x^2 / A_ch^2`. This is the
//!   paper's (7) except that the paper's factor 69 in eps does not follow: the derivation gives
//!   2 C^2 R = 0.94 for air. The closed form divides by x and holds only where both throttles
//!   are subsonic, so it is used as a cross-check in the tests, not as the solver.
//!
//! # `iso6358`: ISO 6358-1:2013
//! `G = C_s (x_eff / x_full) rho_0 sqrt(T_0 / theta_a) p_a phi(r)`, `phi = 1` for r <= b_c,
//! `phi = (1 - ((r - b_c)/(1 - b_c))^2)^m` up to the laminar ratio, then linear as above.
//! C_s is the sonic conductance at full opening (m^3/(s Pa)), rho_0, T_0 at ISO 8778 (ANR),
//! x_full the fully open port (see above). The sonic conductance is assumed proportional to
//! the uncovered area.
//!
//! # The jet ([`Jet`])
//! Each flow also reports the metering throttle's jet for the vena-contracta flow force of
//! [`super::spool`]: the pressure upstream of the metering throttle and the pressure ratio
//! across it (series: p_a and p1 / p_a, or in reverse flow p2 and p_b / p2), and its effective
//! area mu A (`iso6358`: the area that passes the sonic conductance's choked flow as an
//! isentropic nozzle, `C_s rho_0 sqrt(T_0) / C_crit`).

use std::f64::consts::PI;

use super::gas::{CRITICAL_FLOW_CONSTANT, RHO_ANR, R_AIR, T_ANR};
use super::params::{FlowModel, PortShape, ValveParams};
use super::root::{newton, Eval};

/// Flow regime of an edge (the valve reports the one that currently feeds or vents chamber A).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum FlowRegime {
    #[default]
    Closed = 0,
    Laminar = 1,
    Subsonic = 2,
    Choked = 3,
}

/// Switch point of the `simple` and `series` flow function (see the module docs).
pub const SIMPLE_CRITICAL_RATIO: f64 = 0.5;

/// Effective opening of an edge with geometric opening `s` (m, negative when covered).
pub fn effective_opening(s: f64, leak_opening: f64, seal_length: f64) -> f64 {
    if s > 0.0 {
        s + leak_opening
    } else {
        leak_opening * seal_length / (seal_length - s)
    }
}

/// Uncovered area of `holes` round holes of diameter `d` with the edge `s` (m) past the holes'
/// near rim, m^2: `n (d^2 / 4) [acos(1 - 2t) - 2 (1 - 2t) sqrt(t (1 - t))]`, `t = clamp(s/d)`.
pub fn round_holes_area(s: f64, holes: f64, d: f64) -> f64 {
    // Covered and fully open holes skip the transcendental calls (the same bits: acos(1) = 0,
    // acos(-1) = pi): at most two of the four edges are part-open at a time.
    if s <= 0.0 {
        return 0.0;
    }
    if s >= d {
        return holes * 0.25 * d * d * PI;
    }
    let t = s / d;
    let c = 1.0 - 2.0 * t;
    holes * 0.25 * d * d * (c.acos() - 2.0 * c * (t * (1.0 - t)).sqrt())
}

/// The port geometry of a metering edge: uncovered area and leakage as equivalent openings
/// (area / port width, m), so that `b x` is an area for every port shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Port {
    pub shape: PortShape,
    pub width: f64,
    pub holes: f64,
    pub hole_diameter: f64,
    pub overlap: f64,
    pub leak_opening: f64,
    pub seal_length: f64,
    /// Equivalent opening of the fully open port, m (annulus: x_max; round holes: A_full / b).
    pub full_opening: f64,
}

impl Port {
    pub fn new(p: &ValveParams) -> Self {
        let holes = p.port_holes as f64;
        Port {
            shape: p.port_shape,
            width: p.port_width,
            holes,
            hole_diameter: p.hole_diameter,
            overlap: p.overlap,
            leak_opening: p.leak_opening,
            seal_length: p.seal_length,
            full_opening: match p.port_shape {
                PortShape::Annulus => p.x_max,
                PortShape::RoundHoles => holes * 0.25 * PI * p.hole_diameter.powi(2) / p.port_width,
            },
        }
    }

    /// Uncovered equivalent opening at geometric opening `s` (m past the overlap; negative:
    /// covered, returned unchanged as the covered length).
    pub fn uncovered(&self, s: f64) -> f64 {
        match self.shape {
            PortShape::Annulus => s,
            PortShape::RoundHoles if s > 0.0 => {
                round_holes_area(s, self.holes, self.hole_diameter) / self.width
            }
            PortShape::RoundHoles => s,
        }
    }

    /// Effective (flow) opening at geometric opening `s`: uncovered port plus leakage, m.
    pub fn effective(&self, s: f64) -> f64 {
        self.effective_uncovered(self.uncovered(s))
    }

    /// Effective opening from the uncovered opening `u` ([`Port::uncovered`]), m.
    pub fn effective_uncovered(&self, u: f64) -> f64 {
        effective_opening(u, self.leak_opening, self.seal_length)
    }
}

/// The paper's flow function (4), switched at r = 0.5, with the laminar region above `r_lam`.
/// `r` in [0, 1].
pub fn flow_function_simple(r: f64, r_lam: f64) -> f64 {
    with_laminar_tail(r, SIMPLE_CRITICAL_RATIO, r_lam, |r| {
        2.0 * (r * (1.0 - r)).max(0.0).sqrt()
    })
}

/// ISO 6358-1:2013 flow function with critical ratio `b`, exponent `m`, laminar above `r_lam`.
pub fn flow_function_iso(r: f64, b: f64, m: f64, r_lam: f64) -> f64 {
    let sub = |r: f64| {
        let y = (r - b) / (1.0 - b);
        let base = (1.0 - y * y).max(0.0);
        if m == 0.5 {
            base.sqrt()
        } else {
            base.powf(m)
        }
    };
    with_laminar_tail(r, b, r_lam, sub)
}

/// A flow function: 1 (choked) up to the critical ratio, the subsonic curve `sub` up to the
/// laminar ratio `r_lam`, then linear down to 0 at r = 1, continuous at `r_lam`.
#[inline(always)]
fn with_laminar_tail(r: f64, critical: f64, r_lam: f64, sub: impl Fn(f64) -> f64) -> f64 {
    if r <= critical {
        1.0
    } else if r < r_lam {
        sub(r)
    } else {
        sub(r_lam) * (1.0 - r) / (1.0 - r_lam)
    }
}

/// Classifies a pressure ratio.
fn regime(r: f64, critical: f64, r_lam: f64) -> FlowRegime {
    if r >= r_lam {
        FlowRegime::Laminar
    } else if r <= critical {
        FlowRegime::Choked
    } else {
        FlowRegime::Subsonic
    }
}

/// The terms of an edge's flow that depend on the upstream temperature alone
/// ([`Orifice::at_temperature`]); a side whose temperature does not change (the supply, the
/// exhaust, an isothermal chamber) keeps them from step to step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thermal {
    /// The temperature theta, K.
    pub temperature: f64,
    /// sqrt(theta).
    sqrt_t: f64,
    /// Series: `C b / sqrt(theta)`, and throttle 2's coefficient `C b mu2 x_2 / sqrt(theta)`.
    throttle: f64,
    throttle2: f64,
    /// Series: the channel coefficient ([`Orifice::channel_coefficient`]).
    channel: f64,
    /// ISO 6358: sqrt(T_0 / theta).
    iso: f64,
}

/// Flow through one edge at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeFlow {
    /// Mass flow from side a to side b, kg/s (negative: reverse).
    pub mass_flow: f64,
    pub regime: FlowRegime,
    /// Upstream pressure (Pa) and temperature (K) of the actual flow direction.
    pub upstream_pressure: f64,
    pub upstream_temperature: f64,
    /// The jet of the metering throttle (for the gas-dynamic force).
    pub jet: Jet,
}

/// The jet leaving the metering throttle: the state the vena-contracta flow force needs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Jet {
    /// Pressure upstream of the metering throttle, Pa (series: p2 in reverse flow).
    pub upstream_pressure: f64,
    /// Downstream over upstream pressure across the metering throttle.
    pub pressure_ratio: f64,
    /// Effective (contracted) area mu A of the metering throttle, m^2.
    pub effective_area: f64,
}

/// Coefficients of the flow model of every edge, taken from the parameters once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orifice {
    pub model: FlowModel,
    pub width: f64,
    pub port: Port,
    /// Equivalent opening of throttle 2 (series), m: `throttle2_area_ratio` x the full port.
    pub throttle2_opening: f64,
    pub mu: f64,
    pub mu1_closed: f64,
    pub mu1_open: f64,
    pub mu2: f64,
    pub channel_loss: f64,
    pub channel_area: f64,
    pub sonic_conductance: f64,
    pub critical_ratio: f64,
    pub iso_exponent: f64,
    pub laminar_ratio: f64,
    /// Constants of the series solve, from the parameters (the same bits as computing them
    /// per call): [`flow_function_simple`] at the laminar ratio, `2 sqrt(r_l (1 - r_l))`, and
    /// the channel loss `xi_ch R` over `2 A_ch^2` (see [`Orifice::channel_coefficient`]), and
    /// the laminar slope `-2 sqrt(r_l (1 - r_l)) / (1 - r_l)` of the flow function.
    laminar_flow: f64,
    laminar_ellipse: f64,
    laminar_slope: f64,
    channel_loss_r: f64,
    channel_area_2: f64,
}

impl Orifice {
    pub fn new(p: &ValveParams, model: FlowModel) -> Self {
        let port = Port::new(p);
        let laminar_ellipse = 2.0 * (p.laminar_ratio * (1.0 - p.laminar_ratio)).max(0.0).sqrt();
        Orifice {
            model,
            width: p.port_width,
            port,
            throttle2_opening: p.throttle2_area_ratio * port.full_opening,
            mu: p.mu,
            mu1_closed: p.mu1_closed,
            mu1_open: p.mu1_open,
            mu2: p.mu2,
            channel_loss: p.channel_loss,
            channel_area: p.channel_area,
            sonic_conductance: p.sonic_conductance,
            critical_ratio: p.critical_ratio,
            iso_exponent: p.iso_exponent,
            laminar_ratio: p.laminar_ratio,
            laminar_flow: flow_function_simple(p.laminar_ratio, p.laminar_ratio),
            laminar_ellipse,
            laminar_slope: -laminar_ellipse / (1.0 - p.laminar_ratio),
            channel_loss_r: p.channel_loss * R_AIR,
            channel_area_2: 2.0 * p.channel_area * p.channel_area,
        }
    }

    /// The channel's `c = xi_ch R theta / (2 A_ch^2)` at temperature `t` (eq. 6: p2 = p1 - c
    /// G^2 / p1), Pa^2 s^2/kg^2.
    pub(super) fn channel_coefficient(&self, t: f64) -> f64 {
        self.channel_loss_r * t / self.channel_area_2
    }

    /// Flow coefficient mu1 of the metering throttle at effective opening `x` (series model).
    pub fn mu1(&self, x: f64) -> f64 {
        // A constant mu1 (the MPYE presets) is mu1_closed + 0 * frac: the same bits without
        // the division (for every finite opening).
        if self.mu1_open == self.mu1_closed {
            return self.mu1_closed;
        }
        let frac = (x / self.port.full_opening).clamp(0.0, 1.0);
        self.mu1_closed + (self.mu1_open - self.mu1_closed) * frac
    }

    /// The terms of the flow at upstream temperature `t` (K) that depend on it alone.
    pub fn at_temperature(&self, t: f64) -> Thermal {
        let sqrt_t = t.sqrt();
        let throttle = CRITICAL_FLOW_CONSTANT * self.width / sqrt_t;
        Thermal {
            temperature: t,
            sqrt_t,
            throttle,
            throttle2: throttle * self.mu2 * self.throttle2_opening,
            channel: self.channel_coefficient(t),
            iso: (T_ANR / t).sqrt(),
        }
    }

    /// Mass flow through the edge at effective opening `x_eff` (m) between side a (p_a, t_a)
    /// and side b (p_b, t_b).
    pub fn flow(&self, x_eff: f64, p_a: f64, t_a: f64, p_b: f64, t_b: f64) -> EdgeFlow {
        self.flow_at(
            x_eff,
            p_a,
            &self.at_temperature(t_a),
            p_b,
            &self.at_temperature(t_b),
        )
    }

    /// [`Orifice::flow`] with the temperature terms of each side ([`Orifice::at_temperature`])
    /// given: the same bits, without their square roots and divisions.
    pub fn flow_at(
        &self,
        x_eff: f64,
        p_a: f64,
        t_a: &Thermal,
        p_b: f64,
        t_b: &Thermal,
    ) -> EdgeFlow {
        let (pu, tu, pd, sign) = if p_a >= p_b {
            (p_a, t_a, p_b, 1.0)
        } else {
            (p_b, t_b, p_a, -1.0)
        };
        let (g, regime, jet) = if x_eff <= 0.0 || pu <= 0.0 {
            (0.0, FlowRegime::Closed, Jet::default())
        } else {
            self.forward(x_eff, pu, tu, pd, sign > 0.0)
        };
        EdgeFlow {
            mass_flow: sign * g,
            regime,
            upstream_pressure: pu,
            upstream_temperature: tu.temperature,
            jet,
        }
    }

    /// Forward flow pu -> pd (pu >= pd) magnitude, upstream temperature terms `tu`.
    /// `metering_first`: the flow meets the metering throttle before the channel (matters only
    /// for `series`).
    fn forward(
        &self,
        x: f64,
        pu: f64,
        tu: &Thermal,
        pd: f64,
        metering_first: bool,
    ) -> (f64, FlowRegime, Jet) {
        let r = pd / pu;
        let jet = |mu: f64| Jet {
            upstream_pressure: pu,
            pressure_ratio: r,
            effective_area: mu * self.width * x,
        };
        match self.model {
            FlowModel::Simple => {
                let k = CRITICAL_FLOW_CONSTANT * self.mu * self.width * x / tu.sqrt_t;
                (
                    k * pu * flow_function_simple(r, self.laminar_ratio),
                    regime(r, SIMPLE_CRITICAL_RATIO, self.laminar_ratio),
                    jet(self.mu),
                )
            }
            FlowModel::Iso6358 => {
                let scale = x / self.port.full_opening;
                let k = self.sonic_conductance * scale * RHO_ANR * tu.iso;
                let f = flow_function_iso(
                    r,
                    self.critical_ratio,
                    self.iso_exponent,
                    self.laminar_ratio,
                );
                (
                    k * pu * f,
                    regime(r, self.critical_ratio, self.laminar_ratio),
                    Jet {
                        effective_area: self.iso_effective_area(scale),
                        ..jet(0.0)
                    },
                )
            }
            FlowModel::Series => {
                let mu1 = self.mu1(x);
                let k_meter = tu.throttle * mu1 * x;
                let (k1, k2) = if metering_first {
                    (k_meter, tu.throttle2)
                } else {
                    (tu.throttle2, k_meter)
                };
                let s = self.series_solve_with(k1, k2, pu, pd, tu.channel);
                let choked = s.p1 / pu <= SIMPLE_CRITICAL_RATIO
                    || (s.p2 > 0.0 && pd / s.p2 <= SIMPLE_CRITICAL_RATIO);
                let regime = if choked {
                    FlowRegime::Choked
                } else {
                    regime(r, 0.0, self.laminar_ratio)
                };
                (
                    s.mass_flow,
                    regime,
                    series_jet(jet(mu1), &s, metering_first, pd),
                )
            }
        }
    }

    /// ISO 6358: the effective area mu A that passes the sonic conductance's choked flow as an
    /// isentropic nozzle, `C rho_0 sqrt(T_0) / C_crit`, at the fraction `scale` of the port.
    fn iso_effective_area(&self, scale: f64) -> f64 {
        self.sonic_conductance * scale * RHO_ANR * T_ANR.sqrt() / CRITICAL_FLOW_CONSTANT
    }

    /// Signed flow of one throttle with coefficient k (kg/(s Pa)), and its derivatives with
    /// respect to p_up and p_down (for the Newton solve).
    pub(super) fn throttle(&self, k: f64, p_up: f64, p_down: f64) -> (f64, f64, f64) {
        if p_up >= p_down {
            let r = p_down / p_up;
            let (f, df) = self.simple_with_slope(r);
            (k * p_up * f, k * (f - r * df), k * df)
        } else if p_up <= 0.0 {
            (-k * p_down, 0.0, -k)
        } else {
            let r = p_up / p_down;
            let (f, df) = self.simple_with_slope(r);
            (-k * p_down * f, -k * df, -k * (f - r * df))
        }
    }

    /// The paper's flow function (4) as [`flow_function_simple`] (the same bits), and its
    /// derivative df/dr: 0 when choked, (1 - 2r) / sqrt(r (1 - r)) on the ellipse, the laminar
    /// slope -f(r_l) / (1 - r_l) above the laminar ratio r_l (f(r_l) = 2 sqrt(r_l (1 - r_l))).
    fn simple_with_slope(&self, r: f64) -> (f64, f64) {
        let (r_lam, f_l) = (self.laminar_ratio, self.laminar_ellipse);
        if r <= SIMPLE_CRITICAL_RATIO {
            (1.0, 0.0)
        } else if r < r_lam {
            let s = (r * (1.0 - r)).max(0.0).sqrt();
            (2.0 * s, (1.0 - 2.0 * r) / s)
        } else {
            (f_l * (1.0 - r) / (1.0 - r_lam), self.laminar_slope)
        }
    }

    /// Closed-form p1 of eq. (6) for the regime the flow is in: throttle 1 choked (exact
    /// channel), throttle 1 subsonic with throttle 2 choked, or both subsonic (eq. 7), and the
    /// flow and p2 there when the closed form is exact (always with throttle 1 choked; otherwise
    /// when neither throttle is in its laminar region); else only a start for the solver.
    /// `c`: the channel coefficient at the upstream temperature ([`Self::channel_coefficient`]).
    pub(super) fn series_guess(
        &self,
        k1: f64,
        k2: f64,
        pu: f64,
        pd: f64,
        c: f64,
    ) -> (f64, Option<(f64, f64)>) {
        // throttle 1 choked: G = k1 pu; invert throttle 2 for p2; the channel for p1
        let g = k1 * pu;
        let r_l = self.laminar_ratio;
        let p2 = if g >= 2.0 * k2 * pd {
            g / k2
        } else {
            let sub = pd + g * g / (4.0 * k2 * k2 * pd);
            if pd / sub < r_l {
                sub
            } else {
                pd + g * (1.0 - r_l) / (k2 * self.laminar_flow)
            }
        };
        let p1 = 0.5 * (p2 + (p2 * p2 + 4.0 * c * g * g).sqrt());
        if p1 <= SIMPLE_CRITICAL_RATIO * pu {
            return (p1, Some((g, p2)));
        }
        // subsonic throttle 1: exact unless a throttle is laminar
        let solution = |p1: f64| {
            let r1 = p1 / pu;
            if r1 >= r_l {
                return (p1, None);
            }
            let g = k1 * pu * flow_function_simple(r1, r_l);
            let p2 = p1 - c * g * (g / p1);
            (p1, (pd / p2 < r_l).then_some((g, p2)))
        };
        // throttle 1 subsonic: p2 = p1 - eps (pu - p1)
        let eps = 4.0 * c * k1 * k1;
        let (a, b0) = (1.0 + eps, eps * pu);
        let qa = k2 * k2 * a * a + 4.0 * k1 * k1;
        let qb = 2.0 * k2 * k2 * a * b0 + 4.0 * k1 * k1 * pu;
        let p1 = (qb + (qb * qb - 4.0 * qa * k2 * k2 * b0 * b0).max(0.0).sqrt()) / (2.0 * qa);
        if pd <= SIMPLE_CRITICAL_RATIO * (a * p1 - b0) {
            return solution(p1);
        }
        solution(series_p1_closed_form(k1, k2, eps, pu, pd))
    }

    /// Solves eq. (6) for p1 by Newton's method safeguarded by the bracket [pd, pu], from the
    /// closed-form guess; stops at |G2 - G1| <= [`SERIES_RESIDUAL_TOLERANCE`] G1 or where the
    /// next step would be below [`series_p1_tolerance`].
    pub fn series_solve(&self, k1: f64, k2: f64, pu: f64, pd: f64, t: f64) -> SeriesSolution {
        self.series_solve_with(k1, k2, pu, pd, self.channel_coefficient(t))
    }

    /// [`Orifice::series_solve`] with the channel coefficient `c` at the upstream temperature
    /// given ([`Orifice::channel_coefficient`]).
    fn series_solve_with(&self, k1: f64, k2: f64, pu: f64, pd: f64, c: f64) -> SeriesSolution {
        if k1 <= 0.0 || pu <= pd {
            return SeriesSolution::no_flow(pu);
        }
        // channel (eq. 6): p2 = p1 - c G^2 / p1
        let mut at_root = (0.0, 0.0, 0.0, 0.0);
        let residual = |p1: f64| {
            let (g1, _, dg1) = self.throttle(k1, pu, p1);
            let (p2, dp2) = if p1 > 0.0 {
                let q = g1 / p1;
                (p1 - c * g1 * q, 1.0 - c * q * (2.0 * dg1 - q))
            } else {
                (0.0, 0.0)
            };
            let (g2, dg2, _) = self.throttle(k2, p2, pd);
            at_root = (g1, dg1, p2, dp2);
            let value = g2 - g1;
            Eval {
                value,
                slope: dg2 * dp2 - dg1,
                done: value.abs() <= SERIES_RESIDUAL_TOLERANCE * g1.abs(),
            }
        };
        // The closed-form solution of the regime the flow is in is exact outside the laminar
        // region (to rounding): then no evaluation is needed.
        let (guess, exact) = self.series_guess(k1, k2, pu, pd, c);
        if let Some((g, p2)) = exact {
            return SeriesSolution {
                mass_flow: g.max(0.0),
                p1: guess,
                p2,
                iterations: 0,
            };
        }
        let root = newton(pd, pu, guess, series_p1_tolerance(pu, pd), residual);
        // Where it stopped on the step length, the last Newton step carries p1, G and p2 to
        // the root to first order: G1 is steep in p1 when throttle 1 is wide and drops little
        // (p1 within 1e-12 of the drop can still be 1e-7 off in G), G and p2 are not.
        let (g1, dg1, p2, dp2) = at_root;
        SeriesSolution {
            mass_flow: (g1 + dg1 * root.step).max(0.0),
            p1: root.x + root.step,
            p2: p2 + dp2 * root.step,
            iterations: root.evaluations,
        }
    }
}

/// The metering throttle's jet in the series model: upstream p_a and ratio p1 / p_a when the
/// flow meets it first, upstream p2 and ratio p_b / p2 in reverse flow.
fn series_jet(jet: Jet, s: &SeriesSolution, metering_first: bool, pd: f64) -> Jet {
    if metering_first {
        Jet {
            pressure_ratio: s.p1 / jet.upstream_pressure,
            ..jet
        }
    } else {
        Jet {
            upstream_pressure: s.p2,
            pressure_ratio: if s.p2 > 0.0 { pd / s.p2 } else { 1.0 },
            ..jet
        }
    }
}

/// Tolerance of the series solve on the flow: |G2 - G1| <= this times G1 (relative).
pub const SERIES_RESIDUAL_TOLERANCE: f64 = 1e-12;
/// Tolerance of the series solve on p1, relative to the pressure drop pu - pd: it stops where
/// the next Newton step would be shorter than this times pu - pd plus 4 units of roundoff of pu
/// (the floor where rounding keeps the residual above [`SERIES_RESIDUAL_TOLERANCE`]).
pub const SERIES_P1_TOLERANCE: f64 = 1e-12;

/// The p1 tolerance in Pa for a drop from pu to pd (see [`SERIES_P1_TOLERANCE`]).
pub fn series_p1_tolerance(pu: f64, pd: f64) -> f64 {
    SERIES_P1_TOLERANCE * (pu - pd) + 4.0 * f64::EPSILON * pu
}

/// Result of the series solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeriesSolution {
    pub mass_flow: f64,
    pub p1: f64,
    pub p2: f64,
    pub iterations: u32,
}

impl SeriesSolution {
    /// No flow (closed throttle or no pressure drop): p1 = p2 = pu.
    pub fn no_flow(pu: f64) -> Self {
        SeriesSolution {
            mass_flow: 0.0,
            p1: pu,
            p2: pu,
            iterations: 0,
        }
    }
}

/// The closed form of eq. (7) (re-derived, see the module docs): intermediate pressure p1 when
/// both throttles are subsonic. `k1`, `k2`: throttle coefficients C mu b x / sqrt(theta),
/// `eps = 2 xi_ch k1^2 R theta / A_ch^2`.
pub fn series_p1_closed_form(k1: f64, k2: f64, eps: f64, pu: f64, pd: f64) -> f64 {
    let kk = (k2 / k1).powi(2);
    let a = pu - kk * (1.0 + eps) * pd;
    0.5 * (a + (a * a + 4.0 * kk * (pd + eps * pu) * pd).sqrt())
}
