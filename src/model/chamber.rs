//! Working chambers: mass balance and pressure of a fixed volume (working plus dead volume).
//!
//! Units: kg, Pa absolute, K, m^3, s. State per chamber: gas mass m and pressure p; the
//! temperature follows as `T = p V / (m R)`.
//!
//! ```text
//! dm/dt = sum_in G - sum_out G
//! isothermal (the paper's assumption):   dp/dt = R T_amb / V * dm/dt
//! polytropic, exponent n:                dp/dt = n R T / V * dm/dt      (p / rho^n = const)
//! adiabatic (energy balance):            dp/dt = kappa R / V * (sum_in T_in G - sum_out T G)
//! ```
//!
//! The inflow temperature T_in is the upstream temperature of the edge (supply temperature for
//! the supply edge, ambient temperature for back-flow from the exhaust). The volume does not move
//! (no piston model: the chamber is a fixed volume, as in the valve's datasheet tests); a runtime
//! change of the volume keeps pressure and temperature and adjusts the mass (the new volume is
//! taken to be filled with the same gas). Departure from the paper: the paper has no chamber;
//! eq. (2) (volume flow) is evaluated at the chamber state.

use super::gas::{ThermoProcess, KAPPA, R_AIR};

/// Chamber coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chamber {
    pub volume: f64,
    pub process: ThermoProcess,
    pub polytropic_exponent: f64,
    pub ambient_temperature: f64,
}

/// One flow into the chamber: mass flow (kg/s, positive into the chamber) and the temperature
/// of the gas if it flows in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inflow {
    pub mass_flow: f64,
    pub temperature: f64,
}

impl Chamber {
    /// Gas temperature, K.
    pub fn temperature(&self, p: f64, m: f64) -> f64 {
        match self.process {
            ThermoProcess::Isothermal => self.ambient_temperature,
            _ if m > 0.0 => p * self.volume / (m * R_AIR),
            _ => self.ambient_temperature,
        }
    }

    /// Mass of gas at pressure p and temperature t, kg.
    pub fn mass(&self, p: f64, t: f64) -> f64 {
        p * self.volume / (R_AIR * t)
    }

    /// (dm/dt, dp/dt) for the current state and the flows.
    pub fn rates(&self, p: f64, m: f64, flows: &[Inflow]) -> (f64, f64) {
        let dm: f64 = flows.iter().map(|f| f.mass_flow).sum();
        let t = self.temperature(p, m);
        let dp = match self.process {
            ThermoProcess::Isothermal => R_AIR * t / self.volume * dm,
            ThermoProcess::Polytropic => self.polytropic_exponent * R_AIR * t / self.volume * dm,
            ThermoProcess::Adiabatic => {
                let h: f64 = flows
                    .iter()
                    .map(|f| f.mass_flow * if f.mass_flow > 0.0 { f.temperature } else { t })
                    .sum();
                KAPPA * R_AIR / self.volume * h
            }
        };
        (dm, dp)
    }

    /// Largest heating factor of the process (T_max / T_in), for the stability bound.
    pub fn exponent(&self) -> f64 {
        match self.process {
            ThermoProcess::Isothermal => 1.0,
            ThermoProcess::Polytropic => self.polytropic_exponent,
            ThermoProcess::Adiabatic => KAPPA,
        }
    }
}
