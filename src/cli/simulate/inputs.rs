//! What an input profile of `simulate` drives: the setpoint of the control mode of the valve
//! or joint it is given to ([`Setpoint`]), in that mode's unit, and the profile checked against
//! what the setpoint can take ([`Input`]).
//!
//! | control | given to | the profile is | rests at (default `from`, `offset`) | allowed |
//! |---|---|---|---|---|
//! | `voltage` (default) | a valve | its command, V | 5 V | any finite value (the model clamps to 0-10 V and counts) |
//! | `pressure` | a valve | its chamber A pressure setpoint, Pa absolute | `exhaust_pressure` | `exhaust_pressure` to `supply_pressure` |
//! | `position` | a joint (cylinder, muscle pair) | its target position, m or rad | 0 | the joint's stops |
//!
//! Every profile reaches the bank by the same path: before each tick's step its
//! [`ProfileDriver`] samples it and a changed value goes to [`Bank::command`],
//! [`Bank::set_pressure`] or [`Bank::set_target`] ([`Setpoint::before_step`]). A voltage makes
//! a command event ([`ProfileCommand`]), a pressure or a target a loop input ([`LoopInput`]):
//! the streams a recording holds.

use super::csv::RowColumns;
use super::ticks::{hand_to, LoopInput, LoopSetpoint, ProfileCommand, ProfileDriver, Setpoints};
use crate::cli::profile::{Profile, ProfileError};
use crate::model::{
    Bank, BankSpec, ControlMode, JointTarget, Motion, SetpointOutcome, CENTRE_VOLTAGE,
};

/// A profile that does not fit its setpoint.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error(transparent)]
    Profile(#[from] ProfileError),
    #[error(transparent)]
    Range(Box<OutOfRange>),
}

/// A profile that leaves its setpoint's range.
#[derive(Debug, thiserror::Error)]
#[error("`{text}` spans {lo} to {hi} {unit}: allowed {min} to {max} {unit} ({what}, in {unit})")]
pub struct OutOfRange {
    pub text: String,
    pub lo: f64,
    pub hi: f64,
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
    pub what: &'static str,
}

/// The setpoint a profile drives (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setpoint {
    /// Valve `valve`'s command, V (`voltage` control).
    Voltage { valve: usize },
    /// Valve `valve`'s chamber A pressure setpoint, Pa absolute (`pressure` control).
    Pressure { valve: usize },
    /// Joint `joint`'s target position, m or rad (`position` control).
    Target { joint: usize },
}

impl Setpoint {
    /// Valve `valve`'s own setpoint: none in `position` control (its joint's servo drives it).
    pub fn of_valve(spec: &BankSpec, valve: usize) -> Option<Self> {
        match spec.valves()[valve].params.control {
            ControlMode::Voltage => Some(Setpoint::Voltage { valve }),
            ControlMode::Pressure => Some(Setpoint::Pressure { valve }),
            ControlMode::Position => None,
        }
    }

    /// Joint `joint`'s target, if its valves are in `position` control.
    pub fn of_joint(spec: &BankSpec, joint: usize) -> Option<Self> {
        spec.is_position_controlled(joint)
            .then_some(Setpoint::Target { joint })
    }

    /// The setpoint's unit.
    pub fn unit(self, spec: &BankSpec) -> &'static str {
        match self {
            Setpoint::Voltage { .. } => "V",
            Setpoint::Pressure { .. } => "Pa",
            Setpoint::Target { joint } => match spec.joints()[joint].actuator.motion() {
                Some(Motion::Revolute) => "rad",
                _ => "m",
            },
        }
    }

    /// Where the setpoint rests before a profile moves it (module docs).
    fn rest(self, spec: &BankSpec) -> f64 {
        match self {
            Setpoint::Voltage { .. } => CENTRE_VOLTAGE,
            Setpoint::Pressure { valve } => spec.valves()[valve].params.exhaust_pressure,
            Setpoint::Target { .. } => 0.0,
        }
    }

    /// The values the setpoint takes, and what they are (`None`: any, a voltage).
    fn range(self, spec: &BankSpec) -> Option<(f64, f64, &'static str)> {
        match self {
            Setpoint::Voltage { .. } => None,
            Setpoint::Pressure { valve } => {
                let p = &spec.valves()[valve].params;
                let what = "a pressure-mode valve's input is its chamber A pressure setpoint, \
                            from its exhaust_pressure to its supply_pressure, absolute";
                Some((p.exhaust_pressure, p.supply_pressure, what))
            }
            Setpoint::Target { joint } => {
                let (lo, hi) = (spec.joints()[joint].actuator.limits()).expect("a joint moves");
                let what = "a position-mode joint's input is its target position, within its stops";
                Some((lo, hi, what))
            }
        }
    }

    /// Before the step of tick `i` (at `rate_hz`): `driver`'s profile, sampled, hands a changed
    /// value to `bank`; what it handed over, for the recording.
    pub fn before_step(
        self,
        driver: &mut ProfileDriver,
        bank: &mut Bank,
        rate_hz: f64,
        i: u64,
    ) -> Option<Given> {
        if let Setpoint::Voltage { valve } = self {
            let c = driver.before_step_with(rate_hz, i, |v| bank.command(valve, v));
            return c.map(|command| Given::Command { valve, command });
        }
        let s = driver.sample(rate_hz, i)?;
        let setpoint = match self {
            Setpoint::Pressure { valve } => LoopSetpoint::Pressure { valve, pa: s.value },
            Setpoint::Target { joint } => LoopSetpoint::Target {
                joint,
                target: JointTarget {
                    position: s.value,
                    ..JointTarget::default()
                },
            },
            Setpoint::Voltage { .. } => unreachable!("sent above"),
        };
        let outcome = hand_to(bank, setpoint);
        // The mode is the setpoint's and the profile within its range: checked by Input::parse.
        debug_assert_eq!(outcome, SetpointOutcome::Accepted, "{self:?} = {}", s.value);
        Some(Given::Loop(LoopInput {
            effective_tick: s.effective_tick,
            time_s: s.time_s,
            setpoint,
        }))
    }
}

/// What a profile handed the bank before a step ([`Setpoint::before_step`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Given {
    /// A voltage command to valve `valve` (a command event).
    Command {
        valve: usize,
        command: ProfileCommand,
    },
    /// A pressure setpoint or a joint target.
    Loop(LoopInput),
}

/// A profile for a setpoint, as written and parsed, checked against the setpoint's range.
#[derive(Debug, Clone)]
pub struct Input {
    pub setpoint: Setpoint,
    pub text: String,
    pub profile: Profile,
}

impl Input {
    /// Profile `text` for `setpoint` of `spec`'s bank, in the setpoint's unit and within its
    /// range (module docs).
    pub fn parse(spec: &BankSpec, setpoint: Setpoint, text: &str) -> Result<Self, InputError> {
        let profile = Profile::parse_in(text, setpoint.rest(spec))?;
        if let Some((min, max, what)) = setpoint.range(spec) {
            let (lo, hi) = profile.range();
            if lo < min || hi > max {
                return Err(InputError::Range(Box::new(OutOfRange {
                    text: text.to_string(),
                    lo,
                    hi,
                    min,
                    max,
                    unit: setpoint.unit(spec),
                    what,
                })));
            }
        }
        Ok(Input {
            setpoint,
            text: text.to_string(),
            profile,
        })
    }
}

/// What valve `valve`'s CSV rows carry besides its output ([`RowColumns`]): its joint's
/// state, its pressure setpoint if it holds one, its joint's target in `position` control.
pub fn row_columns(spec: &BankSpec, valve: usize) -> RowColumns {
    let joint = (spec.joints().iter()).position(|j| j.valves.contains(&valve));
    RowColumns {
        motion: joint.and_then(|j| spec.joints()[j].actuator.motion()),
        pressure_setpoint: spec.runs_pressure_loop(valve),
        target: joint.is_some_and(|j| Setpoint::of_joint(spec, j).is_some()),
    }
}

/// The setpoints of a row with `columns`, from valve's pressure setpoint `pressure` and its
/// joint's target `target` in force in the bank (each kept where the row has its column).
pub fn row_setpoints(columns: &RowColumns, pressure: f64, target: Option<f64>) -> Setpoints {
    Setpoints {
        pressure: columns.pressure_setpoint.then_some(pressure),
        target: target.filter(|_| columns.target),
    }
}
