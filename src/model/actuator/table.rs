//! The actuators by name: each kind and preset, and every actuator parameter with the name the
//! node, `simulate --terminal` and a recording give it, declared once in [`ACTUATOR_PARAMS`].
//!
//! An actuator belongs to a joint (the name `joint_states` carries). The node's parameters
//! (the `--terminal` file takes the same names):
//! - Single-valve mode: `actuator` (`fixed`, the default: the valve's own fixed chambers, no joint;
//!   `cylinder`; `muscle`) and the joint's name `joint` (default: the actuator's, `cylinder`
//!   or `muscle`); the actuator's parameters unprefixed (`bore`, `load_force`).
//! - Terminal mode: `joints:=[elbow]` names the joints; each has `elbow.actuator`
//!   (`cylinder` or `muscle` on one valve, `muscle_pair` on two),
//!   `elbow.valves:=[flexor, extensor]` (the pair: flexor first, it pulls theta positive) and
//!   its parameters prefixed (`elbow.pulley_radius`). Valves in no joint keep their fixed
//!   chambers.
//!
//! A single muscle's size is the string `muscle_preset` (`dmsp_10`, `dmsp_20`, `dmsp_40`:
//! [`MUSCLE_PRESETS`]), taken when the configuration is built, before its other parameters.
//!
//! Only the load (`load_force`, `load_torque`) can change while running; the rest is read-only.
//! Ranges are the model's ([`Actuator`]'s checks), applied once when the configuration is
//! built: an error names the prefixed parameter, its value and the allowed range.

use super::cylinder::Cylinder;
use super::joint::MusclePair;
use super::muscle::MuscleLoad;
use super::{Actuator, ActuatorError};

/// The `actuator` values.
pub const KINDS: &[&str] = &["fixed", "cylinder", "muscle", "muscle_pair"];
/// The `muscle_preset` values: Festo DMSP sizes (`dmsp_<size>`, [`MuscleLoad::dmsp`]).
pub const MUSCLE_PRESETS: &[&str] = &["dmsp_10", "dmsp_20", "dmsp_40"];
/// The single muscle's default preset.
pub const DEFAULT_MUSCLE_PRESET: &str = "dmsp_20";
/// The name of the parameter that selects a single muscle's preset.
pub const MUSCLE_PRESET_PARAM: &str = "muscle_preset";

/// The actuator of kind `kind` with its preset (DSNU-25; a DMSP-20 lifting 5 kg against
/// 200 N; two DMSP-20 on a 20 mm pulley).
pub fn actuator_of(kind: &str) -> Option<Actuator> {
    match kind {
        "fixed" => Some(Actuator::Fixed),
        "cylinder" => Some(Actuator::Cylinder(Cylinder::dsnu_25())),
        "muscle" => Some(Actuator::Muscle(MuscleLoad::dmsp_20())),
        "muscle_pair" => Some(Actuator::MusclePair(MusclePair::dmsp_20())),
        _ => None,
    }
}

/// The single muscle of preset `preset` (its other parameters at their defaults); `None` for
/// an unknown preset.
pub fn muscle_of(preset: &str) -> Option<Actuator> {
    MUSCLE_PRESETS.iter().find(|p| **p == preset)?;
    MuscleLoad::dmsp(preset.strip_prefix("dmsp_")?.parse().ok()?).map(Actuator::Muscle)
}

/// The preset of a single muscle (known by its radius, which only the preset sets).
pub fn muscle_preset(actuator: &Actuator) -> Option<&'static str> {
    let Actuator::Muscle(m) = actuator else {
        return None;
    };
    MUSCLE_PRESETS.iter().copied().find(|p| {
        muscle_of(p)
            .is_some_and(|a| matches!(a, Actuator::Muscle(q) if q.muscle.radius == m.muscle.radius))
    })
}

/// Why [`build`] refused an actuator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    #[error("`{0}` is not an actuator: allowed cylinder, muscle, muscle_pair")]
    Kind(String),
    #[error("`{0}` is not a muscle preset: allowed {allowed}", allowed = MUSCLE_PRESETS.join(", "))]
    Preset(String),
    #[error("a {kind} has no parameter `{name}`")]
    NoParam { kind: &'static str, name: String },
}

/// The actuator of kind `kind` (not `fixed`), a single muscle of size `preset` (default
/// [`DEFAULT_MUSCLE_PRESET`]; other kinds take none), with `params` set by their node names,
/// in order. Ranges are checked where the actuator meets its valves ([`Actuated::new`]).
///
/// [`Actuated::new`]: super::Actuated::new
pub fn build<'a>(
    kind: &str,
    preset: Option<&str>,
    params: impl IntoIterator<Item = (&'a str, f64)>,
) -> Result<Actuator, BuildError> {
    let mut actuator = (actuator_of(kind))
        .filter(|a| *a != Actuator::Fixed)
        .ok_or_else(|| BuildError::Kind(kind.into()))?;
    if let Some(p) = preset {
        if !matches!(actuator, Actuator::Muscle(_)) {
            let (kind, name) = (actuator.name(), MUSCLE_PRESET_PARAM.into());
            return Err(BuildError::NoParam { kind, name });
        }
        actuator = muscle_of(p).ok_or_else(|| BuildError::Preset(p.into()))?;
    }
    for (name, value) in params {
        let p = param(&actuator, name).ok_or_else(|| BuildError::NoParam {
            kind: actuator.name(),
            name: name.into(),
        })?;
        (p.set)(&mut actuator, value);
    }
    Ok(actuator)
}

/// `e` about `actuator`, a parameter out of range named by its node name ([`ros_name`]).
pub fn named(actuator: &Actuator, mut e: ActuatorError) -> ActuatorError {
    if let ActuatorError::OutOfRange { name, .. } = &mut e {
        *name = ros_name(actuator, name).unwrap_or(name);
    }
    e
}

/// One actuator parameter of one actuator kind.
pub struct ActuatorParam {
    /// The ROS name (prefixed by the joint's in terminal mode).
    pub name: &'static str,
    /// The model's name of the field, as [`ActuatorError::OutOfRange`] says it.
    pub model: &'static str,
    pub runtime: bool,
    /// Meaning and unit.
    pub description: &'static str,
    /// `None`: not a parameter of this actuator.
    pub get: fn(&Actuator) -> Option<f64>,
    pub set: fn(&mut Actuator, f64),
}

macro_rules! param {
    ($kind:ident, $name:literal, $model:literal, $($field:ident).+, $runtime:expr, $desc:literal) => {
        ActuatorParam {
            name: $name,
            model: $model,
            runtime: $runtime,
            description: $desc,
            get: |a| match a {
                Actuator::$kind(c) => Some(c.$($field).+),
                _ => None,
            },
            set: |a, x| {
                if let Actuator::$kind(c) = a {
                    c.$($field).+ = x;
                }
            },
        }
    };
}

/// Every actuator parameter.
#[rustfmt::skip]
pub const ACTUATOR_PARAMS: &[ActuatorParam] = &[
    param!(Cylinder, "bore", "bore", bore, false, "cylinder bore (piston diameter), m"),
    param!(Cylinder, "rod_diameter", "rod", rod, false, "cylinder rod diameter, m"),
    param!(Cylinder, "stroke", "stroke", stroke, false, "cylinder stroke; the joint position runs 0 (retracted) .. stroke, m"),
    param!(Cylinder, "cylinder_dead_volume_a", "dead_volume_a", dead_volume_a, false, "dead volume of the piston side (chamber A, valve port A) at position 0, m^3"),
    param!(Cylinder, "cylinder_dead_volume_b", "dead_volume_b", dead_volume_b, false, "dead volume of the rod side (chamber B, valve port B) at full stroke, m^3"),
    param!(Cylinder, "piston_mass", "mass", mass, false, "moving mass: piston, rod and payload, kg"),
    param!(Cylinder, "load_force", "load_force", load_force, true, "external force on the rod against extension (negative pulls it out), N"),
    param!(Cylinder, "piston_coulomb_friction", "coulomb_friction", coulomb_friction, false, "cylinder seal Coulomb friction, N"),
    param!(Cylinder, "piston_static_friction", "static_friction", static_friction, false, "cylinder breakaway friction (>= piston_coulomb_friction), N"),
    param!(Cylinder, "piston_viscous_friction", "viscous_friction", viscous_friction, false, "cylinder viscous friction, N s/m"),
    param!(Muscle, "muscle_length", "muscle_length", muscle.length, false, "nominal (uncontracted) length of the muscle; the joint position is its contraction 0 .. 0.25 muscle_length, m"),
    param!(Muscle, "load_mass", "mass", mass, false, "moving mass: the muscle's load, kg"),
    param!(Muscle, "load_force", "load_force", load_force, true, "load force against contraction, the load's weight included (negative pushes it to contract), N"),
    param!(Muscle, "load_stiffness", "load_stiffness", load_stiffness, false, "stiffness of a spring on the load: the load force grows by load_stiffness times the contraction (a return spring), N/m"),
    param!(Muscle, "muscle_damping", "damping", damping, false, "viscous damping of the muscle's motion, N s/m"),
    param!(MusclePair, "muscle_length", "muscle_length", muscle.length, false, "nominal (uncontracted) length of each muscle, m"),
    param!(MusclePair, "pulley_radius", "pulley_radius", pulley_radius, false, "radius of the pulley the muscles pull on, m"),
    param!(MusclePair, "pre_contraction", "pre_contraction", pre_contraction, false, "contraction of both muscles at joint position 0 (fraction of muscle_length)"),
    param!(MusclePair, "joint_inertia", "inertia", inertia, false, "inertia of the joint and its link, kg m^2"),
    param!(MusclePair, "joint_damping", "joint_damping", damping, false, "viscous damping of the joint, N m s/rad"),
    param!(MusclePair, "gravity_mass", "gravity_mass", gravity_mass, false, "gravity load: mass on the link, kg (0 = none)"),
    param!(MusclePair, "gravity_arm", "gravity_arm", gravity_arm, false, "gravity load: distance of gravity_mass from the axis, m"),
    param!(Cylinder, "position_gain", "position_gain", servo.position_gain, true, "position servo: position gain K_p, V/m"),
    param!(Cylinder, "velocity_gain", "velocity_gain", servo.velocity_gain, true, "position servo: velocity gain K_v, V s/m"),
    param!(Cylinder, "force_gain", "force_gain", servo.force_gain, true, "position servo: gain K_f of the pressure-force (inner) loop, V/N"),
    param!(Cylinder, "integral_gain", "integral_gain", servo.integral_gain, true, "position servo: integral gain K_i, V/(m s)"),
    param!(MusclePair, "co_pressure", "co_pressure", servo.co_pressure, true, "position servo: co-contraction pressure p_0 about which the muscles' pressures move, Pa absolute (higher: stiffer)"),
    param!(MusclePair, "position_gain", "position_gain", servo.position_gain, true, "position servo: position gain K_p (a stiffness), N m/rad"),
    param!(MusclePair, "velocity_gain", "velocity_gain", servo.velocity_gain, true, "position servo: velocity gain K_v (a damping), N m s/rad"),
    param!(MusclePair, "integral_gain", "integral_gain", servo.integral_gain, true, "position servo: integral gain K_i, N m/(rad s)"),
    param!(MusclePair, "load_torque", "load_torque", load_torque, true, "external torque on the joint against positive position (the flexor's direction), N m"),
];

/// The parameters of `actuator`, in table order.
pub fn params_of(actuator: &Actuator) -> impl Iterator<Item = &'static ActuatorParam> + '_ {
    ACTUATOR_PARAMS
        .iter()
        .filter(|p| (p.get)(actuator).is_some())
}

/// The parameter `name` of `actuator`, if it has one.
pub fn param(actuator: &Actuator, name: &str) -> Option<&'static ActuatorParam> {
    params_of(actuator).find(|p| p.name == name)
}

/// The ROS name of the model field `model` of `actuator` (the field's own if no parameter
/// sets it).
pub fn ros_name(actuator: &Actuator, model: &str) -> Option<&'static str> {
    params_of(actuator)
        .find(|p| p.model == model)
        .map(|p| p.name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_reads_back_what_it_set_on_its_own_actuator_only() {
        for p in ACTUATOR_PARAMS {
            let owners: Vec<_> = KINDS
                .iter()
                .filter(|k| (p.get)(&actuator_of(k).unwrap()).is_some())
                .collect();
            assert_eq!(owners.len(), 1, "{}", p.name);
            let mut a = actuator_of(owners[0]).unwrap();
            (p.set)(&mut a, 0.123_456);
            assert_eq!((p.get)(&a), Some(0.123_456), "{}", p.name);
        }
        assert_eq!(params_of(&Actuator::Fixed).count(), 0);
    }

    #[test]
    fn a_muscle_preset_sets_the_size_and_reads_back() {
        for (&name, size) in MUSCLE_PRESETS.iter().zip([10, 20, 40]) {
            let a = muscle_of(name).unwrap();
            assert_eq!(muscle_preset(&a), Some(name));
            assert_eq!(a, Actuator::Muscle(MuscleLoad::dmsp(size).unwrap()));
        }
        assert_eq!(actuator_of("muscle"), muscle_of(DEFAULT_MUSCLE_PRESET));
        assert_eq!(muscle_of("dmsp_30"), None);
        assert_eq!(muscle_preset(&actuator_of("muscle_pair").unwrap()), None);
    }

    #[test]
    fn each_model_field_maps_to_one_ros_name() {
        let c = actuator_of("cylinder").unwrap();
        assert_eq!(ros_name(&c, "rod"), Some("rod_diameter"));
        assert_eq!(ros_name(&c, "mass"), Some("piston_mass"));
        let m = actuator_of("muscle").unwrap();
        assert_eq!(ros_name(&m, "mass"), Some("load_mass"));
        assert_eq!(ros_name(&m, "damping"), Some("muscle_damping"));
        let j = actuator_of("muscle_pair").unwrap();
        assert_eq!(ros_name(&j, "inertia"), Some("joint_inertia"));
        assert_eq!(ros_name(&j, "rod"), None);
    }
}
