//! Electromagnetic part, eq. (1): `W_e(s) = k_em / (T_em s + 1)`, setpoint voltage to control
//! force F_c.
//!
//! Units: V, N, s. The MPYE setpoint mapping is built in: 5 V is the closed centre, so the force
//! demand is `k_em (u - 5 V)`; 0-5 V drives the spool negative (A -> exhaust, supply -> B),
//! 5-10 V positive (supply -> A). The voltage reaching this module is already clamped to
//! [0, 10] V by the valve (out-of-range setpoints are clamped and counted, non-finite ones
//! rejected).
//!
//! `T_em = 0` (the paper neglects the lag) is handled without dividing by zero: the force then
//! follows the demand algebraically and the lag state is not integrated. Departure from the
//! paper: none, other than naming the output a force (the paper's W_e output feeds W_m, whose
//! input is F_c, eq. (8)).

/// Setpoint of the closed centre, V.
pub const CENTRE_VOLTAGE: f64 = 5.0;
/// Allowed setpoint range, V.
pub const VOLTAGE_RANGE: (f64, f64) = (0.0, 10.0);

/// The electromagnetic part's coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solenoid {
    pub k_em: f64,
    pub t_em: f64,
}

impl Solenoid {
    /// Steady-state control force for an applied voltage, N.
    pub fn demand(&self, voltage: f64) -> f64 {
        self.k_em * (voltage - CENTRE_VOLTAGE)
    }

    /// dF_c/dt for the current force `force` and applied voltage, N/s (0 when T_em = 0).
    pub fn force_rate(&self, voltage: f64, force: f64) -> f64 {
        if self.t_em > 0.0 {
            (self.demand(voltage) - force) / self.t_em
        } else {
            0.0
        }
    }

    /// The force acting in the spool equation for state `force` (the demand itself if T_em = 0).
    pub fn force(&self, voltage: f64, force: f64) -> f64 {
        if self.t_em > 0.0 {
            force
        } else {
            self.demand(voltage)
        }
    }
}
