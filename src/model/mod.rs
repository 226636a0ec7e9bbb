//! The physics core: solenoid, spool, flow, chambers, gas. Pure and deterministic.
//!
//! PLACEHOLDER API CONTRACT (to be filled in by the model work, issue 2). Shells depend only on:
//! - [`ValveParams`]: typed, validated parameter set; [`ValveParams::preset`], `get`/`set` by name,
//!   [`param_specs`] for the name/unit/range/description/runtime-mutability registry.
//! - [`Valve`]: `new(params)`, `command(setpoint_v) -> CommandOutcome` (event: takes effect at
//!   the next step), `step() -> Output` (one output tick of `1/rate_hz`, `substeps` integrator
//!   steps), `reset()`, `update_params(params)` for runtime changes.
//! - [`Output`]: everything published, plain `f64`/`u64` fields.

pub mod params;
pub mod valve;

pub use params::{param_specs, ConfigError, FlowModel, ParamSpec, ParamValue, ValveParams};
pub use valve::{CommandOutcome, FlowRegime, Output, Valve};
