//! Gas properties of air and the thermodynamic process of a chamber.
//!
//! Units: Pa (absolute), K, kg, m^3, s.
//!
//! # Constants and the paper's 0.039
//! Eq. (5) writes the critical (choked) mass flow of a throttle as
//! `G* = 0.039 * mu * b * p_a / sqrt(theta_a) * x`. For an ideal gas through an isentropic nozzle
//! the constant is
//!
//! ```text
//! C = sqrt( kappa / R * (2 / (kappa + 1))^((kappa + 1) / (kappa - 1)) )   [s sqrt(K) / m]
//! ```
//!
//! which for air (kappa = 1.4, R = 287.05 J/(kg K)) is 0.040415, not 0.039. **Decision:** we
//! compute `C` from `kappa` and `R` ([`CRITICAL_FLOW_CONSTANT`]); the paper's 3.5 % lower value
//! is a discharge loss and belongs in the flow coefficient mu, which every preset calibrates
//! against the catalogue anyway (the paper's 0.039 equals 0.0404 * 0.965).
//!
//! # Normal conditions
//! Standard volume flow is at DIN 1343 normal conditions, 273.15 K and 101325 Pa (what the
//! Festo catalogue quotes). ISO 6358 sonic conductances refer to ISO 8778 (ANR): 293.15 K,
//! 100 kPa, density 1.185 kg/m^3.

use strum::{Display, EnumString, IntoStaticStr, VariantNames};

/// Specific gas constant of dry air, J/(kg K). (The paper calls it the "universal gas
/// constant"; using the universal 8.314 J/(mol K) in its place is what produces the paper's
/// 5.88e-3 in eq. (12), see [`super::spool`].)
pub const R_AIR: f64 = 287.05;
/// Ratio of specific heats of air.
pub const KAPPA: f64 = 1.4;

/// Critical-flow constant of eq. (5) for an ideal gas with [`KAPPA`] and [`R_AIR`],
/// s sqrt(K)/m: 0.040415 (the paper prints 0.039).
pub const CRITICAL_FLOW_CONSTANT: f64 = 0.040_414_899_585_753_28;

/// Computes the critical-flow constant for any ideal gas (used to check the constant above).
pub fn critical_flow_constant(kappa: f64, r: f64) -> f64 {
    (kappa / r * (2.0 / (kappa + 1.0)).powf((kappa + 1.0) / (kappa - 1.0))).sqrt()
}

/// Critical pressure ratio of an ideal isentropic nozzle, (2/(kappa+1))^(kappa/(kappa-1)):
/// 0.528 for air, the paper's switch point in eq. (4).
pub fn isentropic_critical_ratio(kappa: f64) -> f64 {
    (2.0 / (kappa + 1.0)).powf(kappa / (kappa - 1.0))
}

/// DIN 1343 normal pressure, Pa.
pub const P_NORMAL: f64 = 101_325.0;
/// DIN 1343 normal temperature, K.
pub const T_NORMAL: f64 = 273.15;
/// Density of air at DIN 1343 normal conditions, kg/m^3.
pub const RHO_NORMAL: f64 = P_NORMAL / (R_AIR * T_NORMAL);
/// ISO 8778 (ANR) reference temperature of ISO 6358, K.
pub const T_ANR: f64 = 293.15;
/// ISO 8778 (ANR) reference density of ISO 6358, kg/m^3.
pub const RHO_ANR: f64 = 1.185;
/// Atmospheric pressure used to convert gauge figures of the catalogue, Pa.
pub const P_ATM: f64 = P_NORMAL;

/// Mass flow, kg/s, to standard volume flow at DIN 1343, l/min.
pub fn standard_l_min(mass_flow: f64) -> f64 {
    mass_flow / RHO_NORMAL * 60_000.0
}

/// Thermodynamic process of the gas in a chamber.
#[derive(Debug, Clone, Copy, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, Display)]
#[strum(serialize_all = "snake_case")]
pub enum ThermoProcess {
    /// Temperature stays at the ambient temperature (the paper's assumption).
    Isothermal,
    /// Energy balance of the open system with the enthalpy of the inflowing gas; wall heat
    /// only through `heat_transfer` (0: none).
    Adiabatic,
    /// Open-system polytropic form (Richer-Hurmuzlu) with the exponent `polytropic_exponent`
    /// in place of kappa (1 <= n <= kappa; n = kappa is the adiabatic balance), see
    /// [`super::chamber`].
    Polytropic,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn critical_constant_is_the_ideal_gas_value_not_0_039() {
        let c = critical_flow_constant(KAPPA, R_AIR);
        assert!((c - CRITICAL_FLOW_CONSTANT).abs() < 1e-12, "{c}");
        assert!((c - 0.0404).abs() < 5e-5);
        assert!((isentropic_critical_ratio(KAPPA) - 0.528).abs() < 5e-4);
    }
}
