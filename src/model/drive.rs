//! The spool drive: how the solenoid force, the restoring stiffness and the damping act on the
//! spool (`spool_drive`): the paper's open loop, or the MPYE's built-in position loop.
//!
//! Units: m, m/s, N, N s, s.
//!
//! # `open_loop` (the paper, eq. 8)
//! The solenoid force F_c (eq. 1, the lagged `k_em (u - 5 V)`) works against a spring and a
//! viscous friction; the net drive on the spool, before the gas-dynamic force and dry friction, is
//!
//! ```text
//! F_d = F_c - k_sp x - f_fr x'                                         (8)
//! ```
//!
//! A steady force F_gd therefore moves the spool by F_gd / k_sp: with the physical MPYE spool
//! masses and flow forces the spool at 10 V stops 1-8 % short of x_max at 6 -> 5 bar and 4-25 %
//! with choked flow.
//!
//! # `position_loop` (the MPYE's electronics; not in the paper)
//! The MPYE measures the spool position and drives the coil from a position controller with a
//! limited force. Modelled as a PI controller with velocity feedback on the position error,
//! its output clamped to the drive-force limit F_max:
//!
//! ```text
//! x_set = F_c / k_sp                   (= x_max (u - 5 V) / 5 V for k_em = k_sp x_max / 5 V)
//! e_F   = F_c - k_sp x = k_sp (x_set - x)                  force-scaled position error, N
//! D     = e_F + z / T_i - f_fr x'                          controller demand, N
//! F_d   = clamp(D, -F_max, F_max)                          drive force on the spool, N
//! z'    = e_F, except 0 while |D| > F_max and e_F D > 0    integral state z, N s
//! ```
//!
//! Where each gain comes from:
//! * Proportional gain K_p = `spring_stiffness` and velocity feedback K_v = `viscous_friction`:
//!   they are the effective closed-loop stiffness and damping the presets were already
//!   calibrated with (`k_sp = m_v omega_n^2`, `f_fr = 2 zeta m_v omega_n`, see
//!   [`super::presets`]). The loop's small-signal dynamics are therefore the open loop's,
//!   `m_v s^2 + f_fr s + k_sp`, plus the integral term; the spool itself has no spring and
//!   its own viscous friction is lumped into K_v.
//! * Integral time T_i = `loop_integral_time`: the MPYE presets use `T_i = 20 / omega_n`
//!   (28-45 ms), the integral corner at omega_n / 20, so it adds only `atan(0.05) = 2.9 deg`
//!   of phase lag at omega_n: the simulated limit frequency rises by ~2 % and the damping
//!   stays where the catalogue fit put them, while any steady error (flow force, dry
//!   friction) is removed within a few T_i.
//! * Force limit F_max = `drive_force_max`: the MPYE presets use `2 k_sp x_max`, the largest
//!   force the open-loop model ever needed for an in-stroke move (full demand against the
//!   spring at the opposite stop), so a full-stroke sine at the limit frequency is not
//!   slew-limited, and 8x the largest choked flow force (0.25 k_sp x_max), so flow forces are
//!   rejected at every setpoint.
//! * Anti-windup by conditional integration: while the demand is saturated the integral only
//!   moves in the direction that leaves the saturation.
//! * End stops: the loop does not know them. A setpoint at the stop lets the integral wind up
//!   there (e_F = 0 at the stop while z keeps the integral of the approach, pressing the
//!   spool on and delaying the next move); the MPYE presets therefore put the full-scale
//!   setpoint 0.5 % inside the stroke (`k_em = 0.995 k_sp x_max / 5 V`), where a negative
//!   error at the stop unwinds it ([`super::presets`]).
//! * The setpoint path keeps the solenoid lag T_em of eq. (1) (`F_c`): the lag stands for the
//!   setpoint filter and current loop of the electronics; the controller output itself acts
//!   without further lag (a current-controlled coil much faster than the position loop).
//!
//! The integral state z is one more explicit state, integrated with the same RK4 as the rest
//! (0 and unused in `open_loop`, which keeps every open-loop output bit).

use super::params::{SpoolDrive, ValveParams};

/// The drive's coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    pub mode: SpoolDrive,
    /// k_sp (open loop) or the proportional gain K_p (position loop), N/m.
    pub stiffness: f64,
    /// f_fr (open loop) or the velocity feedback K_v (position loop), N s/m.
    pub viscous: f64,
    /// T_i, s (position loop).
    pub integral_time: f64,
    /// F_max, N (position loop).
    pub force_max: f64,
}

impl Drive {
    pub fn new(p: &ValveParams) -> Self {
        Drive {
            mode: p.spool_drive,
            stiffness: p.spring_stiffness,
            viscous: p.viscous_friction,
            integral_time: p.loop_integral_time,
            force_max: p.drive_force_max,
        }
    }

    /// Net drive F_d on the spool at position x, velocity v, setpoint force F_c and integral
    /// state z (before the gas-dynamic force and dry friction), N.
    pub fn net_force(&self, x: f64, v: f64, f_c: f64, z: f64) -> f64 {
        match self.mode {
            SpoolDrive::OpenLoop => f_c - self.stiffness * x - self.viscous * v,
            SpoolDrive::PositionLoop => self
                .demand(x, v, f_c, z)
                .clamp(-self.force_max, self.force_max),
        }
    }

    /// The force the solenoid exerts: F_c (open loop, the spring acts separately) or the
    /// loop's clamped drive force F_d, N.
    pub fn solenoid_force(&self, x: f64, v: f64, f_c: f64, z: f64) -> f64 {
        match self.mode {
            SpoolDrive::OpenLoop => f_c,
            SpoolDrive::PositionLoop => self.net_force(x, v, f_c, z),
        }
    }

    /// dz/dt, N (0 in open loop; conditional integration while saturated).
    pub fn integral_rate(&self, x: f64, v: f64, f_c: f64, z: f64) -> f64 {
        if self.mode == SpoolDrive::OpenLoop {
            return 0.0;
        }
        let error = f_c - self.stiffness * x;
        let d = self.demand(x, v, f_c, z);
        if d.abs() > self.force_max && error * d > 0.0 {
            0.0
        } else {
            error
        }
    }

    /// The controller's unclamped demand D, N.
    fn demand(&self, x: f64, v: f64, f_c: f64, z: f64) -> f64 {
        f_c - self.stiffness * x + z / self.integral_time - self.viscous * v
    }
}
