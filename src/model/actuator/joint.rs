//! Antagonistic muscle pair on a pulley driving one revolute joint (the classic "pneumatic
//! elbow"): flexor on valve 0's port A, extensor on valve 1's port A.
//!
//! Units: rad, rad/s, N m, kg m^2, m, N, Pa absolute.
//!
//! ```text
//! eps_f = eps_0 + r theta / L0,   eps_e = eps_0 - r theta / L0       (cable on a pulley of radius r)
//! J theta'' = r (F_f(p_f, eps_f) - F_e(p_e, eps_e)) - c theta' - m g l sin(theta) - tau_load + tau_stop
//! ```
//!
//! theta = 0 with both muscles pre-contracted to eps_0; the flexor contracting turns the
//! joint positive. Joint stops at `+-theta_lim`, `theta_lim = min(eps_0, eps_max - eps_0) L0 /
//! r` (neither muscle stretched beyond its nominal length nor contracted beyond eps_max), as a
//! rotational [`super::contact`] stop. Gravity: a mass `m` at distance `l` from the axis,
//! hanging down at theta = 0 (`gravity_mass = 0`: none). Both muscles are the same type. The
//! cable is inextensible and always taut (each muscle's tension is >= 0; a slack muscle's
//! volume follows its contraction).

use super::contact::Stop;
use super::muscle::Muscle;
use crate::model::chamber::Geometry;
use crate::model::control::servo::{PairServo, TORQUE_GAIN_STEP};

/// Standard gravity, m/s^2.
pub const G: f64 = 9.806_65;

/// The muscle pair and its joint. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MusclePair {
    pub muscle: Muscle,
    /// Pulley radius r, m.
    pub pulley_radius: f64,
    /// Pre-contraction eps_0 of both muscles at theta = 0.
    pub pre_contraction: f64,
    /// Joint inertia J, kg m^2.
    pub inertia: f64,
    /// Joint viscous damping c, N m s/rad.
    pub damping: f64,
    /// Gravity load: mass m, kg, and its distance l from the axis, m.
    pub gravity_mass: f64,
    pub gravity_arm: f64,
    /// External torque against positive theta, N m.
    pub load_torque: f64,
    /// Stop stiffness, N m/rad, and Hunt-Crossley damping, s/rad.
    pub stop_stiffness: f64,
    pub stop_damping: f64,
    /// The position servo's co-contraction and gains (used when its valves are in `position`
    /// mode).
    pub servo: PairServo,
}

impl MusclePair {
    /// Two DMSP-20 of 200 mm on a 20 mm pulley, eps_0 = 12.5 %, J = 0.02 kg m^2 (a 0.3 m
    /// link), no gravity load.
    pub fn dmsp_20() -> Self {
        MusclePair {
            muscle: Muscle::dmsp(20, 0.2).expect("DMSP-20"),
            pulley_radius: 0.02,
            pre_contraction: 0.125,
            inertia: 0.02,
            damping: 0.5,
            gravity_mass: 0.0,
            gravity_arm: 0.3,
            load_torque: 0.0,
            stop_stiffness: 2.0e3,
            stop_damping: 0.3,
            servo: PairServo::default(),
        }
    }

    /// The joint's stops at +-theta_lim.
    pub fn stop(&self) -> Stop {
        let m = &self.muscle;
        let lim = self
            .pre_contraction
            .min(m.max_contraction - self.pre_contraction)
            * m.length
            / self.pulley_radius;
        Stop {
            lo: -lim,
            hi: lim,
            stiffness: self.stop_stiffness,
            damping: self.stop_damping,
        }
    }

    /// Contractions and their rates (flexor, extensor) at theta, theta'.
    fn contractions(&self, theta: f64, omega: f64) -> [(f64, f64); 2] {
        let s = self.pulley_radius / self.muscle.length;
        [
            (self.pre_contraction + s * theta, s * omega),
            (self.pre_contraction - s * theta, -s * omega),
        ]
    }

    /// Chamber A of each valve: the flexor's and the extensor's volume.
    pub fn geometry(&self, theta: f64, omega: f64) -> [Geometry; 2] {
        self.contractions(theta, omega)
            .map(|(e, ed)| self.muscle.geometry(e, ed))
    }

    /// The muscles' tensions (flexor, extensor), N.
    pub fn tensions(&self, theta: f64, p_f: f64, p_e: f64) -> [f64; 2] {
        let [(ef, _), (ee, _)] = self.contractions(theta, 0.0);
        [self.muscle.force(p_f, ef), self.muscle.force(p_e, ee)]
    }

    /// Net muscle torque, N m.
    pub fn torque(&self, theta: f64, p_f: f64, p_e: f64) -> f64 {
        let [f, e] = self.tensions(theta, p_f, p_e);
        self.pulley_radius * (f - e)
    }

    /// The torque per Pa of pressure difference (flexor up, extensor down) about the
    /// co-contraction pressure `p0` at theta, N m/Pa (a central difference over
    /// [`TORQUE_GAIN_STEP`]; exact while the muscles' force is linear in pressure).
    pub fn torque_gain(&self, theta: f64, p0: f64) -> f64 {
        let h = 0.5 * TORQUE_GAIN_STEP;
        let up = self.torque(theta, p0 + h, p0 - h);
        let down = self.torque(theta, p0 - h, p0 + h);
        (up - down) / (2.0 * TORQUE_GAIN_STEP)
    }

    /// Gravity's torque, N m (about the hanging position).
    pub fn gravity_torque(&self, theta: f64) -> f64 {
        self.gravity_mass * G * self.gravity_arm * theta.sin()
    }

    /// theta'' at theta, omega and the two muscle pressures.
    pub fn acceleration(&self, theta: f64, omega: f64, p_f: f64, p_e: f64) -> f64 {
        let tau = self.torque(theta, p_f, p_e)
            - self.damping * omega
            - self.gravity_torque(theta)
            - self.load_torque
            + self.stop().force(theta, omega);
        tau / self.inertia
    }

    /// Range check of the joint's own fields: (name, value, min, max).
    pub fn ranges(&self) -> [(&'static str, f64, f64, f64); 13] {
        [
            ("pulley_radius", self.pulley_radius, 1e-3, 1.0),
            (
                "pre_contraction",
                self.pre_contraction,
                0.0,
                self.muscle.max_contraction,
            ),
            ("inertia", self.inertia, 1e-6, 1e3),
            ("joint_damping", self.damping, 0.0, 1e4),
            ("gravity_mass", self.gravity_mass, 0.0, 1e3),
            ("gravity_arm", self.gravity_arm, 0.0, 10.0),
            ("load_torque", self.load_torque, -1e5, 1e5),
            ("stop_stiffness", self.stop_stiffness, 1.0, 1e9),
            ("stop_damping", self.stop_damping, 0.0, 100.0),
            ("co_pressure", self.servo.co_pressure, 1.0e4, 1.2e6),
            ("position_gain", self.servo.position_gain, 0.0, 1e6),
            ("velocity_gain", self.servo.velocity_gain, 0.0, 1e5),
            ("integral_gain", self.servo.integral_gain, 0.0, 1e8),
        ]
    }
}
