//! The physics core: solenoid, spool, flow, chambers, gas. Pure, deterministic and
//! allocation-free per step (no clocks, I/O, logging or async in here).
//!
//! One module per physical part, each opening with its equations (paper numbering), units,
//! assumptions and departures from the paper:
//! - [`solenoid`]: eq. (1), the electromagnetic lag.
//! - [`spool`]: eqs. (8)-(14), mass, stiffness, friction, gas-dynamic forces, end stops.
//! - [`drive`]: eq. (8)'s drive: the paper's open loop or the MPYE's position loop.
//! - [`orifice`]: eqs. (3)-(7), the three flow models of a metering edge, overlap, leakage.
//! - [`chamber`]: mass and energy balance of the working chambers (fixed or moving volume,
//!   wall heat).
//! - [`actuator`]: what the valve drives: fixed chambers (default), a cylinder, a fluidic
//!   muscle, a muscle pair on a joint; [`actuator::Actuated`] integrates valve(s) and actuator
//!   in one RK4 step; [`actuator::table`]: the actuators and their parameters by name.
//! - [`control`]: the loops real axes close in the device: a valve's pressure loop, a joint's
//!   position servo; [`trajectory`]: a joint trajectory sampled into position targets.
//! - [`spec`]: a bank's description (valves, joints), validated once by one set of rules;
//!   [`bank`]: the bank of plants that the node, `simulate` and replay all step.
//! - [`gas`]: air properties, the critical-flow constant, normal conditions.
//! - [`valve`]: the assembled 5/3 valve and its RK4 integration; [`analysis`]: Table 1,
//!   flow curves and catalogue figures; [`linear`]: the model linearised at an operating
//!   point (nalgebra): poles, spool mode, frequency response; [`params`] / [`presets`]: the parameter registry;
//!   [`root`]: the bracketed root finder of the series flow model.
//!
//! Shells use:
//! - [`ValveParams`]: typed, validated parameter set; [`ValveParams::preset`], `get`/`set`/
//!   `set_str` by name, `values()`, [`param_specs`] for the name/unit/range/description/
//!   runtime-mutability registry, [`PRESETS`].
//! - [`Valve`]: `new(params)`, `command(setpoint_v) -> CommandOutcome` (event: takes effect at
//!   the next step), `step() -> Output` (one output tick of `1/rate_hz`, `substeps` RK4 steps),
//!   `reset()`, `update_params(params)` for runtime changes.
//! - [`Output`]: everything published, plain `f64`/`u64` fields.

/// Version of the model's numerics: same inputs give the same bits out within one version.
/// Bump it whenever a change alters any output bit (the golden determinism hashes in
/// `tests/` pin it); every recording's metadata carries it, and `replay` reports it.
pub const MODEL_VERSION: u32 = 2;

pub mod actuator;
pub mod analysis;
pub mod bank;
pub mod chamber;
pub mod control;
pub mod drive;
pub mod gas;
pub mod linear;
pub mod orifice;
pub mod params;
pub mod presets;
pub mod root;
#[cfg(test)]
mod series_reference;
pub mod solenoid;
pub mod spec;
pub mod spool;
pub mod trajectory;
pub mod valve;

pub use actuator::{Actuated, ActuatedOutput, Actuator, ActuatorError, JointState, Motion};
pub use bank::{Bank, BankError, BankState, Change, Events, StateError};
pub use control::{ControlMode, JointTarget, SetpointOutcome};
pub use gas::ThermoProcess;
pub use orifice::FlowRegime;
pub use params::{
    param_spec, param_specs, ConfigError, FlowForceModel, FlowModel, FrictionModel, ParamKind,
    ParamSpec, ParamValue, PortShape, SpoolDrive, ValveParams,
};
pub use presets::{catalogue, Catalogue, DEFAULT_PRESET, FESTO_FLOW_CHARACTERISTIC, PRESETS};
pub use solenoid::CENTRE_VOLTAGE;
pub use spec::{BankSpec, JointDraft, JointSpec, SpecError, ValveSpec, MAX_VALVES};
pub use valve::{
    check_stability, CommandOutcome, Output, Valve, ValveState, STATE_LEN, STATE_WORDS,
};
