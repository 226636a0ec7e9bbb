//! A valve's pressure loop (a proportional pressure regulator, Festo VPPM class): the valve's
//! voltage from the error of chamber A's pressure.
//!
//! Units: Pa absolute, V, s, m^3.
//!
//! ```text
//! e  = p_set - p_A                          p_A measured at the end of the last tick
//! s  = V_A / V_ref                          chamber A's volume now over V_ref = 50 cm^3
//! u  = s K_p e + I,   I <- I + s K_i e dt   dt = 1 / rate_hz (integral: see below)
//! U  = 5 V + u + U_db tanh(u / (0.1 U_db))  clamped to 0 .. 10 V
//! ```
//!
//! Above 5 V the spool opens supply -> A, below it A -> exhaust (a two-chamber valve fills B
//! as it empties A: the loop holds A).
//!
//! # Dead band
//! `U_db` (`deadband_compensation`) steps over the spool's overlap: the presets' 10 % overlap
//! is +-0.5 V about the centre, where only the sealing clearance's leakage answers the loop
//! (the default valve's static characteristic, [`crate::model::analysis::valve_mass_flow`],
//! 7 -> 5 bar: 4e-5 kg/s at 5.1 V, 4.5e-4 kg/s at 5.5 V, then about 5e-3 kg/s per volt). The
//! step is a tanh reaching `U_db` once `|u|` passes a fifth of it, so the loop does not chatter
//! about the centre; without it (`deadband_compensation` 0) the 2 -> 5 bar step below creeps
//! over its last kPa for 390 ms.
//!
//! # Integral
//! The closed-centre valve is itself an integrator (flow -> pressure), so the proportional term
//! settles; what it leaves is the centre's leakage (a closed chamber between 7 and 1 bar rests
//! where the edges' leaks balance, a few kPa off). The integral takes that out: it runs only
//! while `|u|` is within 0.1 V (integral separation: a large step is the proportional term's)
//! and not while the output is at a limit it would push further (no wind-up).
//!
//! # Gains
//! The plant is the chamber, `dp/dt = R T / V_A G (U - U_0)` (isothermal; `G` the flow gain
//! past the dead band, about 5e-3 kg/(s V)), behind the spool's own position loop (about
//! 100 Hz) and one tick of dead time. The proportional loop's rate is
//! `w = s K_p G R T / V_A = K_p G R T / V_ref`: scaling the gain with the volume keeps it the
//! same in any chamber (a muscle's changes as it contracts). `K_p` = 1.5e-5 V/Pa puts it at
//! about 130 1/s (20 Hz): a 2 -> 5 bar step in 50 cm^3 opens the valve fully for 10 ms and is
//! within 2 kPa after 25 ms with no overshoot; 1.8e-5 V/Pa overshoots 5.5 kPa (the dead time's
//! limit), 1e-5 takes 54 ms. `K_i` = 3e-4 V/(Pa s); 1e-3 is as fast here but overshoots 6 kPa
//! stepping down in a 20 cm^3 chamber. Over 20 to 200 cm^3 and steps of 0.5 to 4.5 bar up and down the worst
//! case is 140 ms to within 2 kPa and 0.6 kPa of overshoot (docs/control.md).

use crate::model::params::ValveParams;
use crate::model::solenoid::CENTRE_VOLTAGE;

/// The tanh scale of the dead-band step, a fraction of the step (module docs).
const SHARPNESS: f64 = 0.1;

/// The integral runs only while the loop's output is within this of the centre, V (module docs).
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
/// and the range kept (module docs); `step` joins the integral `I` only while `|p + I|` is
/// within the integral's zone and does not push the output further past a limit.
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
        assert!(
            (v - 6.5).abs() < 1e-9,
            "past a fifth of the step, all of it: {v}"
        );
        let v = drive(0.02, &mut i, 0.0, 0.5);
        assert!(v > 5.2 && v < 5.25, "a small output, part of the step: {v}");
        assert_eq!(drive(100.0, &mut i, 0.0, 0.5), VOLTAGE_MAX);
        assert_eq!(drive(-100.0, &mut i, 0.0, 0.5), VOLTAGE_MIN);
        assert_eq!(drive(1.0, &mut i, 0.0, 0.0), 6.0);
    }

    #[test]
    fn the_integral_runs_only_near_the_setpoint_and_does_not_wind_up_at_a_limit() {
        let mut i = 0.0;
        drive(1.0, &mut i, 0.1, 0.5);
        assert_eq!(i, 0.0, "far from the setpoint: the proportional term's");
        drive(0.05, &mut i, 0.1, 0.5);
        assert_eq!(i, 0.1, "near it: the integral runs");
        let mut i = 5.0;
        drive(0.05, &mut i, 0.1, 0.5);
        assert_eq!(i, 5.0, "at 10 V: no growth");
        drive(0.05, &mut i, -0.1, 0.5);
        assert_eq!(i, 4.9, "an unwinding step is taken");
    }
}
