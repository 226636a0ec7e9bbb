//! What a bank of valves steps: each valve on its fixed chambers ([`Valve`]), or the valves of
//! an actuated joint together with its mechanism ([`Actuated`], one RK4 step for all of it).
//!
//! The node's loop, `valve_sim simulate` and `valve_sim replay` build a bank's plants the same
//! way ([`plants`]): one per actuated joint, in the joints' order (its valves in the order the
//! actuator takes them: a muscle pair's flexor first), then one per valve in no joint, in the
//! bank's order; each valve has its [`Seat`] (plant and index in it). Stepping every plant once
//! is one tick of the bank; the order of the plants does not change any bit (they do not
//! interact). Pure and allocation-free per step, like the rest of the model.

use thiserror::Error;

use super::actuator::{Actuated, Actuator, ActuatorError, JointState};
use super::params::{ConfigError, ValveParams};
use super::valve::{CommandOutcome, Output, Valve};

/// One thing the bank steps.
#[derive(Clone)]
#[allow(clippy::large_enum_variant)] // A handful, made once: inline valves step without a hop.
pub enum Plant {
    /// A valve in no joint, on its fixed chambers.
    Valve(Valve),
    /// A joint's valves and mechanism.
    Joint(Actuated),
}

/// Where a valve of the bank steps: its plant (index in the plants) and its index among that
/// plant's valves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Seat {
    pub plant: usize,
    pub sub: usize,
}

/// What refused to be built: a valve (its index in the bank) or a joint (its index in the
/// joints given).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BankError {
    #[error("valve {valve}: {source}")]
    Valve { valve: usize, source: ConfigError },
    #[error("joint {joint}: {source}")]
    Joint { joint: usize, source: ActuatorError },
}

/// The plants of a bank of `valves` with the actuated `joints` (each: the bank indices of its
/// valves, its actuator), in the order the module docs give, and each valve's seat. A valve in
/// two joints ends up in the last one's seat: callers check their joints first.
pub fn plants<'a>(
    valves: &[ValveParams],
    joints: impl IntoIterator<Item = (&'a [usize], Actuator)>,
) -> Result<(Vec<Plant>, Vec<Seat>), BankError> {
    let mut plants = Vec::new();
    let mut seats = vec![None; valves.len()];
    for (joint, (of, actuator)) in joints.into_iter().enumerate() {
        let params: Vec<ValveParams> = of.iter().map(|&v| valves[v].clone()).collect();
        let system = Actuated::new(&params, actuator)
            .map_err(|source| BankError::Joint { joint, source })?;
        for (sub, &v) in of.iter().enumerate() {
            seats[v] = Some(Seat {
                plant: plants.len(),
                sub,
            });
        }
        plants.push(Plant::Joint(system));
    }
    let mut out = Vec::with_capacity(valves.len());
    for (valve, (params, seat)) in valves.iter().zip(seats).enumerate() {
        let seat = match seat {
            Some(seat) => seat,
            None => {
                let v = Valve::new(params.clone())
                    .map_err(|source| BankError::Valve { valve, source })?;
                plants.push(Plant::Valve(v));
                Seat {
                    plant: plants.len() - 1,
                    sub: 0,
                }
            }
        };
        out.push(seat);
    }
    Ok((plants, out))
}

impl Plant {
    /// Hands setpoint `v`, V, to the plant's valve `sub` (0 for a valve; 0 or 1 in a joint),
    /// effective from the next step.
    ///
    /// # Panics
    /// If the plant has no valve `sub` (a seat from [`plants`] always names one).
    pub fn command(&mut self, sub: usize, v: f64) -> CommandOutcome {
        match self {
            Plant::Valve(valve) => valve.command(v),
            Plant::Joint(system) => system.command(sub, v).expect("a valve of the joint"),
        }
    }

    /// One output tick: the outputs of the plant's valves (the second is the default for a
    /// plant of one valve) and, for a joint, its state at the end of the tick.
    pub fn step(&mut self) -> ([Output; 2], Option<JointState>) {
        match self {
            Plant::Valve(v) => ([v.step(), Output::default()], None),
            Plant::Joint(system) => {
                let o = system.step();
                (o.valves, o.joint)
            }
        }
    }

    /// Back to rest (see [`Valve::reset`], [`Actuated::reset`]).
    pub fn reset(&mut self) {
        match self {
            Plant::Valve(v) => v.reset(),
            Plant::Joint(system) => system.reset(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::actuator::cylinder::Cylinder;
    use crate::model::{ParamValue, DEFAULT_PRESET};

    fn params(chambers: i64) -> ValveParams {
        let mut p = ValveParams::preset(DEFAULT_PRESET).unwrap();
        p.set("chambers", &ParamValue::I64(chambers)).unwrap();
        p.set("substeps", &ParamValue::I64(10)).unwrap();
        p
    }

    #[test]
    fn joints_come_first_then_each_free_valve_and_each_steps_as_it_would_alone() {
        let valves = [params(1), params(2), params(1)];
        let cylinder = Actuator::Cylinder(Cylinder::dsnu_25());
        let (mut plants, seats) = plants(&valves, [(&[1][..], cylinder)]).unwrap();
        assert_eq!(
            seats,
            [(1, 0), (0, 0), (2, 0)].map(|(plant, sub)| Seat { plant, sub })
        );
        let mut alone = (
            Actuated::new(&valves[1..2], cylinder).unwrap(),
            Valve::new(valves[0].clone()).unwrap(),
        );
        for (valve, v) in [(1, 8.0), (0, 7.0)] {
            let seat = seats[valve];
            assert_eq!(
                plants[seat.plant].command(seat.sub, v),
                CommandOutcome::Accepted
            );
        }
        alone.0.command(0, 8.0);
        alone.1.command(7.0);
        for _ in 0..50 {
            let (joint, valve) = (plants[0].step(), plants[1].step());
            let o = alone.0.step();
            assert_eq!(joint, (o.valves, o.joint));
            assert_eq!(valve, ([alone.1.step(), Output::default()], None));
        }
        assert!(plants[0].step().1.unwrap().position > 0.01);
        plants[0].reset();
        let mut fresh = Actuated::new(&valves[1..2], cylinder).unwrap();
        assert_eq!(plants[0].step().1, fresh.step().joint);
    }

    #[test]
    fn a_refused_joint_or_valve_is_named_by_its_index() {
        let cylinder = Actuator::Cylinder(Cylinder::dsnu_25());
        let e = plants(&[params(1)], [(&[0][..], cylinder)]).err().unwrap();
        assert!(matches!(e, BankError::Joint { joint: 0, .. }), "{e}");
        // A valve too stiff for its step: a 1 cm^3 chamber in one RK4 step per tick.
        let mut bad = params(1);
        bad.set("substeps", &ParamValue::I64(1)).unwrap();
        bad.set("volume_a", &ParamValue::F64(1e-6)).unwrap();
        let no_joints: [(&[usize], Actuator); 0] = [];
        let e = plants(&[params(1), bad], no_joints).err().unwrap();
        assert!(matches!(e, BankError::Valve { valve: 1, .. }), "{e}");
    }
}
