//! Typed, validated valve parameters and the by-name registry used by `--set`, ROS parameters
//! and the MCAP metadata. Each parameter is declared once (`valve_params!` below): its field,
//! registry entry and by-name accessors are generated from that one line.
//!
//! All values are SI (Pa absolute, K, m, kg, s). Every parameter appears in [`param_specs`]
//! with unit, allowed range and whether it may change while the model runs. `set` validates
//! the single value against its spec and the whole set against the cross-field rules; on error
//! nothing changes. Whether a set can be integrated stably at its `rate_hz`/`substeps` is
//! checked by [`super::Valve::new`] / [`super::Valve::update_params`] (see
//! [`super::valve::check_stability`]).
//!
//! The presets (defaults) and their calibration are in [`super::presets`].

use strum::{Display, EnumString, IntoStaticStr, VariantNames};
use thiserror::Error;

use super::gas::{ThermoProcess, KAPPA};

/// Configuration error: always names the field, the value and the allowed range.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    #[error("parameter `{name}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        name: String,
        value: String,
        allowed: String,
    },
    #[error("parameter `{name}`: wrong type: expected {expected}, got {got}")]
    WrongType {
        name: String,
        expected: &'static str,
        got: String,
    },
    #[error("unknown parameter `{0}`")]
    Unknown(String),
    #[error("parameter `{name}`: cannot parse `{value}` as {expected}")]
    Parse {
        name: String,
        value: String,
        expected: String,
    },
    #[error("unknown preset `{0}`: allowed {1}")]
    UnknownPreset(String, String),
    #[error("parameter set cannot be integrated stably: {0}")]
    Unstable(String),
}

/// What sets a valve's voltage: the `control` parameter ([`super::control`]).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, EnumString, IntoStaticStr, VariantNames, Display,
)]
#[strum(serialize_all = "snake_case")]
pub enum ControlMode {
    /// The valve's own setpoint, V.
    #[default]
    Voltage,
    /// Its pressure loop, from a pressure setpoint for chamber A, Pa absolute.
    Pressure,
    /// The position servo of the joint it drives, from the joint's target.
    Position,
}

/// Flow model per metering edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, Display)]
#[strum(serialize_all = "snake_case")]
pub enum FlowModel {
    Simple,
    Series,
    Iso6358,
}

impl FlowModel {
    pub const ALL: [FlowModel; 3] = [FlowModel::Simple, FlowModel::Series, FlowModel::Iso6358];
}

/// Shape of the metering ports in the sleeve (how the uncovered area grows with the opening).
#[derive(Debug, Clone, Copy, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, Display)]
#[strum(serialize_all = "snake_case")]
pub enum PortShape {
    /// A full annulus of width `port_width`: area b s (the paper's eq. 5).
    Annulus,
    /// `port_holes` drilled circular holes of diameter `hole_diameter`: the circular-segment
    /// area of [`super::orifice`].
    RoundHoles,
}

/// Jet velocity of the gas-dynamic force (see [`super::spool`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, Display)]
#[strum(serialize_all = "snake_case")]
pub enum FlowForceModel {
    /// The paper's eq. (12): upstream density and geometric area.
    Paper,
    /// Density and effective area of the vena contracta.
    VenaContracta,
}

/// How the spool is driven (see [`super::drive`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, Display)]
#[strum(serialize_all = "snake_case")]
pub enum SpoolDrive {
    /// The paper's eq. (8): solenoid force against a spring.
    OpenLoop,
    /// The MPYE's position loop: PI with velocity feedback, force-limited.
    PositionLoop,
}

/// Dry friction of the spool (the paper neglects it; it produces the datasheet hysteresis).
#[derive(Debug, Clone, Copy, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, Display)]
#[strum(serialize_all = "snake_case")]
pub enum FrictionModel {
    None,
    /// Coulomb friction while sliding, stiction up to `static_friction` (Karnopp stick zone).
    Karnopp,
    /// Karnopp stick zone with the Stribeck curve while sliding.
    Stribeck,
}

const ON_OFF: &[&str] = &["on", "off"];

/// A parameter value as seen from outside (ROS parameter, `--set`, metadata); serialized as
/// the bare number or string.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum ParamValue {
    F64(f64),
    I64(i64),
    Str(String),
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamValue::F64(v) => write!(f, "{v}"),
            ParamValue::I64(v) => write!(f, "{v}"),
            ParamValue::Str(v) => write!(f, "{v}"),
        }
    }
}

/// The kind and allowed range of a parameter.
#[derive(Debug, Clone, Copy)]
pub enum ParamKind {
    Float { min: f64, max: f64 },
    Int { min: i64, max: i64 },
    Choice(&'static [&'static str]),
}

impl std::fmt::Display for ParamKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamKind::Float { min, max } => write!(f, "[{min:e}, {max:e}]"),
            ParamKind::Int { min, max } => write!(f, "[{min}, {max}] (integer)"),
            ParamKind::Choice(c) => write!(f, "one of {}", c.join(", ")),
        }
    }
}

/// One entry of the registry.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    pub name: &'static str,
    pub unit: &'static str,
    pub kind: ParamKind,
    pub description: &'static str,
    /// Can change while the simulation runs (takes effect at the next tick).
    pub runtime: bool,
}

impl ParamValue {
    /// `float`, `integer` or `string`, as in [`ParamKind::type_name`].
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::F64(_) => "float",
            ParamValue::I64(_) => "integer",
            ParamValue::Str(_) => "string",
        }
    }
}

impl ParamKind {
    /// The type of value this kind takes, as in [`ParamValue::type_name`].
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamKind::Float { .. } => "float",
            ParamKind::Int { .. } => "integer",
            ParamKind::Choice(_) => "string",
        }
    }

    /// Whether `value` is of this kind and in its range (finite for floats).
    fn accepts(&self, value: &ParamValue) -> bool {
        match (self, value) {
            (ParamKind::Float { min, max }, ParamValue::F64(v)) => {
                v.is_finite() && (*min..=*max).contains(v)
            }
            (ParamKind::Int { min, max }, ParamValue::I64(v)) => (*min..=*max).contains(v),
            (ParamKind::Choice(c), ParamValue::Str(s)) => c.contains(&s.as_str()),
            _ => false,
        }
    }
}

impl ParamSpec {
    fn out_of_range(&self, value: &ParamValue) -> ConfigError {
        ConfigError::OutOfRange {
            name: self.name.to_string(),
            value: value.to_string(),
            allowed: self.kind.to_string(),
        }
    }
}

const fn float(min: f64, max: f64) -> ParamKind {
    ParamKind::Float { min, max }
}

const fn int(min: i64, max: i64) -> ParamKind {
    ParamKind::Int { min, max }
}

/// The type of a [`ValveParams`] field, seen by name as a [`ParamValue`].
trait Field: Sized {
    fn to_value(&self) -> ParamValue;
    /// The field value of a by-name value (None if of another type or not a choice).
    fn from_value(value: &ParamValue) -> Option<Self>;
}

/// Number fields: the value of the same type.
macro_rules! number_field {
    ($($t:ty => $variant:ident),*) => {$(
        impl Field for $t {
            fn to_value(&self) -> ParamValue {
                ParamValue::$variant(*self)
            }
            fn from_value(value: &ParamValue) -> Option<Self> {
                match value {
                    ParamValue::$variant(v) => Some(*v),
                    _ => None,
                }
            }
        }
    )*};
}

number_field!(f64 => F64, i64 => I64);

/// A switch, `on` or `off` by name.
impl Field for bool {
    fn to_value(&self) -> ParamValue {
        ParamValue::Str(ON_OFF[usize::from(!*self)].to_string())
    }
    fn from_value(value: &ParamValue) -> Option<Self> {
        match value {
            ParamValue::Str(s) => ON_OFF.iter().position(|c| c == s).map(|i| i == 0),
            _ => None,
        }
    }
}

/// Choice fields: the strum names of the enum.
macro_rules! choice_field {
    ($($t:ty),*) => {$(
        impl Field for $t {
            fn to_value(&self) -> ParamValue {
                ParamValue::Str(<&'static str>::from(*self).to_string())
            }
            fn from_value(value: &ParamValue) -> Option<Self> {
                match value {
                    ParamValue::Str(s) => s.parse().ok(),
                    _ => None,
                }
            }
        }
    )*};
}

choice_field!(
    ControlMode,
    FlowModel,
    ThermoProcess,
    FrictionModel,
    PortShape,
    FlowForceModel,
    SpoolDrive
);

/// Declares every parameter once: `name: type = kind, "unit", runtime, "description";` gives
/// the [`ValveParams`] field (documented with the description), its [`ParamSpec`] in registry
/// order and its by-name accessors. `runtime`: may change while the model runs.
macro_rules! valve_params {
    ($($name:ident: $ty:ty = $kind:expr, $unit:literal, $runtime:literal, $desc:literal;)*) => {
        /// All valve model parameters, SI units. Ranges and units: [`param_specs`]; the
        /// values of a preset: [`ValveParams::preset`].
        #[derive(Debug, Clone, PartialEq)]
        pub struct ValveParams {
            /// Name of the preset the set started from.
            pub preset: String,
            $(#[doc = $desc] pub $name: $ty,)*
        }

        const SPECS: &[ParamSpec] = &[$(ParamSpec {
            name: stringify!($name),
            unit: $unit,
            kind: $kind,
            description: $desc,
            runtime: $runtime,
        },)*];

        impl ValveParams {
            /// The value of field `name` (None: no such parameter).
            fn field(&self, name: &str) -> Option<ParamValue> {
                match name {
                    $(stringify!($name) => Some(self.$name.to_value()),)*
                    _ => None,
                }
            }

            /// Stores `value` in field `name` (None: no such parameter or a value of another
            /// type); no range check.
            fn store(&mut self, name: &str, value: &ParamValue) -> Option<()> {
                match name {
                    $(stringify!($name) => self.$name = Field::from_value(value)?,)*
                    _ => return None,
                }
                Some(())
            }
        }
    };
}

valve_params! {
    flow_model: FlowModel = ParamKind::Choice(FlowModel::VARIANTS), "", false,
        "flow model of every metering edge: simple eq. (3)-(5), series eq. (6)-(7), iso6358 (ISO 6358-1:2013)";
    thermo_process: ThermoProcess = ParamKind::Choice(ThermoProcess::VARIANTS), "", false,
        "thermodynamic process of the chamber gas";
    friction_model: FrictionModel = ParamKind::Choice(FrictionModel::VARIANTS), "", false,
        "dry friction of the spool";
    gas_dynamic_forces: bool = ParamKind::Choice(ON_OFF), "", false,
        "gas-dynamic (flow) forces on the spool, eq. (9)-(13)";
    chambers: i64 = int(1, 2), "", false,
        "working chambers: 1 (port A, B plugged) or 2 (A and B)";
    rate_hz: f64 = float(1.0, 100_000.0), "Hz", false,
        "output tick rate";
    substeps: i64 = int(1, 10_000), "", false,
        "RK4 steps per output tick";
    supply_pressure: f64 = float(1.0e4, 1.2e6), "Pa", true,
        "supply pressure (port 1), absolute";
    exhaust_pressure: f64 = float(1.0e4, 1.2e6), "Pa", true,
        "exhaust pressure (ports 3, 5), absolute, <= supply";
    supply_temperature: f64 = float(200.0, 400.0), "K", true,
        "temperature of the supply air";
    ambient_temperature: f64 = float(200.0, 400.0), "K", true,
        "ambient temperature: isothermal chamber temperature, initial temperature, exhaust air";
    volume_a: f64 = float(1.0e-8, 1.0), "m^3", true,
        "working volume of chamber A";
    volume_b: f64 = float(1.0e-8, 1.0), "m^3", true,
        "working volume of chamber B (2 chambers)";
    dead_volume_a: f64 = float(0.0, 1.0), "m^3", true,
        "dead volume of chamber A (port, tubing)";
    dead_volume_b: f64 = float(0.0, 1.0), "m^3", true,
        "dead volume of chamber B (port, tubing)";
    polytropic_exponent: f64 = float(1.0, KAPPA), "", false,
        "exponent n of the open-system polytropic process (kappa: adiabatic)";
    heat_transfer: f64 = float(0.0, 1.0e4), "W/(m^2 K)", true,
        "wall heat-transfer coefficient h of the adiabatic and polytropic chambers (0: none)";
    k_em: f64 = float(1.0e-6, 1.0e6), "N/V", false,
        "transfer coefficient of the electromagnetic part, eq. (1): force per volt from 5 V";
    t_em: f64 = float(0.0, 1.0), "s", false,
        "time constant of the electromagnetic part, eq. (1); 0 = no lag";
    spool_drive: SpoolDrive = ParamKind::Choice(SpoolDrive::VARIANTS), "", false,
        "spool drive: open_loop (eq. 8, solenoid against the spring) or position_loop (PI + velocity feedback, force-limited)";
    loop_integral_time: f64 = float(1.0e-5, 100.0), "s", false,
        "position_loop: integral time T_i of the position controller";
    drive_force_max: f64 = float(1.0e-6, 1.0e6), "N", false,
        "position_loop: limit of the drive force on the spool";
    spool_mass: f64 = float(1.0e-5, 100.0), "kg", false,
        "(effective) moving mass of the spool m_v, eq. (8)";
    spring_stiffness: f64 = float(1.0e-3, 1.0e9), "N/m", false,
        "(effective) restoring stiffness k_sp, eq. (14); position_loop: the proportional gain";
    viscous_friction: f64 = float(0.0, 1.0e6), "N s/m", false,
        "viscous friction coefficient f_fr, eq. (14); position_loop: the velocity feedback";
    coulomb_friction: f64 = float(0.0, 1.0e3), "N", false,
        "Coulomb (sliding) dry friction force";
    static_friction: f64 = float(0.0, 1.0e3), "N", false,
        "static (breakaway) friction force, >= coulomb_friction";
    stribeck_velocity: f64 = float(1.0e-7, 10.0), "m/s", false,
        "Stribeck velocity of the stribeck friction model";
    stick_velocity: f64 = float(0.0, 1.0), "m/s", false,
        "Karnopp stick-zone half width";
    x_max: f64 = float(1.0e-5, 0.05), "m", false,
        "spool travel from the centre to the end stop";
    overlap: f64 = float(0.0, 0.05), "m", false,
        "overlap of every metering edge at the centre (< x_max)";
    leak_opening: f64 = float(0.0, 1.0e-3), "m", false,
        "equivalent opening of the sealing clearance at an edge (mid-position leakage)";
    seal_length: f64 = float(1.0e-6, 0.05), "m", false,
        "sealing length over which the leakage opening halves";
    port_width: f64 = float(1.0e-5, 1.0), "m", false,
        "width b of every metering edge (port circumference)";
    port_shape: PortShape = ParamKind::Choice(PortShape::VARIANTS), "", false,
        "metering port shape: annulus (area b s, the paper) or round_holes (drilled holes in the sleeve)";
    port_holes: i64 = int(1, 64), "", false,
        "round_holes: number of holes per metering edge";
    hole_diameter: f64 = float(1.0e-5, 0.05), "m", false,
        "round_holes: diameter d of each hole";
    throttle2_area_ratio: f64 = float(0.1, 100.0), "", false,
        "series model: area of throttle 2 over the fully open port area (annulus: b x_max)";
    mu: f64 = float(0.05, 1.0), "", false,
        "flow coefficient mu of the simple model, eq. (5)";
    mu1_closed: f64 = float(0.05, 1.0), "", false,
        "series model: flow coefficient mu1 of the metering edge near closed";
    mu1_open: f64 = float(0.05, 1.0), "", false,
        "series model: flow coefficient mu1 of the metering edge fully open";
    mu2: f64 = float(0.05, 1.0), "", false,
        "series model: flow coefficient mu2 of the fully open throttle 2";
    channel_loss: f64 = float(0.0, 100.0), "", false,
        "series model: local resistance coefficient xi of the channel, eq. (6)";
    channel_area: f64 = float(1.0e-9, 1.0e-2), "m^2", false,
        "series model: channel cross-section A_ch, eq. (6)";
    sonic_conductance: f64 = float(1.0e-12, 1.0e-5), "m^3/(s Pa)", false,
        "iso6358: sonic conductance C at full opening (ANR)";
    critical_ratio: f64 = float(0.05, 0.95), "", false,
        "iso6358: critical pressure ratio b";
    iso_exponent: f64 = float(0.1, 1.0), "", false,
        "iso6358: subsonic index m";
    laminar_ratio: f64 = float(0.9, 0.99999), "", false,
        "pressure ratio above which flow is laminar (linear), all models";
    flow_force_model: FlowForceModel = ParamKind::Choice(FlowForceModel::VARIANTS), "", false,
        "jet velocity of the gas-dynamic force: paper (eq. 12: upstream density, geometric area) or vena_contracta";
    jet_angle_deg: f64 = float(0.0, 90.0), "deg", false,
        "jet angle theta of eq. (9) (Kirchhoff: 69)";
    momentum_coefficient: f64 = float(0.0, 2.0), "", false,
        "coefficient n_c of eq. (10)";
    jet_length: f64 = float(0.0, 1.0), "m", false,
        "distance L between edge and aperture centre, eq. (13)";
    control: ControlMode = ParamKind::Choice(ControlMode::VARIANTS), "", false,
        "what sets the voltage: voltage (the setpoint, V), pressure (the pressure loop holds chamber A at pressure_setpoint) or position (the servo of the joint the valve drives)";
    pressure_gain: f64 = float(0.0, 1.0), "V/Pa", true,
        "pressure loop: proportional gain K_p (at 50 cm^3; scaled with chamber A's volume)";
    pressure_integral_gain: f64 = float(0.0, 100.0), "V/(Pa s)", true,
        "pressure loop: integral gain K_i (at 50 cm^3; scaled with chamber A's volume)";
    deadband_compensation: f64 = float(0.0, 5.0), "V", true,
        "pressure loop and position servo: the step over the spool's overlap about 5 V";
}

/// The registry of every parameter settable by name.
pub fn param_specs() -> &'static [ParamSpec] {
    SPECS
}

/// Looks up a spec by name.
pub fn param_spec(name: &str) -> Result<&'static ParamSpec, ConfigError> {
    SPECS
        .iter()
        .find(|s| s.name == name)
        .ok_or_else(|| ConfigError::Unknown(name.to_string()))
}

impl ValveParams {
    /// The current value of one parameter.
    pub fn get(&self, name: &str) -> Result<ParamValue, ConfigError> {
        self.field(name)
            .ok_or_else(|| ConfigError::Unknown(name.to_string()))
    }

    /// Every parameter of [`param_specs`] with its current value, in registry order.
    pub fn values(&self) -> Vec<(&'static str, ParamValue)> {
        SPECS
            .iter()
            .map(|s| (s.name, self.field(s.name).expect("every spec is a field")))
            .collect()
    }

    /// Set one parameter, validated against its spec and the cross-field rules; on error
    /// nothing changes.
    pub fn set(&mut self, name: &str, value: &ParamValue) -> Result<(), ConfigError> {
        let spec = param_spec(name)?;
        if spec.kind.type_name() != value.type_name() {
            return Err(ConfigError::WrongType {
                name: name.to_string(),
                expected: spec.kind.type_name(),
                got: format!("{} {value}", value.type_name()),
            });
        }
        if !spec.kind.accepts(value) {
            return Err(spec.out_of_range(value));
        }
        let mut next = self.clone();
        next.store(name, value)
            .ok_or_else(|| spec.out_of_range(value))?;
        next.validate()?;
        *self = next;
        Ok(())
    }

    /// Parses `value` according to the kind of parameter `name` (as given to `--set
    /// name=value` or a ROS parameter string) and sets it.
    pub fn set_str(&mut self, name: &str, value: &str) -> Result<(), ConfigError> {
        let spec = param_spec(name)?;
        let v = value.trim();
        let parse_err = |expected: &str| ConfigError::Parse {
            name: name.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        };
        let parsed = match spec.kind {
            ParamKind::Float { .. } => {
                ParamValue::F64(v.parse::<f64>().map_err(|_| parse_err("a number"))?)
            }
            ParamKind::Int { .. } => {
                ParamValue::I64(v.parse::<i64>().map_err(|_| parse_err("an integer"))?)
            }
            ParamKind::Choice(_) => ParamValue::Str(v.to_string()),
        };
        self.set(name, &parsed)
    }

    /// Parses and applies `name=value`.
    pub fn set_assignment(&mut self, assignment: &str) -> Result<(), ConfigError> {
        let (name, value) = assignment
            .split_once('=')
            .ok_or_else(|| ConfigError::Parse {
                name: assignment.to_string(),
                value: String::new(),
                expected: "name=value".to_string(),
            })?;
        self.set_str(name.trim(), value)
    }

    /// Range of every field and the cross-field rules.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for spec in SPECS {
            let value = self.field(spec.name).expect("every spec is a field");
            if !spec.kind.accepts(&value) {
                return Err(spec.out_of_range(&value));
            }
        }
        let rule = |ok: bool, name: &str, value: f64, allowed: String| {
            if ok {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange {
                    name: name.to_string(),
                    value: value.to_string(),
                    allowed,
                })
            }
        };
        rule(
            self.exhaust_pressure <= self.supply_pressure,
            "exhaust_pressure",
            self.exhaust_pressure,
            format!("<= supply_pressure ({})", self.supply_pressure),
        )?;
        rule(
            self.overlap < self.x_max,
            "overlap",
            self.overlap,
            format!("< x_max ({})", self.x_max),
        )?;
        rule(
            self.static_friction >= self.coulomb_friction,
            "static_friction",
            self.static_friction,
            format!(">= coulomb_friction ({})", self.coulomb_friction),
        )?;
        rule(
            self.laminar_ratio > self.critical_ratio.max(0.5),
            "laminar_ratio",
            self.laminar_ratio,
            format!(
                "> critical_ratio and > 0.5 ({})",
                self.critical_ratio.max(0.5)
            ),
        )?;
        Ok(())
    }

    /// Integrator step, s.
    pub fn step_size(&self) -> f64 {
        1.0 / (self.rate_hz * self.substeps as f64)
    }

    /// Total volume of chamber A / B, m^3.
    pub fn chamber_volume(&self, b: bool) -> f64 {
        if b {
            self.volume_b + self.dead_volume_b
        } else {
            self.volume_a + self.dead_volume_a
        }
    }
}
