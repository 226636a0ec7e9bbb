//! Double-acting pneumatic cylinder (Festo DSNU class) on the 5/3 valve's ports A and B.
//!
//! Units: m, m/s, m^2, m^3, Pa absolute, N, kg, s.
//!
//! ```text
//! A_A = pi D^2 / 4,  A_rod = pi d^2 / 4,  A_B = A_A - A_rod
//! V_A = V_0A + A_A y,            dV_A/dt =  A_A y'      (piston side, valve port A)
//! V_B = V_0B + A_B (L - y),      dV_B/dt = -A_B y'      (rod side, valve port B)
//! M y'' = p_A A_A - p_B A_B - p_atm A_rod - F_fric(y') - F_load - F_stop(y, y')
//! F_fric = F_c tanh(y'/v_r) + (F_s - F_c) exp(-(y'/v_s)^2) tanh(y'/v_r) + f_v y'
//! ```
//!
//! y is the piston travel from the retracted stop (0) to the extended stop (stroke L); a
//! setpoint above 5 V opens supply -> A and B -> exhaust and extends the rod. `F_load` is an
//! external force against extension (a parameter, changeable at run time, [`super::Actuated::set_load`]);
//! the rod side's outer face sees the ambient pressure p_atm (with absolute pressures,
//! leaving out `p_atm A_rod` is an 8 N error on the DSNU-25).
//!
//! # Assumptions
//! - Friction: Coulomb `F_c` plus the Stribeck excess `F_s - F_c` decaying with the Stribeck
//!   velocity `v_s`, plus viscous `f_v`; the sign function is regularised with `tanh(y'/v_r)`
//!   (`v_r` = `friction_velocity`) so the right-hand side stays smooth for fixed-step RK4; the
//!   price is creep under a static load below breakaway of `v_r atanh(F / F_s)`. The stability
//!   check requires `h F_s / (M v_r) <= 2.5`.
//! - End stops: [`super::contact`] (penalty contact, Hunt-Crossley damping; the DSNU's
//!   elastic cushioning rings). No pneumatic end cushioning.
//! - Seals do not leak; the piston and the rod are rigid; the wall area for heat transfer is
//!   the barrel of the gas column plus both faces (`2 A + pi D V / A`).
//!
//! # DSNU-25 preset ([`Cylinder::dsnu_25`])
//! Bore 25 mm, rod 10 mm: A_A = 490.9 mm^2, A_B = 412.3 mm^2; theoretical force at 6 bar gauge
//! 294.5 N advancing and 247.4 N retracting (Festo DSNU catalogue: 295 / 247 N). Stroke 100 mm
//! (DSNU-25-100), dead volumes 15 cm^3 per side (port and cushioning space, about 2.5 cm^3,
//! plus 1 m of PUN-6 tubing, 4 mm bore, 12.6 cm^3), moving mass 1 kg (piston and rod about
//! 0.2 kg, plus a payload), friction 12 N Coulomb, 18 N breakaway (about 5 % of the force), 30 N
//! s/m viscous; stops 1e7 N/m with alpha = 0.3 s/m.

use super::contact::Stop;
use crate::model::chamber::Geometry;
use crate::model::control::servo::CylinderServo;

/// Parameters of a double-acting cylinder. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    /// Bore D, m.
    pub bore: f64,
    /// Rod diameter d, m.
    pub rod: f64,
    /// Stroke L, m.
    pub stroke: f64,
    /// Dead volume of the piston side at y = 0 (port, tubing), m^3.
    pub dead_volume_a: f64,
    /// Dead volume of the rod side at y = L (port, tubing), m^3.
    pub dead_volume_b: f64,
    /// Moving mass (piston, rod, payload), kg.
    pub mass: f64,
    /// External force against extension, N.
    pub load_force: f64,
    /// Coulomb friction F_c, N.
    pub coulomb_friction: f64,
    /// Breakaway (static) friction F_s >= F_c, N.
    pub static_friction: f64,
    /// Stribeck velocity v_s, m/s.
    pub stribeck_velocity: f64,
    /// Regularisation velocity v_r of the friction's sign, m/s.
    pub friction_velocity: f64,
    /// Viscous friction f_v, N s/m.
    pub viscous_friction: f64,
    /// End-stop contact stiffness, N/m.
    pub stop_stiffness: f64,
    /// End-stop Hunt-Crossley damping factor, s/m.
    pub stop_damping: f64,
    /// Ambient pressure on the rod's outer face, Pa.
    pub ambient_pressure: f64,
    /// The position servo's gains (used when its valve is in `position` mode).
    pub servo: CylinderServo,
}

impl Cylinder {
    /// The Festo DSNU-25-100 type cylinder (module docs).
    pub fn dsnu_25() -> Self {
        Cylinder {
            bore: 0.025,
            rod: 0.010,
            stroke: 0.100,
            dead_volume_a: 15.0e-6,
            dead_volume_b: 15.0e-6,
            mass: 1.0,
            load_force: 0.0,
            coulomb_friction: 12.0,
            static_friction: 18.0,
            stribeck_velocity: 0.01,
            friction_velocity: 0.002,
            viscous_friction: 30.0,
            stop_stiffness: 1.0e7,
            stop_damping: 0.3,
            ambient_pressure: crate::model::gas::P_ATM,
            servo: CylinderServo::default(),
        }
    }

    /// Piston area A_A, m^2.
    pub fn area_a(&self) -> f64 {
        0.25 * std::f64::consts::PI * self.bore * self.bore
    }

    /// Annulus area A_B = A_A - A_rod, m^2.
    pub fn area_b(&self) -> f64 {
        self.area_a() - self.rod_area()
    }

    /// Rod area, m^2.
    pub fn rod_area(&self) -> f64 {
        0.25 * std::f64::consts::PI * self.rod * self.rod
    }

    /// The end stops at 0 and the stroke.
    pub fn stop(&self) -> Stop {
        Stop {
            lo: 0.0,
            hi: self.stroke,
            stiffness: self.stop_stiffness,
            damping: self.stop_damping,
        }
    }

    /// Chambers A and B at travel y, velocity yd.
    pub fn geometry(&self, y: f64, yd: f64) -> [Geometry; 2] {
        let wall = |area: f64, v: f64| 2.0 * area + std::f64::consts::PI * self.bore * v / area;
        let (aa, ab) = (self.area_a(), self.area_b());
        let va = self.dead_volume_a + aa * y;
        let vb = self.dead_volume_b + ab * (self.stroke - y);
        [
            Geometry {
                volume: va,
                volume_rate: aa * yd,
                wall_area: wall(aa, va),
            },
            Geometry {
                volume: vb,
                volume_rate: -ab * yd,
                wall_area: wall(ab, vb),
            },
        ]
    }

    /// Net pneumatic force on the piston towards extension, N.
    pub fn pressure_force(&self, p_a: f64, p_b: f64) -> f64 {
        p_a * self.area_a() - p_b * self.area_b() - self.ambient_pressure * self.rod_area()
    }

    /// Friction force opposing the velocity yd, N.
    pub fn friction(&self, yd: f64) -> f64 {
        let sign = (yd / self.friction_velocity).tanh();
        let r = yd / self.stribeck_velocity;
        let dry =
            self.coulomb_friction + (self.static_friction - self.coulomb_friction) * (-r * r).exp();
        dry * sign + self.viscous_friction * yd
    }

    /// y'' at travel y, velocity yd and chamber pressures p_A, p_B.
    pub fn acceleration(&self, y: f64, yd: f64, p_a: f64, p_b: f64) -> f64 {
        let f = self.pressure_force(p_a, p_b) - self.friction(yd) - self.load_force
            + self.stop().force(y, yd);
        f / self.mass
    }

    /// Smallest volumes of chambers A and B (at the stops), m^3.
    pub fn min_volumes(&self) -> [f64; 2] {
        [self.dead_volume_a, self.dead_volume_b]
    }

    /// Fastest mechanical mode, 1/s, and the RK4 bound it must meet: the stop contact (2.8)
    /// and the regularised friction (2.5).
    pub fn fastest_modes(&self) -> [(&'static str, f64, f64); 2] {
        [
            (
                "cylinder end stop (stop_stiffness vs. mass)",
                self.stop().rate(self.mass),
                2.8,
            ),
            (
                "cylinder friction (static_friction / friction_velocity vs. mass)",
                self.static_friction.max(self.coulomb_friction)
                    / (self.friction_velocity * self.mass),
                2.5,
            ),
        ]
    }

    /// Range check of every field: (name, value, min, max).
    pub fn ranges(&self) -> [(&'static str, f64, f64, f64); 19] {
        [
            ("bore", self.bore, 1e-3, 1.0),
            ("rod", self.rod, 0.0, 0.99 * self.bore),
            ("stroke", self.stroke, 1e-4, 10.0),
            ("dead_volume_a", self.dead_volume_a, 1e-8, 1.0),
            ("dead_volume_b", self.dead_volume_b, 1e-8, 1.0),
            ("mass", self.mass, 1e-4, 1e4),
            ("load_force", self.load_force, -1e6, 1e6),
            ("coulomb_friction", self.coulomb_friction, 0.0, 1e5),
            (
                "static_friction",
                self.static_friction,
                self.coulomb_friction,
                1e5,
            ),
            ("stribeck_velocity", self.stribeck_velocity, 1e-6, 10.0),
            ("friction_velocity", self.friction_velocity, 1e-6, 10.0),
            ("viscous_friction", self.viscous_friction, 0.0, 1e6),
            ("stop_stiffness", self.stop_stiffness, 1e3, 1e10),
            ("stop_damping", self.stop_damping, 0.0, 100.0),
            ("ambient_pressure", self.ambient_pressure, 0.0, 1.2e6),
            ("position_gain", self.servo.position_gain, 0.0, 1e7),
            ("velocity_gain", self.servo.velocity_gain, 0.0, 1e6),
            ("force_gain", self.servo.force_gain, 0.0, 10.0),
            ("integral_gain", self.servo.integral_gain, 0.0, 1e9),
        ]
    }
}
