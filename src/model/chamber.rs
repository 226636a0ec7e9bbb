//! Working chambers: mass and energy balance of an open system whose volume may move (a
//! cylinder's piston, a muscle's bladder) and whose wall exchanges heat.
//!
//! Units: kg, Pa absolute, K, m^3, s, W. State per chamber: gas mass m and pressure p; the
//! temperature follows as `T = p V / (m R)`, the internal energy as `U = c_v m T = p V /
//! (kappa - 1)`, so the pressure is the internal energy per volume and the `(m, p)` state is
//! the `(m, U)` state of the first law, scaled.
//!
//! ```text
//! dm/dt = sum_in G - sum_out G
//! Qdot  = h A_w (T_w - T)                       wall heat, T_w = ambient temperature
//! isothermal (the paper's assumption):  dp/dt = R T_amb / V dm/dt - p Vdot / V
//! adiabatic (first law, open system):   dU/dt = c_p sum_in T_in G - c_p T sum_out G - p Vdot + Qdot
//!     i.e. dp/dt = kappa R / V (sum_in T_in G - T sum_out G) - kappa p Vdot / V + (kappa - 1) Qdot / V
//! polytropic, exponent n (open system): dp/dt = n R / V (sum_in T_in G - T sum_out G) - n p Vdot / V
//!                                              + (kappa - 1) Qdot / V
//! ```
//!
//! The inflow temperature T_in is the upstream temperature of the edge (supply temperature for
//! the supply edge, ambient temperature for back-flow from the exhaust).
//!
//! # The polytropic form (review defect D3)
//! The earlier law `p / rho^n = const` is a closed-system law: applied while gas flows in it
//! heats the chamber without bound (filling 1 -> 7 bar reached 511 K at n = 1.4, where the
//! energy balance gives 388 K). The open-system form above is Richer and Hurmuzlu's (J. Dyn.
//! Sys. Meas. Control 122, 2000, eq. 8) with one exponent for inflow and outflow and the actual
//! inflow and chamber temperatures in place of their supply temperature: n = kappa is exactly
//! the adiabatic energy balance, n = 1 mixes at constant temperature (inflow at T_in drives
//! dT/dt = G / m (n T_in - T), so T stays below n T_in, never above the adiabatic value), and
//! 1 <= n <= kappa now brackets isothermal and adiabatic as intended.
//!
//! # Wall heat transfer (review suggestion S4)
//! `h` is the heat-transfer coefficient `heat_transfer` (W/(m^2 K)), `A_w` the wall area given
//! with the chamber's geometry ([`Geometry`]); the wall stays at the ambient temperature. At
//! fixed volume without flow the temperature relaxes as `dT/dt = (T_w - T) / tau` with
//! `tau = m c_v / (h A_w)`. A fixed chamber is taken as a closed cylinder of equal height and
//! diameter (`A_w = 6 pi r^2` for `V = 2 pi r^3`, [`Chamber::fixed_geometry`]); a moving
//! chamber states its own wall area. `h = 0` (the default) is the adiabatic chamber without
//! any change of its numbers.
//!
//! A runtime change of a fixed volume keeps pressure and temperature and adjusts the mass (the
//! new volume is taken to be filled with the same gas); a moving volume changes only through
//! its geometry. Departure from the paper: the paper has no chamber; eq. (2) (volume flow) is
//! evaluated at the chamber state.

use super::gas::{ThermoProcess, KAPPA, R_AIR};

/// Chamber coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chamber {
    /// Volume of a fixed chamber (working plus dead volume), m^3.
    pub volume: f64,
    pub process: ThermoProcess,
    pub polytropic_exponent: f64,
    pub ambient_temperature: f64,
    /// Wall heat-transfer coefficient h, W/(m^2 K).
    pub heat_transfer: f64,
}

/// The instantaneous geometry of a chamber: volume (m^3), its rate (m^3/s) and the wall area
/// that exchanges heat (m^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    pub volume: f64,
    pub volume_rate: f64,
    pub wall_area: f64,
}

/// One flow into the chamber: mass flow (kg/s, positive into the chamber) and the temperature
/// of the gas if it flows in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inflow {
    pub mass_flow: f64,
    pub temperature: f64,
}

/// Wall area of a closed cylinder of volume `v` whose height equals its diameter, m^2.
pub fn compact_wall_area(v: f64) -> f64 {
    let r = (v / (2.0 * std::f64::consts::PI)).cbrt();
    6.0 * std::f64::consts::PI * r * r
}

impl Chamber {
    /// The geometry of the fixed chamber: its volume, at rest, as a compact cylinder.
    pub fn fixed_geometry(&self) -> Geometry {
        Geometry {
            volume: self.volume,
            volume_rate: 0.0,
            wall_area: compact_wall_area(self.volume),
        }
    }

    /// Gas temperature at volume `v`, K.
    pub fn temperature(&self, p: f64, m: f64, v: f64) -> f64 {
        match self.process {
            ThermoProcess::Isothermal => self.ambient_temperature,
            _ if m > 0.0 => p * v / (m * R_AIR),
            _ => self.ambient_temperature,
        }
    }

    /// Mass of gas at pressure p and temperature t in volume `v`, kg.
    pub fn mass(&self, p: f64, t: f64, v: f64) -> f64 {
        p * v / (R_AIR * t)
    }

    /// (dm/dt, dp/dt) for the current state, the flows and the geometry.
    pub fn rates(&self, p: f64, m: f64, flows: &[Inflow], g: &Geometry) -> (f64, f64) {
        let dm: f64 = flows.iter().map(|f| f.mass_flow).sum();
        let v = g.volume;
        let t = self.temperature(p, m, v);
        let n = self.exponent();
        let dp = match self.process {
            ThermoProcess::Isothermal => R_AIR * t / v * dm,
            ThermoProcess::Polytropic | ThermoProcess::Adiabatic => {
                let h: f64 = flows
                    .iter()
                    .map(|f| f.mass_flow * if f.mass_flow > 0.0 { f.temperature } else { t })
                    .sum();
                let q = self.heat_transfer * g.wall_area * (self.ambient_temperature - t);
                n * R_AIR / v * h + (KAPPA - 1.0) / v * q
            }
        };
        (dm, dp - n * p * g.volume_rate / v)
    }

    /// Exponent of the p dV term and the largest heating factor of the process (T_max / T_in),
    /// for the stability bound: 1 isothermal, n polytropic, kappa adiabatic.
    pub fn exponent(&self) -> f64 {
        match self.process {
            ThermoProcess::Isothermal => 1.0,
            ThermoProcess::Polytropic => self.polytropic_exponent,
            ThermoProcess::Adiabatic => KAPPA,
        }
    }
}
