//! The bank of plants, stepped in one place: the node's loop, `valve_sim simulate` and
//! `valve_sim replay` each own a [`Bank`] and nothing else steps a valve or a joint, so a
//! recording re-simulates with the very code that made it.
//!
//! A bank is built from a validated [`BankSpec`]: one plant per actuated joint, in the joints'
//! order (its valves and mechanism in one RK4 step, [`Actuated`]), then one plant per valve in
//! no joint, on its fixed chambers ([`Valve`]). The plants do not interact, so their order
//! changes no bit. Its inputs are setpoints ([`Bank::command`]), parameter changes
//! ([`Bank::set_params`]) and resets ([`Bank::reset`]), each taking effect at the next
//! [`Bank::step`]; a step advances every plant one output tick and then hands each valve's
//! output, in bank order, and each joint's state, in joint order, to the caller's [`Events`].
//!
//! Pure and allocation-free per step, like the rest of the model (a parameter change builds
//! the changed valves' new models; it is an event, not a step).
//!
//! A bank's full state at a step boundary is a [`BankState`]: every valve's dynamic state
//! (integrator, setpoints, counters), every joint's mechanism, and the parameters and actuators
//! in force. [`Bank::snapshot_into`] fills one without allocating once it has the bank's shape
//! (the node's loop hands one to its recording thread when a recording is split);
//! [`Bank::restore`] puts it back into a bank built with the state's parameters, which then
//! steps to the same bits as the bank it was taken from.

use thiserror::Error;

use super::actuator::{table, Actuated, Actuator, ActuatorError, JointState};
use super::control::pressure::{PressureLoop, PressureState};
use super::control::servo::{Feedback, ServoState};
use super::control::{ControlMode, JointTarget, SetpointOutcome};
use super::params::{param_spec, ConfigError, ParamValue, ValveParams};
use super::spec::{runs_pressure_loop, BankSpec, JointSpec};
use super::valve::{check_stability, CommandOutcome, Output, Valve, ValveState};

/// One thing the bank steps.
#[allow(clippy::large_enum_variant)] // A handful, made once: inline valves step without a hop.
#[derive(Clone)]
enum Plant {
    /// A valve in no joint, on its fixed chambers.
    Valve(Valve),
    /// A joint's valves and mechanism.
    Joint(Actuated),
}

/// Where a valve steps: its plant (index in the plants) and its index among that plant's
/// valves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Seat {
    plant: usize,
    sub: usize,
}

/// What a step hands out, in this order: every valve's output (bank order), then every
/// joint's state (joint order). Both default to doing nothing.
pub trait Events {
    fn valve(&mut self, _valve: usize, _output: &Output) {}
    fn joint(&mut self, _joint: usize, _state: &JointState) {}
}

/// Ignores every event (the outputs stay readable through [`Bank::outputs`]).
impl Events for () {}

/// A parameter change the bank refused; nothing of the set it came in changed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BankError {
    #[error("valve {valve}: {source}")]
    Valve { valve: usize, source: ConfigError },
    #[error("joint `{joint}`: {source}")]
    Joint {
        joint: String,
        source: ActuatorError,
    },
    #[error("no valve {valve} in a bank of {valves}")]
    NoValve { valve: usize, valves: usize },
}

/// A [`BankState`] that does not fit the bank it is restored into; nothing changed.
#[derive(Debug, Error, Clone, PartialEq)]
#[error(
    "the state does not fit the bank: {what} is {got}, the bank's is {want} (build the bank \
     with the state's parameters and joints)"
)]
pub struct StateError {
    pub what: String,
    pub got: String,
    pub want: String,
}

/// A bank's full state at a step boundary (module docs); the fields in bank order (valves)
/// and joint order (joints).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BankState {
    pub valves: Vec<ValveState>,
    /// Each joint's mechanism `(q, q')`: position and velocity (m and m/s, or rad and rad/s).
    pub joints: Vec<(f64, f64)>,
    /// Each valve's parameters in force.
    pub params: Vec<ValveParams>,
    /// Each joint's actuator in force (its load and other run-time parameters).
    pub actuators: Vec<Actuator>,
    /// Each valve's pressure loop (its setpoint and integral; at rest where unused).
    pub pressure_loops: Vec<PressureState>,
    /// Each joint's target and servo state (at rest where unused).
    pub servos: Vec<(JointTarget, ServoState)>,
}

/// One parameter change: parameter `name` of valve `valve` (bank index): a model parameter of
/// the valve ([`crate::model::param_specs`]) or, for a valve that drives a joint, a parameter of
/// the joint's actuator by its [`table`] name. Any other name (a shell's setting: a watchdog,
/// the recording) is not the plant's and leaves the bank alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Change<'a> {
    pub valve: usize,
    pub name: &'a str,
    pub value: &'a ParamValue,
}

/// The bank of valves and actuated joints (module docs).
#[derive(Clone)]
pub struct Bank {
    /// Each valve's parameters in force.
    params: Vec<ValveParams>,
    joints: Vec<JointSpec>,
    /// Per valve: the joint it drives.
    joint_of: Vec<Option<usize>>,
    /// The joints' plants first (plant `j` is joint `j`), then each valve in no joint.
    plants: Vec<Plant>,
    /// Per plant: the joint it is, or the valve in no joint it is.
    owners: Vec<usize>,
    seats: Vec<Seat>,
    /// Per valve: its output of the last step (default before the first).
    outputs: Vec<Output>,
    /// Per joint: its state at the end of the last step (at rest before the first).
    states: Vec<JointState>,
    /// Per valve: its pressure loop's setpoint and integral.
    pressure_loops: Vec<PressureState>,
    /// Per joint: its target and its servo's state.
    servos: Vec<(JointTarget, ServoState)>,
}

impl Bank {
    /// The bank of `spec`, at rest.
    pub fn new(spec: &BankSpec) -> Self {
        let valves = spec.valves();
        let mut plants = Vec::with_capacity(valves.len());
        let mut seats = vec![None; valves.len()];
        let mut joint_of = vec![None; valves.len()];
        let mut owners: Vec<usize> = (0..spec.joints().len()).collect();
        for (joint, j) in spec.joints().iter().enumerate() {
            let params: Vec<ValveParams> =
                j.valves.iter().map(|&v| valves[v].params.clone()).collect();
            let system = Actuated::new(&params, j.actuator).expect("checked by BankSpec::new");
            for (sub, &v) in j.valves.iter().enumerate() {
                let plant = plants.len();
                seats[v] = Some(Seat { plant, sub });
                joint_of[v] = Some(joint);
            }
            plants.push(Plant::Joint(system));
        }
        let seats = (valves.iter().zip(seats).enumerate())
            .map(|(valve, (v, seat))| {
                seat.unwrap_or_else(|| {
                    owners.push(valve);
                    let valve = Valve::new(v.params.clone()).expect("checked by BankSpec::new");
                    plants.push(Plant::Valve(valve));
                    Seat {
                        plant: plants.len() - 1,
                        sub: 0,
                    }
                })
            })
            .collect();
        let mut bank = Bank {
            params: valves.iter().map(|v| v.params.clone()).collect(),
            joints: spec.joints().to_vec(),
            joint_of,
            plants,
            owners,
            seats,
            outputs: vec![Output::default(); valves.len()],
            states: vec![JointState::default(); spec.joints().len()],
            pressure_loops: vec![PressureState::default(); valves.len()],
            servos: vec![Default::default(); spec.joints().len()],
        };
        bank.rest_controls();
        bank.read_outputs();
        bank
    }

    /// Every loop at rest: a pressure loop holding the exhaust pressure, a servo the joint's
    /// rest position, no integral.
    fn rest_controls(&mut self) {
        for (s, p) in self.pressure_loops.iter_mut().zip(&self.params) {
            *s = PressureState {
                setpoint: p.exhaust_pressure,
                integral: 0.0,
            };
        }
        self.servos.fill(Default::default());
    }

    /// The control mode of valve `valve`.
    pub fn control(&self, valve: usize) -> ControlMode {
        self.params[valve].control
    }

    /// Whether valve `valve` takes voltage commands ([`Bank::command`]): only in `voltage`
    /// mode; in the others a loop sets its voltage every step, overwriting any command, so a
    /// shell refuses commands to it and a replay skips them.
    pub fn takes_voltage(&self, valve: usize) -> bool {
        self.control(valve) == ControlMode::Voltage
    }

    /// Whether joint `joint`'s servo drives its valves.
    pub fn is_position_controlled(&self, joint: usize) -> bool {
        self.control(self.joints[joint].valves[0]) == ControlMode::Position
    }

    /// Hands pressure setpoint `pa` (Pa absolute, chamber A) to valve `valve` in `pressure`
    /// mode, effective from the next step; limited to [exhaust, supply]. A valve in another
    /// mode refuses it, as it refuses a value that is not finite.
    ///
    /// # Panics
    /// If the bank has no valve `valve`.
    pub fn set_pressure(&mut self, valve: usize, pa: f64) -> SetpointOutcome {
        let p = &self.params[valve];
        if p.control != ControlMode::Pressure {
            return SetpointOutcome::WrongMode;
        }
        if !pa.is_finite() {
            return SetpointOutcome::Rejected;
        }
        let held = pa.clamp(p.exhaust_pressure, p.supply_pressure);
        self.pressure_loops[valve].setpoint = held;
        if held == pa {
            SetpointOutcome::Accepted
        } else {
            SetpointOutcome::Clamped
        }
    }

    /// Hands target `t` to joint `joint` in `position` mode, effective from the next step; its
    /// position limited to the joint's stops. A joint in another mode refuses it, as it refuses
    /// a target with a value that is not finite.
    ///
    /// # Panics
    /// If the bank has no joint `joint`.
    pub fn set_target(&mut self, joint: usize, t: JointTarget) -> SetpointOutcome {
        if !self.is_position_controlled(joint) {
            return SetpointOutcome::WrongMode;
        }
        if ![t.position, t.velocity, t.effort]
            .iter()
            .all(|x| x.is_finite())
        {
            return SetpointOutcome::Rejected;
        }
        let (lo, hi) = self.joints[joint].actuator.limits().expect("a joint moves");
        let position = t.position.clamp(lo, hi);
        self.servos[joint].0 = JointTarget { position, ..t };
        if position == t.position {
            SetpointOutcome::Accepted
        } else {
            SetpointOutcome::Clamped
        }
    }

    /// Each valve's pressure setpoint in force (Pa absolute; meaningful in `pressure` and, for a
    /// muscle pair, `position` mode).
    pub fn pressure_setpoints(&self) -> impl ExactSizeIterator<Item = f64> + '_ {
        self.pressure_loops.iter().map(|s| s.setpoint)
    }

    /// Each joint's target in force (meaningful in `position` mode).
    pub fn targets(&self) -> impl ExactSizeIterator<Item = JointTarget> + '_ {
        self.servos.iter().map(|s| s.0)
    }

    /// Runs every loop on the last step's outputs (module docs of [`super::control`]) and
    /// commands the valves it drives for the next step.
    fn run_controls(&mut self) {
        for (joint, j) in self.joints.iter().enumerate() {
            if !self.is_position_controlled(joint) {
                continue;
            }
            let dt = 1.0 / self.params[j.valves[0]].rate_hz;
            let s = &self.states[joint];
            let feedback = Feedback {
                position: s.position,
                velocity: s.velocity,
                effort: s.effort,
            };
            let (target, servo) = &mut self.servos[joint];
            match &j.actuator {
                Actuator::Cylinder(c) => {
                    let v = j.valves[0];
                    let p = &self.params[v];
                    let u = c.servo.voltage(
                        servo,
                        target,
                        &feedback,
                        c.coulomb_friction,
                        p.deadband_compensation,
                        dt,
                    );
                    command_seat(&mut self.plants, self.seats[v], u);
                }
                Actuator::MusclePair(pair) => {
                    let p = &self.params[j.valves[0]];
                    let range = (p.exhaust_pressure, p.supply_pressure);
                    let k_tau = pair.torque_gain(s.position, pair.servo.co_pressure);
                    let set = pair
                        .servo
                        .pressures(servo, target, &feedback, k_tau, range, dt);
                    for (&v, p) in j.valves.iter().zip(set) {
                        self.pressure_loops[v].setpoint = p;
                    }
                }
                Actuator::Fixed | Actuator::Muscle(_) => unreachable!("checked by BankSpec::new"),
            }
        }
        for (valve, p) in self.params.iter().enumerate() {
            let actuator = self.joint_of[valve].map(|j| &self.joints[j].actuator);
            if runs_pressure_loop(p.control, actuator) {
                let dt = 1.0 / p.rate_hz;
                let measured = self.outputs[valve].pressure_a;
                let seat = self.seats[valve];
                let volume = match &self.plants[seat.plant] {
                    Plant::Valve(_) => p.chamber_volume(false),
                    Plant::Joint(system) => system.volume_a(seat.sub),
                };
                let s = &mut self.pressure_loops[valve];
                let u = PressureLoop::of(p).voltage(s, measured, volume, dt);
                command_seat(&mut self.plants, seat, u);
            }
        }
    }

    /// How many valves.
    pub fn len(&self) -> usize {
        self.seats.len()
    }

    /// Whether the bank has no valve (never: a spec has one at least).
    pub fn is_empty(&self) -> bool {
        self.seats.is_empty()
    }

    /// Hands setpoint `v`, V, to valve `valve`, effective from the next step.
    ///
    /// # Panics
    /// If the bank has no valve `valve` (shells take valve indices from the spec).
    pub fn command(&mut self, valve: usize, v: f64) -> CommandOutcome {
        command_seat(&mut self.plants, self.seats[valve], v)
    }

    /// Puts `changes` in force from the next step, all or nothing: every changed valve and
    /// joint is checked with its new parameters before any changes. A valve or joint whose
    /// parameters come out as they were is left untouched.
    pub fn set_params<'a>(
        &mut self,
        changes: impl IntoIterator<Item = Change<'a>>,
    ) -> Result<(), BankError> {
        let mut params: Vec<Option<ValveParams>> = vec![None; self.params.len()];
        let mut actuators: Vec<Option<Actuator>> = vec![None; self.joints.len()];
        for c in changes {
            let Some(own) = self.params.get(c.valve) else {
                let valves = self.params.len();
                return Err(BankError::NoValve {
                    valve: c.valve,
                    valves,
                });
            };
            if param_spec(c.name).is_ok() {
                let p = params[c.valve].get_or_insert_with(|| own.clone());
                p.set(c.name, c.value).map_err(|source| BankError::Valve {
                    valve: c.valve,
                    source,
                })?;
            } else if let Some(joint) = self.joint_of[c.valve] {
                let a = actuators[joint].get_or_insert(self.joints[joint].actuator);
                if let (Some(p), ParamValue::F64(x)) = (table::param(a, c.name), c.value) {
                    (p.set)(a, *x);
                }
            }
        }
        let changed = |v: usize| params[v].as_ref().is_some_and(|p| *p != self.params[v]);
        // Check everything before changing anything.
        for (valve, p) in params.iter().enumerate() {
            if let (Some(p), None, true) = (p, self.joint_of[valve], changed(valve)) {
                check_stability(p).map_err(|source| BankError::Valve { valve, source })?;
            }
        }
        let mut joints = Vec::new();
        for (joint, j) in self.joints.iter().enumerate() {
            let actuator = actuators[joint].unwrap_or(j.actuator);
            if actuator == j.actuator && !j.valves.iter().any(|&v| changed(v)) {
                continue;
            }
            let valve_params: Vec<ValveParams> = (j.valves.iter())
                .map(|&v| params[v].clone().unwrap_or_else(|| self.params[v].clone()))
                .collect();
            Actuated::new(&valve_params, actuator).map_err(|e| BankError::Joint {
                joint: j.name.clone(),
                source: table::named(&actuator, e),
            })?;
            joints.push((joint, valve_params, actuator));
        }
        for (joint, valve_params, actuator) in joints {
            let Plant::Joint(system) = &mut self.plants[joint] else {
                unreachable!("joint j is plant j");
            };
            system
                .update(&valve_params, actuator)
                .expect("checked above");
            self.joints[joint].actuator = actuator;
        }
        for (valve, p) in params.into_iter().enumerate() {
            let Some(p) = p.filter(|p| *p != self.params[valve]) else {
                continue;
            };
            if let Plant::Valve(v) = &mut self.plants[self.seats[valve].plant] {
                v.update_params(p.clone()).expect("checked above");
            }
            self.params[valve] = p;
        }
        Ok(())
    }

    /// Back to rest: every valve and joint at its initial state; the next step is tick 1
    /// again (parameters and setpoints as they are: see [`Valve::reset`]).
    pub fn reset(&mut self) {
        for plant in &mut self.plants {
            match plant {
                Plant::Valve(v) => v.reset(),
                Plant::Joint(system) => system.reset(),
            }
        }
        self.rest_controls();
        self.read_outputs();
    }

    /// One output tick of every plant; then `events` gets every valve's output and every
    /// joint's state (module docs).
    pub fn step(&mut self, events: &mut impl Events) {
        self.run_controls();
        for (plant, &owner) in self.plants.iter_mut().zip(&self.owners) {
            match plant {
                Plant::Valve(v) => self.outputs[owner] = v.step(),
                Plant::Joint(system) => {
                    let o = system.step();
                    for (&v, out) in self.joints[owner].valves.iter().zip(o.valves) {
                        self.outputs[v] = out;
                    }
                    self.states[owner] = o.joint.unwrap_or_default();
                }
            }
        }
        for (valve, out) in self.outputs.iter().enumerate() {
            events.valve(valve, out);
        }
        for (joint, state) in self.states.iter().enumerate() {
            events.joint(joint, state);
        }
    }

    /// Writes the bank's state into `s` (module docs). Allocation-free once `s` has held a
    /// state of this bank (parameters that changed since copy their preset's name).
    pub fn snapshot_into(&self, s: &mut BankState) {
        s.valves.clear();
        s.valves.extend(
            self.seats
                .iter()
                .map(|seat| match &self.plants[seat.plant] {
                    Plant::Valve(v) => v.snapshot(),
                    Plant::Joint(system) => system.valve(seat.sub).snapshot(),
                }),
        );
        s.joints.clear();
        s.joints.extend(self.plants.iter().filter_map(|p| match p {
            Plant::Joint(system) => Some(system.mechanism()),
            Plant::Valve(_) => None,
        }));
        if s.params != self.params {
            s.params.clone_from(&self.params);
        }
        s.actuators.clear();
        s.actuators.extend(self.joints.iter().map(|j| j.actuator));
        s.pressure_loops.clone_from(&self.pressure_loops);
        s.servos.clone_from(&self.servos);
    }

    /// The bank's state now (see [`Bank::snapshot_into`]).
    pub fn state(&self) -> BankState {
        let mut s = BankState::default();
        self.snapshot_into(&mut s);
        s
    }

    /// Puts `s` back (module docs): the bank must have `s`'s shape, parameters and actuators
    /// (else nothing changes). Its outputs become those of the step `s` was taken after.
    pub fn restore(&mut self, s: &BankState) -> Result<(), StateError> {
        let shape = |what: &str, got: String, want: String| StateError {
            what: what.to_string(),
            got,
            want,
        };
        let count = |n: usize| n.to_string();
        if s.valves.len() != self.len() || s.params.len() != self.len() {
            let got = count(s.valves.len().max(s.params.len()));
            return Err(shape("the number of valves", got, count(self.len())));
        }
        if s.joints.len() != self.joints.len() || s.actuators.len() != self.joints.len() {
            let got = count(s.joints.len().max(s.actuators.len()));
            return Err(shape("the number of joints", got, count(self.joints.len())));
        }
        if let Some(v) = (0..self.len()).find(|&v| s.params[v] != self.params[v]) {
            let what = format!("valve {v}'s parameters");
            return Err(shape(&what, "other".into(), "in force".into()));
        }
        if let Some(j) = (0..self.joints.len()).find(|&j| s.actuators[j] != self.joints[j].actuator)
        {
            let what = format!("joint `{}`'s actuator", self.joints[j].name);
            return Err(shape(&what, "other".into(), "in force".into()));
        }
        if s.pressure_loops.len() == self.len() {
            self.pressure_loops.clone_from(&s.pressure_loops);
        }
        if s.servos.len() == self.joints.len() {
            self.servos.clone_from(&s.servos);
        }
        for (plant, &owner) in self.plants.iter_mut().zip(&self.owners) {
            match plant {
                Plant::Valve(v) => v.restore(&s.valves[owner]),
                Plant::Joint(system) => {
                    let valves = &self.joints[owner].valves;
                    let states: Vec<ValveState> = valves.iter().map(|&v| s.valves[v]).collect();
                    system.restore(&states, s.joints[owner]);
                }
            }
        }
        self.read_outputs();
        Ok(())
    }

    /// Each valve's output and each joint's state from the plants as they are now (what a
    /// step that ended here would have handed out, but for the tick counters).
    fn read_outputs(&mut self) {
        for (plant, &owner) in self.plants.iter().zip(&self.owners) {
            match plant {
                Plant::Valve(v) => self.outputs[owner] = v.output(),
                Plant::Joint(system) => {
                    let o = system.output();
                    for (&v, out) in self.joints[owner].valves.iter().zip(o.valves) {
                        self.outputs[v] = out;
                    }
                    self.states[owner] = o.joint.unwrap_or_default();
                }
            }
        }
    }

    /// Each valve's output of the last step, in bank order.
    pub fn outputs(&self) -> &[Output] {
        &self.outputs
    }

    /// Each joint's state at the end of the last step, in joint order.
    pub fn joint_states(&self) -> &[JointState] {
        &self.states
    }

    /// The joint valve `valve` drives, if any.
    pub fn joint_of(&self, valve: usize) -> Option<usize> {
        self.joint_of[valve]
    }

    /// Each valve's parameters in force, in bank order.
    pub fn params(&self) -> &[ValveParams] {
        &self.params
    }

    /// The actuated joints with their actuators in force.
    pub fn joints(&self) -> &[JointSpec] {
        &self.joints
    }
}

/// Hands setpoint `v`, V, to the valve at `seat`.
fn command_seat(plants: &mut [Plant], seat: Seat, v: f64) -> CommandOutcome {
    match &mut plants[seat.plant] {
        Plant::Valve(valve) => valve.command(v),
        Plant::Joint(system) => system.command(seat.sub, v).expect("a valve of the joint"),
    }
}
