//! Spool mechanics, eqs. (8)-(14): mass, restoring stiffness, viscous friction, gas-dynamic
//! force, end stops and optional dry friction.
//!
//! Units: m, m/s, N, kg, s.
//!
//! ```text
//! m_v x'' = F_d - F_gd - F_dry,   F_d = F_c - k_sp x - f_fr x'         (8), (14)
//! F_gd    = c_gd x + k_in x'                                           (11)
//! ```
//!
//! F_d is the net drive of [`super::drive`]: the paper's open loop above, or the MPYE's
//! force-limited position loop (`spool_drive = position_loop`).
//!
//! # Gas-dynamic force, eqs. (9)-(13)
//! Per open metering edge e (uncovered equivalent opening s_e > 0, see [`super::orifice`],
//! effective opening x_e incl. leakage) with mass
//! flow G_e and upstream state p_u, theta_u, the jet force of the outflow cell (9) and the
//! braking force of the inflow cell (10) together are `(n_c + cos theta) G v` with the jet
//! velocity `v = G R theta_u / (p_u b x_e)` (the paper's v = G R theta/(p S)). Written as a
//! stiffness on the edge opening:
//!
//! ```text
//! c_gd,e = (n_c + cos theta) G_e^2 R theta_u / (p_u b x_e^2)           (12), current pressures
//! k_in,e = L |G_e| / x_e                                               (13), current pressures
//! F_gd   = sgn(x) sum_e c_gd,e s_e + sum_e k_in,e x'
//! ```
//!
//! At choked flow through the simple model, `G = C mu b x p / sqrt(theta)`, this is exactly
//! `c_gd = (n_c + cos theta) C^2 R mu^2 b p` and `k_in = C mu b p L / sqrt(theta)`, the paper's
//! "maximal" values (12)-(13) ([`paper_c_gd`], [`paper_k_in`]). Away from choking the force
//! shrinks with f(r)^2 and vanishes with the pressure difference, as a jet force must; it always
//! acts to close the edge, whatever the flow direction (the paper: "gas-dynamics forces are
//! closing throttle aperture").
//!
//! **The jet velocity: `flow_force_model`.** The paper's `v = G R theta_u / (p_u b x_e)`
//! (`paper`) takes the density upstream and the geometric area. The jet leaves the throttle
//! at its vena contracta, contracted to the effective area mu A and expanded to the pressure
//! there (`vena_contracta`):
//!
//! ```text
//! v = |G| / (rho_vc mu A),   rho_vc = p_u / (R theta_u) max(r, r*)^(1/kappa)
//! c_gd,e = (n_c + cos theta) |G_e| v / x_e
//! ```
//!
//! with r the pressure ratio across the metering throttle (series: across throttle 1, not the
//! whole valve), r* = 0.5283 the isentropic critical ratio (a choked jet's vena contracta is
//! at r*), mu A the throttle's effective area ([`super::orifice::Jet`]). Choked, v = C_crit
//! sqrt(theta) R / r*^(1/kappa) = 313 m/s at 293 K for any mu and A; the paper's force is
//! smaller by 1 / (mu r^(1/kappa)): 3.2x choked, 2.2x at 6 -> 5 bar for mu = 0.5 (the review's
//! D1). **Decision:** the `paper` preset keeps the paper's formula (Table 1 is the paper's
//! model); the MPYE presets use the vena contracta. The derivative term k_in is the same in
//! both.
//!
//! **The constant 5.88e-3 in (12).** The derivation before it gives
//! `0.465 * 0.039^2 * R * mu^2 * b * p`; with the specific gas constant of air, R = 287.05
//! J/(kg K), the coefficient is 0.2030 (0.2180 with the ideal-gas 0.0404), which is
//! dimensionally N/m as it must be. The printed 5.88e-3 is `0.465 * 0.039^2 * 8.314`: the paper
//! inserted the *universal* gas constant 8.314 J/(mol K) (its text calls R "universal"),
//! which makes c_gd 34.5 times too small. **Decision:** we use the dimensionally consistent
//! coefficient computed from C and R_AIR. (The `paper` preset's calibration, and what it says
//! about Table 1, is in [`super::presets`].) The symbol theta is both the temperature and the
//! jet angle (69 deg) in the paper; here `jet_angle_deg` is the angle.
//!
//! # Transfer function and the xi convention
//! Linearised, `W_m = (1/(k_sp + c_gd)) / (T_m^2 s^2 + xi T_m s + 1)` with
//! `T_m = sqrt(m_v / (k_sp + c_gd))` and `xi T_m = (f_fr + k_in) / (k_sp + c_gd)`.
//! **Whether xi multiplies T_m or 2 T_m:** the paper writes `xi T_m s` both in eq. (1) and in
//! its W_m, so we take it literally: `xi = (f_fr + k_in) / sqrt(m_v (k_sp + c_gd))`, which is
//! twice the usual damping ratio zeta (`T^2 s^2 + 2 zeta T s + 1`). Table 1's xi = 0.5 is then
//! zeta = 0.25. `analyze` prints both.
//!
//! # End stops
//! The spool never leaves [-x_max, x_max]: after every integrator step a position beyond a stop
//! is set to the stop and a velocity into it to zero (a fully inelastic stop). Flows always use
//! the clamped position.
//!
//! # Dry friction (not in the paper, which suggests "a typical nonlinearity")
//! `karnopp`: Coulomb force F_c while sliding; in the stick zone |x'| < `stick_velocity` the
//! friction balances the applied force up to the breakaway force F_s. `stribeck`: the same stick
//! zone, sliding friction `F_c + (F_s - F_c) exp(-(x'/v_s)^2)`. After each step, a spool whose
//! velocity entered the stick zone or changed sign while the applied force is below F_s is
//! stopped exactly (v = 0), so it does not creep: this is what produces the hysteresis.

use super::gas::{CRITICAL_FLOW_CONSTANT, KAPPA, R_AIR};
use super::orifice::EdgeFlow;
use super::params::{FlowForceModel, FrictionModel, ValveParams};

/// Isentropic critical pressure ratio (2 / (kappa + 1))^(kappa / (kappa - 1)) of air: the
/// vena contracta of a choked jet is at this ratio.
pub const ISENTROPIC_CRITICAL_RATIO: f64 = 0.528_281_787_717_174_2;

/// Spool coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spool {
    pub mass: f64,
    pub friction: FrictionModel,
    pub coulomb: f64,
    pub breakaway: f64,
    pub stribeck_velocity: f64,
    pub stick_velocity: f64,
    pub x_max: f64,
    pub gas_dynamic: bool,
    pub flow_force_model: FlowForceModel,
    /// n_c + cos(theta).
    pub jet_coefficient: f64,
    pub jet_length: f64,
    pub port_width: f64,
}

/// One open edge's contribution to the gas-dynamic force.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EdgeForce {
    /// c_gd,e, N/m.
    pub stiffness: f64,
    /// k_in,e, N s/m.
    pub damping: f64,
    /// Geometric opening s_e the stiffness acts on, m (0 if closed).
    pub opening: f64,
}

/// n_c + cos(jet angle).
pub fn jet_coefficient(p: &ValveParams) -> f64 {
    p.momentum_coefficient + p.jet_angle_deg.to_radians().cos()
}

/// Eq. (12) with the dimensionally consistent coefficient: c_gd at choked flow, N/m.
pub fn paper_c_gd(p: &ValveParams, pressure: f64) -> f64 {
    jet_coefficient(p)
        * CRITICAL_FLOW_CONSTANT.powi(2)
        * R_AIR
        * p.mu
        * p.mu
        * p.port_width
        * pressure
}

/// Eq. (13): k_in at choked flow, N s/m.
pub fn paper_k_in(p: &ValveParams, pressure: f64, temperature: f64) -> f64 {
    CRITICAL_FLOW_CONSTANT * p.mu * p.port_width * pressure / temperature.sqrt() * p.jet_length
}

/// Jet velocity at the vena contracta, m/s: `v = |G| / (rho_vc mu A)` with the isentropic
/// density `rho_vc = p_u / (R theta_u) max(r, r*)^(1/kappa)` at the throttle's pressure ratio
/// (the critical ratio r* once choked) and its effective area mu A (0 without an area).
pub fn jet_velocity(e: &EdgeFlow) -> f64 {
    let j = &e.jet;
    let expansion = j
        .pressure_ratio
        .max(ISENTROPIC_CRITICAL_RATIO)
        .powf(1.0 / KAPPA);
    let mass_velocity = j.upstream_pressure * expansion * j.effective_area;
    if mass_velocity > 0.0 {
        e.mass_flow.abs() * R_AIR * e.upstream_temperature / mass_velocity
    } else {
        0.0
    }
}

impl Spool {
    pub fn new(p: &ValveParams) -> Self {
        Spool {
            mass: p.spool_mass,
            friction: p.friction_model,
            coulomb: p.coulomb_friction,
            breakaway: p.static_friction,
            stribeck_velocity: p.stribeck_velocity,
            stick_velocity: p.stick_velocity,
            x_max: p.x_max,
            gas_dynamic: p.gas_dynamic_forces,
            flow_force_model: p.flow_force_model,
            jet_coefficient: jet_coefficient(p),
            jet_length: p.jet_length,
            port_width: p.port_width,
        }
    }

    /// Gas-dynamic coefficients of one edge: uncovered opening `s` (m, equivalent opening of
    /// the port), effective opening `x_eff` (m) and the edge's flow `e`.
    pub fn edge_force(&self, s: f64, x_eff: f64, e: &EdgeFlow) -> EdgeForce {
        let (g, p_u, t_u) = (e.mass_flow, e.upstream_pressure, e.upstream_temperature);
        if !self.gas_dynamic || s <= 0.0 || x_eff <= 0.0 || p_u <= 0.0 {
            return EdgeForce::default();
        }
        let stiffness = match self.flow_force_model {
            FlowForceModel::Paper => {
                self.jet_coefficient * g * g * R_AIR * t_u / (p_u * self.port_width * x_eff * x_eff)
            }
            FlowForceModel::VenaContracta => {
                self.jet_coefficient * g.abs() * jet_velocity(e) / x_eff
            }
        };
        EdgeForce {
            stiffness,
            damping: self.jet_length * g.abs() / x_eff,
            opening: s,
        }
    }

    /// F_gd of eq. (11) from the edge contributions, N (sign convention of eq. (8): positive
    /// pushes towards negative x).
    pub fn gas_dynamic_force(&self, x: f64, v: f64, edges: &[EdgeForce]) -> f64 {
        let (mut spring, mut damping) = (0.0, 0.0);
        for e in edges {
            spring += e.stiffness * e.opening;
            damping += e.damping;
        }
        x.signum() * spring + damping * v
    }

    /// The force the dry friction has to balance: everything but dry friction, from the net
    /// drive F_d of [`super::drive`] (solenoid, spring, damping), N.
    pub fn applied_force(&self, drive: f64, f_gd: f64) -> f64 {
        drive - f_gd
    }

    /// Dry friction force opposing motion (sign convention: subtracted in eq. (8)).
    fn dry_friction(&self, v: f64, applied: f64) -> f64 {
        let sliding = match self.friction {
            FrictionModel::None => return 0.0,
            FrictionModel::Karnopp => self.coulomb,
            FrictionModel::Stribeck => {
                let r = v / self.stribeck_velocity;
                self.coulomb + (self.breakaway - self.coulomb) * (-r * r).exp()
            }
        };
        if v == 0.0 || v.abs() < self.stick_velocity {
            applied.clamp(-self.breakaway, self.breakaway)
        } else {
            sliding * v.signum()
        }
    }

    /// Acceleration, m/s^2.
    pub fn acceleration(&self, v: f64, drive: f64, f_gd: f64) -> f64 {
        let applied = self.applied_force(drive, f_gd);
        (applied - self.dry_friction(v, applied)) / self.mass
    }

    /// After a step: the end stops (fully inelastic).
    pub fn end_stops(&self, x: &mut f64, v: &mut f64) {
        if *x >= self.x_max {
            *x = self.x_max;
            *v = v.min(0.0);
        } else if *x <= -self.x_max {
            *x = -self.x_max;
            *v = v.max(0.0);
        }
    }

    /// After a step from velocity `v_before` to `v`: may the spool have come to rest (stick zone
    /// entered or velocity reversed)? Then [`Spool::sticks`] decides with the applied force.
    pub fn may_stick(&self, v: f64, v_before: f64) -> bool {
        self.friction != FrictionModel::None
            && v != 0.0
            && (v.abs() < self.stick_velocity || v * v_before < 0.0)
    }

    /// Does the spool stick under the applied force (at rest)?
    pub fn sticks(&self, applied_at_rest: f64) -> bool {
        applied_at_rest.abs() <= self.breakaway
    }
}
