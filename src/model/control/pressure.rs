//! A valve's pressure loop (a proportional pressure regulator, Festo VPPM class): the valve's
//! voltage from the error of chamber A's pressure.
//!
//! Units: Pa absolute, V, s.
//!
//! ```text
//! e  = p_set - p_A                                    (p_A measured at the end of the last tick)
//! u  = K_p e + I,        I <- I + K_i e dt            (dt = 1 / rate_hz; I only while u is inside
//!                                                      the valve's range, or if e unwinds it)
//! U  = 5 V + u + U_db tanh(u / U_db)                  clamped to 0 .. 10 V
//! ```
//!
//! Above 5 V the spool opens supply -> A, below it A -> exhaust (a two-chamber valve fills B
//! as it empties A: the loop holds A). `U_db` (`deadband_compensation`) steps over the spool's
//! overlap: the preset's 10 % overlap is a dead band of +-0.5 V about the centre, in which no
//! flow answers the loop; the tanh makes the step smooth, reaching it when the proportional
//! term does, so the loop does not chatter about the centre. The integral takes out what the
//! centre's leakage would leave (a closed chamber between 7 and 1 bar settles where the two
//! edges' leaks balance, not at the setpoint).
//!
//! # Gains
//! The loop is a sampled integrator: the chamber integrates the valve's mass flow,
//! `dp/dt = n R T / V G u` with the flow gain `G` (kg/(s V)) from the linearised valve
//! ([`crate::model::linear`]: about 1.6e-3 kg/(s V) for the default 1/8 valve at 4 bar, the
//! spool past its overlap). `K_p` sets the crossover `w_c = K_p n R T G / V`; the spool's own
//! loop (about 100 Hz) and one tick of dead time bound it. The default `K_p` = 2e-5 V/Pa puts
//! `w_c` at about 2 pi 25 Hz in 50 cm3 (a 3 bar step opens the valve fully and settles in
//! 25-35 ms); `K_i` = 2e-4 V/(Pa s) (a tenth of a decade below `w_c`) removes the leakage
//! offset in about 0.1 s.

use crate::model::params::ValveParams;
use crate::model::solenoid::CENTRE_VOLTAGE;

/// The fraction of the dead band over which its compensation rises (tanh scale).
const SHARPNESS: f64 = 0.1;

/// The integral runs only while the proportional term is within the dead band or this, V
/// (integral separation: a large step is the proportional term's, the integral's job is the
/// small offset that remains).
const INTEGRAL_ZONE: f64 = 0.1;

/// The valve's voltage range, V.
const VOLTAGE_MIN: f64 = 0.0;
const VOLTAGE_MAX: f64 = 10.0;

/// The volume at which the gains are the parameters', m^3 (module docs).
pub const REFERENCE_VOLUME: f64 = 50.0e-6;

/// The presets' K_p, V/Pa (module docs).
pub const DEFAULT_GAIN: f64 = 1.5e-5;
/// The presets' K_i, V/(Pa s).
pub const DEFAULT_INTEGRAL_GAIN: f64 = 3.0e-4;

/// A pressure loop's gains (the valve's parameters `pressure_gain`, `pressure_integral_gain`,
/// `deadband_compensation`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureLoop {
    /// K_p, V/Pa.
    pub gain: f64,
    /// K_i, V/(Pa s).
    pub integral_gain: f64,
    /// U_db, V.
    pub deadband: f64,
}

/// A pressure loop's state: its setpoint and integral.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PressureState {
    /// p_set, Pa absolute.
    pub setpoint: f64,
    /// I, V.
    pub integral: f64,
}

impl PressureLoop {
    /// The loop of a valve with parameters `p`.
    pub fn of(p: &ValveParams) -> Self {
        PressureLoop {
            gain: p.pressure_gain,
            integral_gain: p.pressure_integral_gain,
            deadband: p.deadband_compensation,
        }
    }

    /// The voltage for the next tick at measured pressure `measured` (Pa) in chamber A of
    /// volume `volume` (m^3), advancing the integral by `dt` (s).
    pub fn voltage(&self, s: &mut PressureState, measured: f64, volume: f64, dt: f64) -> f64 {
        let e = s.setpoint - measured;
        let scale = volume / REFERENCE_VOLUME;
        let p = scale * self.gain * e;
        drive(
            p,
            &mut s.integral,
            scale * self.integral_gain * e * dt,
            self.deadband,
        )
    }
}

/// The voltage of a loop's output `p + I` (V about the centre), with the dead band stepped over
/// and the range kept (module docs); `step` joins the integral `I` only if that does not push
/// the output further past a limit (conditional integration, no wind-up).
pub fn drive(p: f64, integral: &mut f64, step: f64, deadband: f64) -> f64 {
    let volts = |u: f64| {
        let db = if deadband > 0.0 {
            deadband * (u / (SHARPNESS * deadband)).tanh()
        } else {
            0.0
        };
        CENTRE_VOLTAGE + u + db
    };
    let next = *integral + step;
    let v = volts(p + next);
    let outside = !(VOLTAGE_MIN..=VOLTAGE_MAX).contains(&v);
    let near = p.abs() <= INTEGRAL_ZONE;
    if near && (!outside || (step > 0.0) != (v > VOLTAGE_MAX)) {
        *integral = next;
    }
    volts(p + *integral).clamp(VOLTAGE_MIN, VOLTAGE_MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_output_steps_over_the_dead_band_and_stays_in_range() {
        let mut i = 0.0;
        assert_eq!(drive(0.0, &mut i, 0.0, 0.5), CENTRE_VOLTAGE);
        let v = drive(1.0, &mut i, 0.0, 0.5);
        assert!(v > 6.45 && v < 6.5, "{v}");
        assert_eq!(drive(100.0, &mut i, 0.0, 0.5), VOLTAGE_MAX);
        assert_eq!(drive(-100.0, &mut i, 0.0, 0.5), VOLTAGE_MIN);
        assert_eq!(drive(1.0, &mut i, 0.0, 0.0), 6.0);
    }

    #[test]
    fn the_integral_does_not_wind_up_at_a_limit() {
        let mut i = 0.0;
        for _ in 0..1000 {
            drive(10.0, &mut i, 0.1, 0.5);
        }
        assert_eq!(i, 0.0, "saturated high: no growth");
        drive(10.0, &mut i, -0.1, 0.5);
        assert_eq!(i, -0.1, "an unwinding step is taken");
    }
}
