//! Fluidic muscle (Festo DMSP class): Tondu-Lopez static force, volume by virtual work, and a
//! single muscle lifting a load on one valve's port A.
//!
//! Units: m, m^2, m^3, Pa absolute, N, kg, s; contraction eps = (L0 - L) / L0, dimensionless.
//!
//! ```text
//! F(p, eps)   = pi r0^2 (p - p_atm) [a (1 - k eps)^2 - b],  a = 3 / tan^2 alpha0, b = 1 / sin^2 alpha0
//! dV/deps     = L0 pi r0^2 [a (1 - k eps)^2 - b]            (virtual work: F = -(p - p_atm) dV/dL)
//! V(eps)      = V_dead + pi r0^2 L0 [1 + a (1 - (1 - k eps)^3) / (3 k) - b eps]
//! ```
//!
//! # Why Tondu-Lopez, fitted to the catalogue
//! Tondu and Lopez (IEEE Control Systems 20(2), 2000) give the McKibben force from the braid
//! geometry (initial braid angle alpha0, initial radius r0) with one correction factor k for
//! the end effects; the same geometry gives the volume, so force and volume are consistent by
//! virtual work, which the chamber's p dV term needs for a correct energy balance. Pure
//! geometry (k = 1) cannot meet the DMSP catalogue: with r0 = 10 mm and 25 % maximum
//! contraction (alpha0 = 39.7 deg) it gives 360 N at eps = 0 and 6 bar, not 1500 N. Chou and
//! Hannaford's model is the k = 1 case; a polynomial fit to the catalogue curve has no volume.
//! So alpha0 and k are fitted to the catalogue's two figures ([`Muscle::from_catalogue`]):
//!
//! ```text
//! F_max = pi r0^2 dp_6bar (a - b)   ->  tan^2 alpha0 = 2 / (1 + F_max / (pi r0^2 dp_6bar))
//! F(eps_max) = 0                    ->  k = (1 - sqrt(b / a)) / eps_max
//! ```
//!
//! DMSP-20 (r0 = 10 mm, 1500 N, 25 %): alpha0 = 25.3 deg, k = 1.446 (the review's values);
//! DMSP-10 (r0 = 5 mm, 630 N): alpha0 = 20.5 deg; DMSP-40 (r0 = 20 mm, 6000 N): 25.3 deg. The
//! volume swept over the stroke is 0.92 pi r0^2 L0.
//!
//! # Assumptions
//! - Tension only: below ambient pressure, or contracted beyond eps_max, the muscle is slack
//!   (F = 0, and the volume stays at V(eps_max) beyond eps_max, so virtual work still holds).
//! - No hysteresis (real muscles have some, from braid friction); no elasticity of the bladder
//!   at eps < 0 beyond the formula (the end stop at eps = 0 carries an overstretch).
//! - Wall area for heat transfer: the bladder's 2 pi r0 L0. V_dead: the end fittings and the
//!   tubing (default 10 cm^3).
//! - The single muscle (`MuscleLoad`) moves a mass M against a load force F_load (the weight
//!   of a hanging load included):
//!   `M z'' = F(p, z / L0) - (F_load + k_load z) - c z' + F_stop`, z = L0 eps in
//!   [0, eps_max L0]. `k_load` (default 0) is a spring on the load: a return spring preloaded
//!   with `F_load` at the nominal length, whose force grows as the muscle contracts (the usual
//!   way a single-acting muscle is brought back). Its mode, sqrt(k_load / M), is bounded by
//!   the range (k_load <= 1e6 N/m, the end stops' stiffness), so the stops' stability check
//!   covers it.

use super::contact::Stop;
use crate::model::chamber::Geometry;
use crate::model::gas::P_ATM;

/// Gauge pressure of the catalogue's force figures, Pa.
pub const CATALOGUE_GAUGE: f64 = 6.0e5;

/// A fluidic muscle's static model. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Muscle {
    /// Inner radius r0 at eps = 0, m.
    pub radius: f64,
    /// Nominal length L0, m.
    pub length: f64,
    /// Fitted initial braid angle alpha0, rad.
    pub braid_angle: f64,
    /// Fitted end-effect factor k.
    pub k: f64,
    /// Maximum contraction eps_max (F = 0 there).
    pub max_contraction: f64,
    /// Dead volume (fittings, tubing), m^3.
    pub dead_volume: f64,
    /// Ambient pressure, Pa.
    pub ambient_pressure: f64,
}

impl Muscle {
    /// Fits alpha0 and k to the catalogue: `force` at eps = 0 and 6 bar gauge, no force at
    /// `max_contraction` (module docs).
    pub fn from_catalogue(radius: f64, length: f64, force: f64, max_contraction: f64) -> Self {
        let base = std::f64::consts::PI * radius * radius * CATALOGUE_GAUGE;
        let tan2 = 2.0 / (1.0 + force / base);
        let braid_angle = tan2.sqrt().atan();
        let (a, b) = (3.0 / tan2, 1.0 / braid_angle.sin().powi(2));
        Muscle {
            radius,
            length,
            braid_angle,
            k: (1.0 - (b / a).sqrt()) / max_contraction,
            max_contraction,
            dead_volume: 10.0e-6,
            ambient_pressure: P_ATM,
        }
    }

    /// DMSP-10 (630 N), DMSP-20 (1500 N), DMSP-40 (6000 N) of nominal length `length`.
    pub fn dmsp(size: u32, length: f64) -> Option<Self> {
        let (radius, force) = match size {
            10 => (0.005, 630.0),
            20 => (0.010, 1500.0),
            40 => (0.020, 6000.0),
            _ => return None,
        };
        Some(Self::from_catalogue(radius, length, force, 0.25))
    }

    fn coefficients(&self) -> (f64, f64) {
        let t = self.braid_angle.tan();
        (3.0 / (t * t), 1.0 / self.braid_angle.sin().powi(2))
    }

    fn base_area(&self) -> f64 {
        std::f64::consts::PI * self.radius * self.radius
    }

    /// `a (1 - k eps)^2 - b`, zero from eps_max on (slack).
    fn bracket(&self, eps: f64) -> f64 {
        if eps >= self.max_contraction {
            return 0.0;
        }
        let (a, b) = self.coefficients();
        let s = 1.0 - self.k * eps;
        (a * s * s - b).max(0.0)
    }

    /// Tension at absolute pressure p and contraction eps, N (>= 0).
    pub fn force(&self, p: f64, eps: f64) -> f64 {
        (self.base_area() * (p - self.ambient_pressure) * self.bracket(eps)).max(0.0)
    }

    /// dV/deps, m^3.
    pub fn volume_slope(&self, eps: f64) -> f64 {
        self.length * self.base_area() * self.bracket(eps)
    }

    /// Volume at contraction eps, m^3.
    pub fn volume(&self, eps: f64) -> f64 {
        let e = eps.min(self.max_contraction);
        let (a, b) = self.coefficients();
        let s = 1.0 - self.k * e;
        let shape = 1.0 + a * (1.0 - s * s * s) / (3.0 * self.k) - b * e;
        self.dead_volume + self.base_area() * self.length * shape
    }

    /// The chamber at contraction eps and contraction rate eps_d (1/s).
    pub fn geometry(&self, eps: f64, eps_d: f64) -> Geometry {
        Geometry {
            volume: self.volume(eps),
            volume_rate: self.volume_slope(eps) * eps_d,
            wall_area: 2.0 * std::f64::consts::PI * self.radius * self.length,
        }
    }

    /// Range check of every field: (name, value, min, max).
    pub fn ranges(&self) -> [(&'static str, f64, f64, f64); 7] {
        [
            ("muscle_radius", self.radius, 1e-3, 0.1),
            ("muscle_length", self.length, 0.01, 10.0),
            ("braid_angle", self.braid_angle, 0.05, 0.95),
            ("muscle_k", self.k, 0.1, 3.0),
            ("max_contraction", self.max_contraction, 0.05, 0.4),
            ("muscle_dead_volume", self.dead_volume, 1e-8, 1.0),
            ("ambient_pressure", self.ambient_pressure, 0.0, 1.2e6),
        ]
    }
}

/// One muscle on a valve's port A lifting a mass against a load force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleLoad {
    pub muscle: Muscle,
    /// Moving mass, kg.
    pub mass: f64,
    /// Load force against contraction (weight included) at z = 0, N.
    pub load_force: f64,
    /// Stiffness of a spring on the load: the load force grows by `load_stiffness * z`, N/m.
    pub load_stiffness: f64,
    /// Viscous damping, N s/m.
    pub damping: f64,
    /// Stop stiffness (at eps = 0 and eps_max), N/m.
    pub stop_stiffness: f64,
    /// Stop Hunt-Crossley damping, s/m.
    pub stop_damping: f64,
}

impl MuscleLoad {
    /// A DMSP-20 of 200 mm moving 5 kg against a 200 N load (weight included).
    pub fn dmsp_20() -> Self {
        Self::dmsp(20).expect("DMSP-20")
    }

    /// A DMSP-`size` (10, 20, 40; [`Muscle::dmsp`]) of 200 mm moving 5 kg against a 200 N
    /// load (weight included).
    pub fn dmsp(size: u32) -> Option<Self> {
        Some(MuscleLoad {
            muscle: Muscle::dmsp(size, 0.2)?,
            mass: 5.0,
            load_force: 200.0,
            load_stiffness: 0.0,
            damping: 50.0,
            stop_stiffness: 1.0e6,
            stop_damping: 0.3,
        })
    }

    /// The stops at z = 0 and z = eps_max L0.
    pub fn stop(&self) -> Stop {
        Stop {
            lo: 0.0,
            hi: self.muscle.max_contraction * self.muscle.length,
            stiffness: self.stop_stiffness,
            damping: self.stop_damping,
        }
    }

    /// The load against contraction at contraction length z, N.
    pub fn load(&self, z: f64) -> f64 {
        self.load_force + self.load_stiffness * z
    }

    /// z'' at contraction length z, rate zd and muscle pressure p.
    pub fn acceleration(&self, z: f64, zd: f64, p: f64) -> f64 {
        let f = self.muscle.force(p, z / self.muscle.length) - self.load(z) - self.damping * zd
            + self.stop().force(z, zd);
        f / self.mass
    }
}
