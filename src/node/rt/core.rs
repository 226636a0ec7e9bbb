//! The loop's decisions, without I/O: a state machine over a bank of valves that is handed the
//! time and the inputs and returns what to emit (in the style of quinn-proto's `Connection`).
//! It is configured by its own types (the validated [`BankSpec`] and its [`Settings`]) and
//! knows no ROS: the shell turns its parameters into them.
//!
//! The driver ([`super::Loop`]) asks [`Core::poll_timeout`] for the next deadline, waits for
//! it, hands over the inputs that arrived ([`Core::command`], [`Core::pressure`],
//! [`Core::target`], [`Core::configure`], [`Core::reset`]) and then calls [`Core::handle_timeout`] with the time it woke. Every call
//! appends what it produced to an [`Effect`] buffer the caller owns and empties; the totals for
//! `/diagnostics` are in [`Core::counts`]. No clock, thread, atomic, channel or syscall here, so
//! the tests below drive it with simulated time.
//!
//! Time is a [`Duration`] since the driver started the loop; deadlines are absolute
//! (`n · period` since that start), so waking late does not shift the ones after it.

use std::sync::Arc;
use std::time::Duration;

use strum::{Display, EnumString, IntoStaticStr, VariantNames};

use crate::model::{
    ActuatorError, Bank, BankError, BankSpec, Change, CommandOutcome, ConfigError, Events,
    JointState, JointTarget, Output, ParamValue, SetpointOutcome,
};
use crate::msgs::{StepRequest, Time};

use super::super::seam::Seam;
use super::super::sink::{
    CommandEvent, Event, JointEvent, ParamChangeEvent, Setpoint, SetpointEvent, TickEvent,
};

/// A stall longer than this is not caught up: the loop skips ahead and counts missed ticks.
pub const RESYNC_AFTER: Duration = Duration::from_millis(100);
/// Largest `ticks` one `~/step` call may ask for.
pub const MAX_STEP_TICKS: u32 = 10_000_000;

/// The time at which a tick starts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Now {
    /// Monotonic time since the loop started.
    pub mono: Duration,
    /// System time: the stamp of a `wall` tick (the other modes stamp simulated time and
    /// ignore it).
    pub wall: Time,
}

/// How the loop's time advances.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, EnumString, IntoStaticStr, VariantNames, Display,
)]
#[strum(serialize_all = "snake_case")]
pub enum ClockMode {
    /// Real-time loop on the system clock; stamps are system time.
    #[default]
    Wall,
    /// The node is the time source: publishes `/clock`, runs at `real_time_factor`.
    Sim,
    /// Advances only when a client calls `~/step`; deterministic.
    Lockstep,
}

/// A valve's watchdog.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Watchdog {
    /// Seconds (simulated) without a command before the fail-safe setpoint; 0 = off.
    pub timeout_s: f64,
    /// The fail-safe setpoint, V.
    pub failsafe_voltage: f64,
}

/// The loop's own settings (the bank's are its [`BankSpec`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Settings {
    pub clock_mode: ClockMode,
    /// `sim`: simulated seconds per wall second; 0 = as fast as possible.
    pub real_time_factor: f64,
    /// One per valve, in bank order.
    pub watchdogs: Vec<Watchdog>,
}

/// A validated change of the running loop, effective from the next tick.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Update {
    pub settings: Settings,
    /// The plants' parameters that change ([`Change`]: valve, name, value).
    pub plant: Vec<(usize, &'static str, ParamValue)>,
    /// The parameters as the shell names them, announced once in force.
    pub announce: Vec<(String, ParamValue)>,
}

/// Why a `~/step` request was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    #[error(
        "~/step works only with clock_mode lockstep (this node runs `{mode}`); start it with \
         -p clock_mode:=lockstep"
    )]
    NeedsLockstep { mode: ClockMode },
    #[error("ticks = {ticks} is more than {MAX_STEP_TICKS} per call")]
    TooManyTicks { ticks: u32 },
    #[error("no tick has run yet: ask for at least one tick")]
    NoTickYet,
    #[error("`{field}` has {size} values; expected {expected}")]
    Size {
        field: &'static str,
        size: usize,
        /// The size it must have (or `0 or n` for an optional array).
        expected: String,
    },
    #[error("`joint_names` names `{name}`, not a joint of this node (joints: {joints})")]
    UnknownJoint { name: String, joints: String },
}

/// The reply to `~/step`: every valve's last tick (bank order) and every joint's state
/// (joint order) after it.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReply {
    pub valves: Vec<TickEvent>,
    pub joints: Vec<JointState>,
}

/// A setpoint for one valve of the bank.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Index in the bank.
    pub valve: usize,
    /// As received (may be NaN, infinite, out of range).
    pub value: f64,
    /// When the node received it (system time).
    pub receive_time: Time,
    /// The sender's source timestamp, if DDS carried one.
    pub source_time: Option<Time>,
}

/// Things worth a rosout line.
#[derive(Debug)]
pub enum Notice {
    WatchdogTripped {
        valve: usize,
        timeout_s: f64,
        failsafe_voltage: f64,
    },
    WatchdogRecovered {
        valve: usize,
        voltage: f64,
    },
    Resynchronised {
        skipped_ticks: u64,
    },
    ParamsRejectedByModel(ConfigError),
    /// An actuated joint refused its valves' or actuator's new parameters.
    ParamsRejectedByActuator {
        joint: String,
        error: ActuatorError,
    },
}

/// What the core asks its driver to do, in the order it happened.
#[derive(Debug)]
pub enum Effect {
    /// Hand an event of one valve (tick, command, watchdog trip) to the sinks.
    Valve { valve: usize, event: Event },
    /// Hand an event of the whole bank (parameter change, reset) to the sinks.
    Bank(Event),
    /// Send a rosout notice.
    Notice(Notice),
    /// Tell the action server how its goal runs ([`follow`]).
    Follow(follow::Report),
}

/// Totals since start, for `/diagnostics`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopCounts {
    pub ticks: u64,
    /// Ticks that started a period or more after their deadline.
    pub late_ticks: u64,
    /// Ticks skipped when resynchronising after a stall.
    pub missed_ticks: u64,
    pub commands: u64,
    /// Voltage commands refused because a loop drives the valve (`control` `pressure` or
    /// `position`); counted in `commands` too.
    pub commands_refused: u64,
    /// `command_voltages` arrays taken, and those refused for a length other than the bank's.
    pub command_arrays: u64,
    pub rejected_arrays: u64,
    /// Pressure setpoints taken (as given or clamped), and those refused (not finite, valve
    /// not in `pressure` mode); `pressure_setpoints` arrays refused for their length.
    pub pressure_setpoints: u64,
    pub pressure_setpoints_refused: u64,
    pub rejected_pressure_arrays: u64,
    /// Joint targets taken (as given or clamped), and those refused (not finite, unknown
    /// joint, joint not in `position` mode).
    pub targets: u64,
    pub targets_refused: u64,
    /// The model's clamped and rejected setpoints, summed over the bank.
    pub clamped: u64,
    pub rejected: u64,
    pub non_finite_outputs: u64,
    /// Whether any valve's watchdog holds the fail-safe setpoint now.
    pub watchdog_tripped: bool,
    pub watchdog_trips: u64,
    /// Stamp of the last tick.
    pub last_stamp: Time,
}

/// What `/diagnostics` shows of one valve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ValveCounts {
    pub commands: u64,
    pub tripped: bool,
    pub trips: u64,
}

/// One valve of the bank and its watchdog.
#[derive(Default)]
struct ValveSlot {
    counts: ValveCounts,
    /// Ticks since the last accepted command.
    since_command: u64,
    /// Armed by the first accepted command (and by none after a reset).
    armed: bool,
    tripped: bool,
    /// The last tick, for `~/step` with 0 ticks.
    last: Option<TickEvent>,
    /// The fail-safe voltage its watchdog applied in the tick being run.
    trip: Option<f64>,
}

impl ValveSlot {
    /// Trips the watchdog if it is due; returns the fail-safe voltage to apply.
    fn watchdog(&mut self, w: &Watchdog, rate_hz: f64) -> Option<f64> {
        let timeout = w.timeout_s;
        if timeout <= 0.0 || !self.armed || self.tripped {
            return None;
        }
        let limit = (timeout * rate_hz).round().max(1.0) as u64;
        if self.since_command < limit {
            return None;
        }
        self.tripped = true;
        self.counts.trips += 1;
        Some(w.failsafe_voltage)
    }
}

/// The deadline series of a timed loop.
#[derive(Debug, Clone, Copy)]
struct Schedule {
    /// Wall time between ticks; `None` when the loop does not wait (`sim` at
    /// real_time_factor 0, `lockstep`).
    period: Option<Duration>,
    /// The next tick's deadline.
    next: Duration,
}

/// The loop's state machine.
pub struct Core {
    slots: Vec<ValveSlot>,
    bank: Bank,
    settings: Settings,
    rate_hz: f64,
    schedule: Schedule,
    /// `tick` of the bank's last output (0 after start and reset; the valves step together).
    last_tick: u64,
    /// Ticks since start, never reset: the simulated clock of `sim` and `lockstep`.
    clock_ticks: u64,
    counts: LoopCounts,
    /// A split recording's seam, asked for by the recording thread.
    seam: Option<Arc<Seam>>,
    /// The `~/follow_joint_trajectory` goal being run.
    follow: Option<follow::Active>,
}

impl Core {
    /// The loop over the bank of `spec` with `settings` (a watchdog per valve); time 0 is the
    /// start of the deadline series.
    ///
    /// # Panics
    /// If `settings` has not one watchdog per valve.
    pub fn new(spec: &BankSpec, settings: Settings) -> Self {
        let bank = Bank::new(spec);
        assert_eq!(
            settings.watchdogs.len(),
            bank.len(),
            "one watchdog per valve"
        );
        let slots = (0..bank.len()).map(|_| ValveSlot::default()).collect();
        let rate_hz = spec.rate_hz();
        let period = wall_period(&settings, rate_hz);
        Core {
            slots,
            bank,
            settings,
            rate_hz,
            schedule: Schedule {
                period,
                next: period.unwrap_or_default(),
            },
            last_tick: 0,
            clock_ticks: 0,
            counts: LoopCounts::default(),
            seam: None,
            follow: None,
        }
    }

    /// The core handing the bank's state to `seam` when asked (a split recording).
    pub fn with_seam(self, seam: Option<Arc<Seam>>) -> Self {
        Core { seam, ..self }
    }

    /// The settings in force.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The bank, with its parameters in force.
    pub fn bank(&self) -> &Bank {
        &self.bank
    }

    /// The tick rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// Each valve's totals, in bank order.
    pub fn valve_counts(&self) -> impl Iterator<Item = ValveCounts> + '_ {
        self.slots.iter().map(|s| ValveCounts {
            tripped: s.tripped,
            ..s.counts
        })
    }

    /// The totals so far.
    pub fn counts(&self) -> LoopCounts {
        LoopCounts {
            watchdog_tripped: self.slots.iter().any(|s| s.tripped),
            ..self.counts
        }
    }

    /// When the next tick is due; `None`: at once (or, in `lockstep`, only through `~/step`).
    pub fn poll_timeout(&self) -> Option<Duration> {
        self.schedule.period.map(|_| self.schedule.next)
    }

    /// Runs the tick due at [`Core::poll_timeout`], started at `now`; returns how late it
    /// started when it had a deadline. A tick starting a period or more late counts as late;
    /// after a stall longer than [`RESYNC_AFTER`] (at least ten periods) the deadline series
    /// skips ahead, counting the skipped ticks as missed, instead of bursting through them.
    pub fn handle_timeout(&mut self, now: Now, out: &mut Vec<Effect>) -> Option<Duration> {
        let lateness = self.schedule.period.map(|period| {
            let late = now.mono.saturating_sub(self.schedule.next);
            if late >= period {
                self.counts.late_ticks += 1;
            }
            if late > RESYNC_AFTER.max(period * 10) {
                let skipped = (late.as_nanos() / period.as_nanos()) as u64;
                self.schedule.next += Duration::from_nanos(period.as_nanos() as u64 * skipped);
                self.counts.missed_ticks += skipped;
                out.push(Effect::Notice(Notice::Resynchronised {
                    skipped_ticks: skipped,
                }));
            }
            self.schedule.next += period;
            late
        });
        self.tick(now.wall, out);
        let period = wall_period(&self.settings, self.rate_hz);
        if period != self.schedule.period {
            // real_time_factor changed: restart the deadline series from now.
            self.schedule = Schedule {
                period,
                next: now.mono + period.unwrap_or_default(),
            };
        }
        lateness
    }

    /// Hands a setpoint to its valve; an accepted one (re)arms the valve's watchdog and
    /// releases its fail-safe. It takes effect at the next tick. A valve that a loop drives
    /// (`control` `pressure` or `position`) refuses it: counted, not handed on.
    pub fn command(&mut self, c: Command, out: &mut Vec<Effect>) {
        self.accept(c, false, out)
    }

    /// [`Core::command`]; `array`: one value of a `command_voltages` array.
    fn accept(&mut self, c: Command, array: bool, out: &mut Vec<Effect>) {
        let Some(slot) = self.slots.get_mut(c.valve) else {
            return;
        };
        self.counts.commands += 1;
        slot.counts.commands += 1;
        if !self.bank.takes_voltage(c.valve) {
            // A loop drives it: the command would be overwritten before the next tick.
            self.counts.commands_refused += 1;
            return;
        }
        let outcome = self.bank.command(c.valve, c.value);
        if outcome != CommandOutcome::Rejected {
            slot.since_command = 0;
            slot.armed = true;
            if slot.tripped {
                slot.tripped = false;
                out.push(Effect::Notice(Notice::WatchdogRecovered {
                    valve: c.valve,
                    voltage: c.value,
                }));
            }
        }
        let event = Event::Command(CommandEvent {
            receive_time: c.receive_time,
            source_time: c.source_time,
            value: c.value,
            effective_tick: self.last_tick + 1,
            outcome,
            array,
        });
        out.push(Effect::Valve {
            valve: c.valve,
            event,
        });
    }

    /// `command_voltages`: one setpoint per valve in bank order, NaN keeping that valve's;
    /// an array of another length is refused as a whole and counted. The array is handed on
    /// (for the recording) before the commands it gives.
    pub fn command_all(&mut self, values: Vec<f64>, c: Command, out: &mut Vec<Effect>) {
        let fits = values.len() == self.slots.len();
        if fits {
            self.counts.command_arrays += 1;
        } else {
            self.counts.rejected_arrays += 1;
        }
        let commands: Vec<(usize, f64)> = match fits {
            true => kept(&values).map(|(valve, &v)| (valve, v)).collect(),
            false => Vec::new(),
        };
        out.push(Effect::Bank(Event::CommandArray {
            receive_time: c.receive_time,
            source_time: c.source_time,
            effective_tick: self.last_tick + 1,
            values,
        }));
        for (valve, value) in commands {
            self.accept(Command { valve, value, ..c }, true, out);
        }
    }

    /// Hands pressure setpoint `pa` (Pa absolute) to valve `valve` in `pressure` mode,
    /// effective from the next tick (received at `receive_time`, sent at `source_time`), and
    /// counts it: taken (as given or clamped to [exhaust, supply]) or refused (not finite,
    /// the valve in another mode, no such valve). The setpoint goes to the sinks as an input.
    pub fn pressure(
        &mut self,
        valve: usize,
        pa: f64,
        receive_time: Time,
        source_time: Option<Time>,
        out: &mut Vec<Effect>,
    ) -> SetpointOutcome {
        let outcome = match valve < self.bank.len() {
            true => self.bank.set_pressure(valve, pa),
            false => SetpointOutcome::WrongMode,
        };
        let counts = &mut self.counts;
        match taken(outcome) {
            true => counts.pressure_setpoints += 1,
            false => counts.pressure_setpoints_refused += 1,
        }
        let setpoint = Setpoint::Pressure { valve, pa };
        self.emit_setpoint(setpoint, outcome, receive_time, source_time, out);
        outcome
    }

    /// `pressure_setpoints`: one pressure setpoint per valve in bank order, NaN keeping that
    /// valve's ([`Core::pressure`] for each other value); an array of another length is
    /// refused as a whole and counted. Returns whether it had the bank's length.
    pub fn pressure_all(
        &mut self,
        values: &[f64],
        receive_time: Time,
        source_time: Option<Time>,
        out: &mut Vec<Effect>,
    ) -> bool {
        if values.len() != self.slots.len() {
            self.counts.rejected_pressure_arrays += 1;
            return false;
        }
        for (valve, &pa) in kept(values) {
            self.pressure(valve, pa, receive_time, source_time, out);
        }
        true
    }

    /// Hands target `t` to joint `joint` (index among the actuated joints) in `position`
    /// mode, effective from the next tick; it holds until the next. Counted as
    /// [`Core::pressure`] counts setpoints (refused: a value not finite, the joint in another
    /// mode, no such joint) and handed to the sinks as an input.
    pub fn target(
        &mut self,
        joint: usize,
        t: JointTarget,
        receive_time: Time,
        source_time: Option<Time>,
        out: &mut Vec<Effect>,
    ) -> SetpointOutcome {
        let outcome = match joint < self.bank.joints().len() {
            true => self.bank.set_target(joint, t),
            false => SetpointOutcome::WrongMode,
        };
        self.count_target(taken(outcome));
        let setpoint = Setpoint::Target { joint, target: t };
        self.emit_setpoint(setpoint, outcome, receive_time, source_time, out);
        outcome
    }

    /// Counts a target the shell refused before it reached the bank (a joint name it does
    /// not know).
    pub fn refuse_target(&mut self) {
        self.count_target(false);
    }

    fn count_target(&mut self, taken: bool) {
        match taken {
            true => self.counts.targets += 1,
            false => self.counts.targets_refused += 1,
        }
    }

    fn emit_setpoint(
        &self,
        setpoint: Setpoint,
        outcome: SetpointOutcome,
        receive_time: Time,
        source_time: Option<Time>,
        out: &mut Vec<Effect>,
    ) {
        out.push(Effect::Bank(Event::Setpoint(SetpointEvent {
            receive_time,
            source_time,
            setpoint,
            effective_tick: self.last_tick + 1,
            outcome,
        })));
    }

    /// Puts a validated update in force from the next tick, announcing each of its changes;
    /// if the bank refuses its plants' changes ([`Bank::set_params`]) nothing changes.
    pub fn configure(&mut self, update: Update, out: &mut Vec<Effect>) {
        let plant = update.plant.iter().map(|(valve, name, value)| Change {
            valve: *valve,
            name,
            value,
        });
        if let Err(e) = self.bank.set_params(plant) {
            let notice = match e {
                BankError::Valve { source, .. } => Notice::ParamsRejectedByModel(source),
                BankError::Joint { joint, source } => Notice::ParamsRejectedByActuator {
                    joint,
                    error: source,
                },
                BankError::NoValve { .. } => unreachable!("a valve of the bank"),
            };
            out.push(Effect::Notice(notice));
            return;
        }
        assert_eq!(update.settings.watchdogs.len(), self.slots.len());
        self.settings = update.settings;
        for (name, value) in update.announce {
            out.push(Effect::Bank(Event::ParamChange(ParamChangeEvent {
                effective_tick: self.last_tick + 1,
                name,
                value,
            })));
        }
    }

    /// Returns every valve to its initial state and disarms the watchdogs; the next tick is
    /// tick 1 again (the simulated clock runs on). Returns the last tick before the reset.
    pub fn reset(&mut self, out: &mut Vec<Effect>) -> u64 {
        let after_tick = self.last_tick;
        self.end_follow(follow::Ending::Reset, out);
        self.bank.reset();
        for slot in &mut self.slots {
            slot.since_command = 0;
            slot.armed = false;
            slot.tripped = false;
            slot.last = None;
        }
        self.last_tick = 0;
        out.push(Effect::Bank(Event::Reset { after_tick }));
        after_tick
    }

    /// `lockstep`: checks a `~/step` request (srv/Step.srv) and applies its inputs, in this order: its
    /// `command_voltage` to every valve (NaN: none), its per-valve voltages and pressure
    /// setpoints (NaN keeps one), its joints' targets; the caller then runs
    /// [`Core::step_tick`] `ticks` times. A request with an array of the wrong size or a joint
    /// the bank does not have is refused as a whole, before anything is applied.
    pub fn begin_step(
        &mut self,
        inputs: &StepRequest,
        receive_time: Time,
        out: &mut Vec<Effect>,
    ) -> Result<u32, StepError> {
        let ticks = inputs.ticks;
        let mode = self.settings.clock_mode;
        if mode != ClockMode::Lockstep {
            return Err(StepError::NeedsLockstep { mode });
        }
        if ticks > MAX_STEP_TICKS {
            return Err(StepError::TooManyTicks { ticks });
        }
        let targets = self.check_step(inputs)?;
        let valves = self.slots.len();
        let command = |valve, value| Command {
            valve,
            value,
            receive_time,
            source_time: None,
        };
        if !inputs.command_voltage.is_nan() {
            for valve in 0..valves {
                self.command(command(valve, inputs.command_voltage), out);
            }
        }
        for (valve, &v) in kept(&inputs.command_voltages) {
            self.command(command(valve, v), out);
        }
        for (valve, &pa) in kept(&inputs.pressure_setpoints) {
            self.pressure(valve, pa, receive_time, None, out);
        }
        for (joint, t) in targets {
            self.target(joint, t, receive_time, None, out);
        }
        Ok(ticks)
    }

    /// The sizes of a `~/step` request's arrays and its joints' names; its targets by joint
    /// index.
    fn check_step(&self, r: &StepRequest) -> Result<Vec<(usize, JointTarget)>, StepError> {
        let size = |field, got: usize, expected: usize| match got == expected {
            true => Ok(()),
            false => Err(StepError::Size {
                field,
                size: got,
                expected: expected.to_string(),
            }),
        };
        let optional = |field, got: usize, expected: usize| match got {
            0 => Ok(()),
            _ => size(field, got, expected),
        };
        let valves = self.slots.len();
        optional("command_voltages", r.command_voltages.len(), valves)?;
        optional("pressure_setpoints", r.pressure_setpoints.len(), valves)?;
        let n = r.joint_names.len();
        size("joint_positions", r.joint_positions.len(), n)?;
        optional("joint_velocities", r.joint_velocities.len(), n)?;
        optional("joint_efforts", r.joint_efforts.len(), n)?;
        let joints = self.bank.joints();
        let or_zero = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(0.0);
        (r.joint_names.iter().enumerate())
            .map(|(i, name)| {
                let joint = (joints.iter().position(|j| j.name == *name)).ok_or_else(|| {
                    StepError::UnknownJoint {
                        name: name.clone(),
                        joints: joints
                            .iter()
                            .map(|j| j.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", "),
                    }
                })?;
                let t = JointTarget {
                    position: r.joint_positions[i],
                    velocity: or_zero(&r.joint_velocities, i),
                    effort: or_zero(&r.joint_efforts, i),
                };
                Ok((joint, t))
            })
            .collect()
    }

    /// `lockstep`: one tick of a `~/step` request.
    pub fn step_tick(&mut self, out: &mut Vec<Effect>) {
        self.tick(Time::default(), out);
    }

    /// The last tick run (0: none since the start or the last reset).
    pub fn last_tick(&self) -> u64 {
        self.last_tick
    }

    /// Every valve's last tick and every joint's state: the reply to `~/step`.
    pub fn last_step(&self) -> Result<StepReply, StepError> {
        let valves = (self.slots.iter())
            .map(|s| s.last.ok_or(StepError::NoTickYet))
            .collect::<Result<_, _>>()?;
        Ok(StepReply {
            valves,
            joints: self.bank.joint_states().to_vec(),
        })
    }

    /// Advances every valve one tick (each watchdog first).
    fn tick(&mut self, wall: Time, out: &mut Vec<Effect>) {
        let rate_hz = self.rate_hz;
        self.clock_ticks += 1;
        let stamp = match self.settings.clock_mode {
            // `wall`: the system time at which the tick starts (the sample's acquisition time).
            ClockMode::Wall => wall,
            // `sim` and `lockstep`: simulated time since start.
            ClockMode::Sim | ClockMode::Lockstep => {
                Time::from_nanos((self.clock_ticks as f64 * 1e9 / rate_hz).round() as i64)
            }
        };
        self.follow_tick(stamp, out);
        // The valves step together: this is tick `last_tick + 1` of each.
        let effective_tick = self.last_tick + 1;
        let watchdogs = &self.settings.watchdogs;
        for (valve, (slot, w)) in self.slots.iter_mut().zip(watchdogs).enumerate() {
            slot.trip = slot.watchdog(w, rate_hz);
            if let Some(v) = slot.trip {
                self.bank.command(valve, v);
            }
        }
        let mut tick = TickEffects {
            slots: &mut self.slots,
            watchdogs,
            counts: &mut self.counts,
            out,
            effective_tick,
            stamp,
            clamped: 0,
            rejected: 0,
        };
        self.bank.step(&mut tick);
        let (clamped, rejected) = (tick.clamped, tick.rejected);
        self.last_tick = effective_tick;
        if self.seam.as_ref().is_some_and(|s| s.offer(&self.bank)) {
            let after_tick = effective_tick;
            out.push(Effect::Bank(Event::Seam { after_tick }));
        }
        let c = &mut self.counts;
        (c.ticks, c.clamped, c.rejected, c.last_stamp) = (c.ticks + 1, clamped, rejected, stamp);
    }
}

/// What one tick hands the sinks, as the bank steps: each valve's watchdog trip and output,
/// then each joint's state.
struct TickEffects<'a> {
    slots: &'a mut [ValveSlot],
    watchdogs: &'a [Watchdog],
    counts: &'a mut LoopCounts,
    out: &'a mut Vec<Effect>,
    effective_tick: u64,
    stamp: Time,
    clamped: u64,
    rejected: u64,
}

impl Events for TickEffects<'_> {
    fn valve(&mut self, valve: usize, output: &Output) {
        let slot = &mut self.slots[valve];
        if let Some(v) = slot.trip {
            self.counts.watchdog_trips += 1;
            let event = Event::WatchdogTrip {
                effective_tick: self.effective_tick,
                failsafe_voltage: v,
            };
            self.out.push(Effect::Valve { valve, event });
            self.out.push(Effect::Notice(Notice::WatchdogTripped {
                valve,
                timeout_s: self.watchdogs[valve].timeout_s,
                failsafe_voltage: v,
            }));
        }
        debug_assert_eq!(output.tick, self.effective_tick);
        slot.since_command = slot.since_command.saturating_add(1);
        self.clamped += output.clamped_commands;
        self.rejected += output.rejected_commands;
        if !output_is_finite(output) {
            self.counts.non_finite_outputs += 1;
        }
        let t = TickEvent {
            output: *output,
            stamp: self.stamp,
        };
        slot.last = Some(t);
        self.out.push(Effect::Valve {
            valve,
            event: Event::Tick(t),
        });
    }

    fn joint(&mut self, joint: usize, state: &JointState) {
        let event = Event::Joint(JointEvent {
            joint,
            tick: self.effective_tick,
            stamp: self.stamp,
            state: *state,
        });
        self.out.push(Effect::Bank(event));
    }
}

/// The values of a per-valve array that are not NaN, with their valve.
fn kept(values: &[f64]) -> impl Iterator<Item = (usize, &f64)> {
    values.iter().enumerate().filter(|(_, v)| !v.is_nan())
}

/// Whether the bank took a setpoint (as given or clamped).
fn taken(outcome: SetpointOutcome) -> bool {
    matches!(
        outcome,
        SetpointOutcome::Accepted | SetpointOutcome::Clamped
    )
}

/// Wall time between ticks in the configured mode; `None` when the loop does not wait.
fn wall_period(settings: &Settings, rate_hz: f64) -> Option<Duration> {
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    match settings.clock_mode {
        ClockMode::Lockstep => None,
        ClockMode::Sim if settings.real_time_factor == 0.0 => None,
        ClockMode::Sim => Some(period.div_f64(settings.real_time_factor)),
        ClockMode::Wall => Some(period),
    }
}

/// Every float the node publishes is finite.
fn output_is_finite(o: &Output) -> bool {
    [
        o.command_voltage,
        o.applied_voltage,
        o.control_force,
        o.spool_position,
        o.spool_velocity,
        o.opening,
        o.mass_flow,
        o.volume_flow,
        o.standard_volume_flow,
        o.pressure_a,
        o.pressure_b,
        o.supply_pressure,
        o.exhaust_pressure,
        o.gas_dynamic_force,
    ]
    .iter()
    .chain(o.edge_mass_flow.iter())
    .all(|x| x.is_finite())
}

pub mod follow;

#[cfg(test)]
pub(crate) mod tests;
