//! A joint's position servo (a servo-pneumatic positioning controller, Festo CMAX / SPC class):
//! the valve voltages that bring a cylinder's piston or a muscle pair's angle to a target.
//!
//! Units: m, m/s, N (cylinder); rad, rad/s, N m (muscle pair); Pa absolute; V; s.
//!
//! # Cylinder ([`CylinderServo`])
//! Position and velocity feedback with an inner loop on the pressure force (the pressure
//! difference across the piston), friction and dead-band compensation:
//!
//! ```text
//! e     = y_t - y
//! F_w   = F_w + (F_p - F_w) dt / tau_w                 the pressure force, low-passed
//! F_ref = F_t + F_c tanh(e / e_f)                      feed-forward effort + Coulomb friction
//! u     = K_p e + K_v (v_t - v) - K_f (F_p - F_w - F_ref) + I,   I <- I + K_i e dt
//! U     = 5 V + u + U_db tanh(u / (0.1 U_db))          (the valve's dead band, as the pressure loop)
//! ```
//!
//! `F_p = p_A A_A - p_B A_B - p_atm A_rod` is the pressure force the joint reports as its
//! effort. Its feedback is the inner loop of the classic state controller of a servo-pneumatic
//! axis (position, velocity, acceleration ~ force); washed out (`tau_w` = 20 ms), it damps the
//! chambers' pneumatic spring without fighting the steady force that holds a load. The closed-
//! centre valve makes the axis an integrator (flow -> position), so the piston comes back to
//! its target under a load with no integral: `K_i` is 0 by default (an integral winds against
//! the seals' breakaway and makes a limit cycle), there for an axis with a leaking valve.
//! `e_f` = 1 mm.
//!
//! # Muscle pair ([`PairServo`])
//! The angle through the pressure difference of the two muscles about the co-contraction
//! pressure `p_0` (`co_pressure`), each muscle's valve holding its pressure with its own
//! pressure loop ([`super::pressure`]):
//!
//! ```text
//! e      = theta_t - theta
//! tau    = K_p e + K_v (omega_t - omega) + I + tau_t,      I <- I + K_i e dt
//! dp     = tau / k_tau,   k_tau = d tau / d dp at (theta, p_0)   (torque per Pa of difference)
//! p_f    = p_0 + dp / 2,  p_e = p_0 - dp / 2,    |dp| <= 2 min(p_0 - p_exh, p_sup - p_0)
//! ```
//!
//! Dividing by the pair's torque gain `k_tau` (from the muscle model at the current angle)
//! makes the gains the joint's own: `K_p` a stiffness in N m/rad, `K_v` a damping in N m s/rad,
//! whatever the muscles' size. Raising `p_0` stiffens the joint passively (both muscles pull
//! harder against each other) and leaves less pressure difference to move it.
//!
//! # Gains
//! The cylinder's by pole placement on its linearised plant, third order about mid-stroke:
//!
//! ```text
//! M y'' = F_p - b y',   F_p' = K_u U - k y'             (F_p' the valve's force rate)
//! M s^3 + (b + M K_f K_u) s^2 + (k + K_v K_u) s + K_p K_u = M (s + w)^3
//! ```
//!
//! with the DSNU-25's M = 1 kg, b = 30 N s/m, the chambers' pneumatic stiffness `k = p A^2 / V`
//! summed over both sides (about 4.5 kN/m at 4 bar, isothermal) and `K_u` about 1e4 N/(s V) (the
//! valve's flow gain past its dead band, 5e-3 kg/(s V), into both chambers). `w` = 120 rad/s
//! gives `K_p = M w^3 / K_u` = 170 V/m, `K_v = (3 M w^2 - k) / K_u` = 3.9 V s/m and
//! `K_f = (3 M w - b) / (M K_u)` = 0.033 V/N: the 10 -> 90 mm move settles within 0.5 mm in
//! 90 ms with 0.1 mm of overshoot; `w` = 150 is as good, 200 limit-cycles (the valve's spool loop
//! and the tick of dead time).
//!
//! The muscle pair's by its stiffness and damping: `K_p` = 80 N m/rad against the joint's
//! 0.02 kg m^2 (about 10 Hz), `K_v` = 3 N m s/rad (with the joint's own 0.5, about critical),
//! `K_i` = 300 N m/(rad s) to take out a load within a few tenths of a second; `p_0` = 4 bar
//! absolute leaves 3 bar of pressure difference each way at 6 bar. A 0.5 rad step settles
//! within 0.02 rad in 0.18 s without overshoot, a 1 N m load step leaves 0.3 mrad after 1 s.
//! Larger `K_p` with this `K_v` is slower (the pressure loops saturate and the integral takes
//! over). Figures: docs/control.md, `cargo bench --bench control`.

use super::pressure::drive;
use super::JointTarget;

/// The washout's time constant tau_w, s (module docs).
const WASHOUT: f64 = 0.02;
/// The friction compensation's error scale e_f, m.
const FRICTION_SCALE: f64 = 1.0e-3;
/// The pressure difference over which the muscle pair's torque gain is taken, Pa.
pub const TORQUE_GAIN_STEP: f64 = 1.0e4;

/// A cylinder's servo gains (the joint's parameters `position_gain`, `velocity_gain`,
/// `force_gain`, `integral_gain`; the valve's `deadband_compensation`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderServo {
    /// K_p, V/m.
    pub position_gain: f64,
    /// K_v, V s/m.
    pub velocity_gain: f64,
    /// K_f, V/N.
    pub force_gain: f64,
    /// K_i, V/(m s).
    pub integral_gain: f64,
}

impl Default for CylinderServo {
    fn default() -> Self {
        CylinderServo {
            position_gain: 170.0,
            velocity_gain: 3.9,
            force_gain: 0.033,
            integral_gain: 0.0,
        }
    }
}

impl CylinderServo {
    /// The valve's voltage for the next tick (module docs): `coulomb` is the cylinder's
    /// Coulomb friction (N), `deadband` the valve's dead-band compensation (V), `dt` the tick
    /// (s).
    pub fn voltage(
        &self,
        s: &mut ServoState,
        t: &JointTarget,
        f: &Feedback,
        coulomb: f64,
        deadband: f64,
        dt: f64,
    ) -> f64 {
        let e = t.position - f.position;
        s.force += (f.effort - s.force) * (dt / WASHOUT).min(1.0);
        let f_ref = t.effort + coulomb * (e / FRICTION_SCALE).tanh();
        let p = self.position_gain * e + self.velocity_gain * (t.velocity - f.velocity)
            - self.force_gain * (f.effort - s.force - f_ref);
        drive(p, &mut s.integral, self.integral_gain * e * dt, deadband)
    }
}

/// A muscle pair's servo gains and co-contraction (the joint's parameters `co_pressure`,
/// `position_gain`, `velocity_gain`, `integral_gain`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairServo {
    /// p_0, Pa absolute.
    pub co_pressure: f64,
    /// K_p, N m/rad.
    pub position_gain: f64,
    /// K_v, N m s/rad.
    pub velocity_gain: f64,
    /// K_i, N m/(rad s).
    pub integral_gain: f64,
}

impl Default for PairServo {
    fn default() -> Self {
        PairServo {
            co_pressure: 4.0e5,
            position_gain: 80.0,
            velocity_gain: 3.0,
            integral_gain: 300.0,
        }
    }
}

impl PairServo {
    /// The muscles' pressure setpoints (flexor, extensor) for the next tick (module docs):
    /// `k_tau` is the pair's torque per Pa of pressure difference at the current angle,
    /// `(exhaust, supply)` the valves' pressures (Pa), `dt` the tick (s).
    pub fn pressures(
        &self,
        s: &mut ServoState,
        t: &JointTarget,
        f: &Feedback,
        k_tau: f64,
        (exhaust, supply): (f64, f64),
        dt: f64,
    ) -> [f64; 2] {
        let p0 = self.co_pressure.clamp(exhaust, supply);
        let limit = 2.0 * (p0 - exhaust).min(supply - p0);
        let k = k_tau.max(f64::MIN_POSITIVE);
        let e = t.position - f.position;
        let tau =
            self.position_gain * e + self.velocity_gain * (t.velocity - f.velocity) + t.effort;
        let step = self.integral_gain * e * dt;
        let dp = (tau + s.integral + step) / k;
        if dp.abs() <= limit || (step > 0.0) != (dp > 0.0) {
            s.integral += step;
        }
        let dp = ((tau + s.integral) / k).clamp(-limit, limit);
        [p0 + 0.5 * dp, p0 - 0.5 * dp]
    }
}

/// A servo's state: its integral (V for a cylinder, N m for a muscle pair).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoState {
    pub integral: f64,
    /// The cylinder's pressure force, low-passed (the washout's), N.
    pub force: f64,
}

/// What a servo measured at the end of the last tick: position, velocity, effort (the
/// cylinder's pressure force, the pair's torque).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Feedback {
    pub position: f64,
    pub velocity: f64,
    pub effort: f64,
}
