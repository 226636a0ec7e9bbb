//! The per-tick stream of a `simulate` run. The loop feeds every tick to a [`TickSink`]; the
//! CSV writer, the progress bar ([`ProgressSink`]) and any recorder are sinks, combined as
//! tuples, so a second output plugs in without touching the loop. Sinks see the command events
//! ([`ProfileCommand`]: time, voltage, outcome) as well as the outputs, because a recorder logs
//! the command stream, the control loops' inputs handed to the bank ([`LoopInput`]: pressure
//! setpoints and joint targets, which a recorder logs too), and the setpoints of the control
//! loops in force ([`Setpoints`]) with the joint's state before each row. A [`ProfileDriver`] samples the input profile before each step;
//! [`run_ticks`] is the loop of a lone valve, [`tick_count`] a run's length.

use std::io::{self, IsTerminal};
use std::time::{Duration, Instant};

use super::Error;
use crate::cli::profile::Profile;
use crate::model::{Bank, CommandOutcome, JointState, Output, SetpointOutcome, Valve};
/// What a [`LoopInput`] sets: the node's setpoint as it hands it to the bank.
pub use crate::node::sink::Setpoint as LoopSetpoint;

/// Upper bound on the number of output ticks of one run (1e9 ticks is a CSV of ~300 GB).
pub const MAX_TICKS: u64 = 1_000_000_000;

/// A setpoint command sent to the valve before a tick's step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileCommand {
    /// The output tick that first shows the command's effect: the command is given at the start
    /// of that tick's step (same meaning as the node's `CommandEvent::effective_tick`).
    pub effective_tick: u64,
    /// Simulated time at which the command was given (start of that tick), s.
    pub time_s: f64,
    /// The setpoint as sent, V (before clamping or rejection).
    pub voltage: f64,
    /// What the model did with it.
    pub outcome: CommandOutcome,
}

/// A control loop's input handed to the bank before a tick's step (a run with loops): what the
/// node records on its setpoint schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopInput {
    /// As [`ProfileCommand::effective_tick`].
    pub effective_tick: u64,
    /// Simulated time at which it was given (start of that tick), s.
    pub time_s: f64,
    /// What it sets, as handed to the bank (the node's setpoint event carries the same).
    pub setpoint: LoopSetpoint,
}

/// Hand `setpoint` to `bank`, effective from its next step.
pub fn hand_to(bank: &mut Bank, setpoint: LoopSetpoint) -> SetpointOutcome {
    match setpoint {
        LoopSetpoint::Pressure { valve, pa } => bank.set_pressure(valve, pa),
        LoopSetpoint::Target { joint, target } => bank.set_target(joint, target),
    }
}

/// The effective tick and the time, s, of an input given before the step of tick `i` at
/// `rate_hz`: it first shows in that tick's output, given at the tick's start.
pub fn given_before_step(rate_hz: f64, i: u64) -> (u64, f64) {
    (i + 1, i as f64 / rate_hz)
}

/// A consumer of the per-tick stream of a simulation run.
pub trait TickSink {
    /// One output tick: the command event that preceded the step, if any, and the step's output.
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()>;
    /// The run is over (all ticks delivered): flush and finalize.
    fn finish(&mut self) -> io::Result<()>;
    /// An actuated run: the state at the end of the next tick's step of the joint the next
    /// [`Self::tick`]'s valve drives (`None`: it drives none), given just before that tick.
    /// Sinks without joint columns ignore it.
    fn joint(&mut self, _state: Option<&JointState>) {}
    /// The setpoints of the control loops in force during the next tick's step, for the
    /// next [`Self::tick`]'s valve and its joint, given just before that tick. Sinks without
    /// their columns ignore them.
    fn setpoints(&mut self, _setpoints: Setpoints) {}
    /// A control loop's input handed to the bank before the next [`Self::tick`]'s step, in
    /// the order the bank received it. Sinks that record no inputs ignore it.
    fn loop_input(&mut self, _input: &LoopInput) {}
}

/// The setpoints of a row's control loops ([`TickSink::setpoints`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setpoints {
    /// The valve's pressure setpoint, Pa absolute (`None`: it holds none).
    pub pressure: Option<f64>,
    /// Its joint's target position, m or rad (`None`: not in `position` control).
    pub target: Option<f64>,
}

impl<A: TickSink, B: TickSink> TickSink for (A, B) {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        self.0.tick(command, out)?;
        self.1.tick(command, out)
    }
    fn finish(&mut self) -> io::Result<()> {
        self.0.finish()?;
        self.1.finish()
    }
    fn joint(&mut self, state: Option<&JointState>) {
        self.0.joint(state);
        self.1.joint(state);
    }
    fn setpoints(&mut self, setpoints: Setpoints) {
        self.0.setpoints(setpoints);
        self.1.setpoints(setpoints);
    }
    fn loop_input(&mut self, input: &LoopInput) {
        self.0.loop_input(input);
        self.1.loop_input(input);
    }
}

/// An optional sink (`None` ignores the stream).
impl<S: TickSink> TickSink for Option<S> {
    fn tick(&mut self, command: Option<&ProfileCommand>, out: &Output) -> io::Result<()> {
        self.as_mut().map_or(Ok(()), |s| s.tick(command, out))
    }
    fn finish(&mut self) -> io::Result<()> {
        self.as_mut().map_or(Ok(()), |s| s.finish())
    }
    fn joint(&mut self, state: Option<&JointState>) {
        if let Some(s) = self {
            s.joint(state);
        }
    }
    fn setpoints(&mut self, setpoints: Setpoints) {
        if let Some(s) = self {
            s.setpoints(setpoints);
        }
    }
    fn loop_input(&mut self, input: &LoopInput) {
        if let Some(s) = self {
            s.loop_input(input);
        }
    }
}

/// Drives `valve` through `ticks` output ticks of the profile.
///
/// Before each tick's step the profile is sampled at the tick's start time `i / rate_hz`; when
/// the value differs from the last command sent (always at the first tick) it is sent to the
/// valve as a command event, effective for this step. So a step at `at` takes effect in the tick
/// that starts at or after `at`, and the output at the end of that tick shows its first effect.
pub fn run_ticks<S: TickSink + ?Sized>(
    valve: &mut Valve,
    profile: &Profile,
    ticks: u64,
    sink: &mut S,
) -> io::Result<()> {
    let mut driver = ProfileDriver::new(profile);
    for i in 0..ticks {
        let command = driver.before_step(valve, i);
        let out = valve.step();
        sink.tick(command.as_ref(), &out)?;
    }
    sink.finish()
}

/// Feeds a profile to a valve, tick by tick, as [`run_ticks`] describes.
pub struct ProfileDriver<'a> {
    profile: &'a Profile,
    last_sent: Option<u64>,
}

impl<'a> ProfileDriver<'a> {
    pub fn new(profile: &'a Profile) -> Self {
        ProfileDriver {
            profile,
            last_sent: None,
        }
    }

    /// Before the step of tick `i`: sample the profile and send a changed value.
    pub fn before_step(&mut self, valve: &mut Valve, i: u64) -> Option<ProfileCommand> {
        let rate_hz = valve.params().rate_hz;
        self.before_step_with(rate_hz, i, |v| valve.command(v))
    }

    /// As [`Self::before_step`], for a valve at `rate_hz` that `send` hands a setpoint to.
    pub fn before_step_with(
        &mut self,
        rate_hz: f64,
        i: u64,
        send: impl FnOnce(f64) -> CommandOutcome,
    ) -> Option<ProfileCommand> {
        self.sample(rate_hz, i).map(|s| ProfileCommand {
            effective_tick: s.effective_tick,
            time_s: s.time_s,
            voltage: s.value,
            outcome: send(s.value),
        })
    }

    /// Before the step of tick `i` at `rate_hz`: the profile's value, if it differs from the
    /// last one sampled (always at the first tick), to be sent for this step.
    pub fn sample(&mut self, rate_hz: f64, i: u64) -> Option<Sample> {
        let (effective_tick, time_s) = given_before_step(rate_hz, i);
        let value = self.profile.voltage_at(time_s);
        (self.last_sent != Some(value.to_bits())).then(|| {
            self.last_sent = Some(value.to_bits());
            Sample {
                effective_tick,
                time_s,
                value,
            }
        })
    }
}

/// A profile's value to send before a step ([`ProfileDriver::sample`]), in its unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// As [`ProfileCommand::effective_tick`].
    pub effective_tick: u64,
    /// Simulated time of the sample (start of the tick), s.
    pub time_s: f64,
    pub value: f64,
}

/// Progress bar on stderr, shown only when stderr is a terminal and the run has already taken
/// more than a second of wall time (short runs stay silent).
pub struct ProgressSink {
    total: u64,
    done: u64,
    started: Instant,
    bar: Option<indicatif::ProgressBar>,
    enabled: bool,
}

impl ProgressSink {
    /// Ticks between wall-clock checks (keeps `Instant::now` off the per-tick path).
    const CHECK_EVERY: u64 = 4096;

    pub fn new(total: u64) -> Self {
        ProgressSink {
            total,
            done: 0,
            started: Instant::now(),
            bar: None,
            enabled: io::stderr().is_terminal(),
        }
    }
}

impl TickSink for ProgressSink {
    fn tick(&mut self, _command: Option<&ProfileCommand>, _out: &Output) -> io::Result<()> {
        self.done += 1;
        if !self.enabled || !self.done.is_multiple_of(Self::CHECK_EVERY) {
            return Ok(());
        }
        match &self.bar {
            Some(bar) => bar.set_position(self.done),
            None if self.started.elapsed() > Duration::from_secs(1) => {
                let bar = indicatif::ProgressBar::new(self.total)
                    .with_style(
                        indicatif::ProgressStyle::with_template(
                            "{elapsed_precise} [{bar:40}] {pos}/{len} ticks, eta {eta}",
                        )
                        .expect("static template"),
                    )
                    .with_elapsed(self.started.elapsed());
                bar.set_position(self.done);
                self.bar = Some(bar);
            }
            None => {}
        }
        Ok(())
    }

    fn finish(&mut self) -> io::Result<()> {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
        Ok(())
    }
}

/// The number of output ticks for `duration` seconds at `rate_hz`.
pub fn tick_count(duration: f64, rate_hz: f64) -> Result<u64, Error> {
    let ticks = (duration * rate_hz).round();
    if duration.is_finite() && ticks >= 1.0 && ticks <= MAX_TICKS as f64 {
        Ok(ticks as u64)
    } else {
        Err(Error::Duration {
            value: duration,
            rate_hz,
        })
    }
}
