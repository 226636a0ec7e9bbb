//! The loops that real pneumatic axes close in the device, run by the bank every output tick
//! before the plants step:
//! - [`pressure`]: a proportional pressure regulator (Festo VPPM class): the valve holds its
//!   chamber A at a setpoint, Pa absolute.
//! - [`servo`]: a servo-pneumatic positioning controller (Festo CMAX / SPC class) of a joint:
//!   a cylinder's piston or a muscle pair's angle at a target.
//!
//! # Modes
//! Each valve has the parameter `control` ([`ControlMode`]): `voltage` (the default: the
//! valve takes its setpoint in volts, nothing here runs), `pressure` (its pressure loop sets
//! the voltage from a pressure setpoint, [`crate::model::Bank::set_pressure`]) or `position`
//! (the servo of the joint it drives sets it, from the joint's target,
//! [`crate::model::Bank::set_target`]). The valves of one joint are all in `position` mode or
//! none is ([`crate::model::BankSpec::new`] checks it). A muscle pair's servo works through its
//! valves' pressure loops (the pair's angle through the pressure difference of its muscles,
//! about a co-contraction pressure), a cylinder's servo sets its valve's voltage directly.
//!
//! # Timing and feedback
//! A loop runs once per output tick on what the bank measured at the end of the tick before
//! (its chamber pressures and the joint's position and velocity, read through ideal sensors),
//! and its voltage is the valve's setpoint for the tick that follows: a sampled controller with
//! one tick of dead time, as a device's firmware is. Deterministic and allocation-free.
//!
//! At start and after a reset a pressure loop holds the exhaust pressure (the chamber's
//! pressure at rest) and a servo the joint's rest position, until a setpoint arrives.

pub mod pressure;
pub mod servo;

use strum::IntoStaticStr;

pub use super::params::ControlMode;

/// A position-mode joint's target: position (m or rad), with velocity (m/s or rad/s) and effort
/// (N or N m) as feed-forward (0: none).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTarget {
    pub position: f64,
    pub velocity: f64,
    pub effort: f64,
}

/// What became of a pressure setpoint or a joint target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, IntoStaticStr)]
#[strum(serialize_all = "snake_case")]
pub enum SetpointOutcome {
    /// In force from the next step as given.
    Accepted,
    /// In force from the next step, limited to what the valve or joint can reach (a pressure
    /// to [exhaust, supply], a position to the joint's stops).
    Clamped,
    /// Not finite: refused, the setpoint in force stays.
    Rejected,
    /// The valve or joint is not in the mode that takes it: refused.
    WrongMode,
}
