//! The loop's decisions under simulated time: no sleeping, no clock.

use std::time::Duration;

use super::*;
use crate::model::actuator::table;
use crate::model::{
    Actuated, CommandOutcome, JointDraft, Valve, ValveParams, ValveSpec, DEFAULT_PRESET,
};

/// The default preset's parameters (it runs at 1 kHz).
fn default_params() -> ValveParams {
    ValveParams::preset(DEFAULT_PRESET).unwrap()
}

/// The bank of valves `names` (one unnamed valve for `[""]`), each at the default preset
/// edited by `edit(index, params)`, driving `joints`.
pub(crate) fn bank(
    names: &[&str],
    edit: impl Fn(usize, &mut ValveParams),
    joints: Vec<JointDraft>,
) -> BankSpec {
    let valves = (names.iter().enumerate())
        .map(|(i, name)| {
            let mut params = default_params();
            edit(i, &mut params);
            ValveSpec {
                name: name.to_string(),
                params,
            }
        })
        .collect();
    BankSpec::new(valves, joints).unwrap()
}

/// The node's defaults for a bank of `valves` in `mode`: real time, no watchdog, fail-safe
/// 5 V.
fn settings(mode: ClockMode, valves: usize) -> Settings {
    let watchdog = Watchdog {
        timeout_s: 0.0,
        failsafe_voltage: 5.0,
    };
    Settings {
        clock_mode: mode,
        real_time_factor: 1.0,
        watchdogs: vec![watchdog; valves],
    }
}

/// The loop over `spec` in `mode`, its settings edited.
pub(crate) fn core_of(spec: &BankSpec, mode: ClockMode, edit: impl FnOnce(&mut Settings)) -> Core {
    let mut s = settings(mode, spec.valves().len());
    edit(&mut s);
    Core::new(spec, s)
}

/// One valve at the default preset in `mode`, its settings edited.
fn core(mode: ClockMode, edit: impl FnOnce(&mut Settings)) -> Core {
    core_of(&bank(&[""], |_, _| {}, Vec::new()), mode, edit)
}

/// An update of `c` that changes only the plants.
fn plant_update(c: &Core, plant: Vec<(usize, &'static str, ParamValue)>) -> Update {
    Update {
        settings: c.settings().clone(),
        plant,
        announce: Vec::new(),
    }
}

const P: Duration = Duration::from_millis(1);

/// `n` periods of 1 ms.
fn p(n: u64) -> Duration {
    Duration::from_nanos(1_000_000 * n)
}

fn at(mono: Duration) -> Now {
    Now {
        mono,
        wall: Time::default(),
    }
}

fn command(value: f64) -> Command {
    Command {
        valve: 0,
        value,
        receive_time: Time::default(),
        source_time: None,
    }
}

/// Runs the next tick exactly at its deadline.
fn on_time(c: &mut Core, out: &mut Vec<Effect>) -> Option<Duration> {
    let deadline = c.poll_timeout().expect("a timed loop");
    c.handle_timeout(at(deadline), out)
}

/// A loop with watchdog `command_timeout` that has received the setpoint 7.5 V.
fn commanded(mode: ClockMode, command_timeout: f64) -> (Core, Vec<Effect>) {
    let mut c = core(mode, |s| s.watchdogs[0].timeout_s = command_timeout);
    let mut out = Vec::new();
    c.command(command(7.5), &mut out);
    (c, out)
}

/// Changes `real_time_factor` (no parameter-change events).
fn set_factor(c: &mut Core, factor: f64, out: &mut Vec<Effect>) {
    let mut settings = c.settings().clone();
    settings.real_time_factor = factor;
    let update = Update {
        settings,
        ..Update::default()
    };
    c.configure(update, out);
}

/// Runs `n` ticks, each at its deadline.
fn run(c: &mut Core, n: usize, out: &mut Vec<Effect>) {
    for _ in 0..n {
        on_time(c, out);
    }
}

fn ticks(out: &[Effect]) -> Vec<TickEvent> {
    out.iter()
        .filter_map(|e| match e {
            Effect::Valve {
                event: Event::Tick(t),
                ..
            } => Some(*t),
            _ => None,
        })
        .collect()
}

fn resyncs(out: &[Effect]) -> Vec<u64> {
    out.iter()
        .filter_map(|e| match e {
            Effect::Notice(Notice::Resynchronised { skipped_ticks }) => Some(*skipped_ticks),
            _ => None,
        })
        .collect()
}

fn trips(out: &[Effect]) -> Vec<(usize, u64, f64)> {
    out.iter()
        .filter_map(|e| match e {
            Effect::Valve {
                valve,
                event:
                    Event::WatchdogTrip {
                        effective_tick,
                        failsafe_voltage,
                    },
            } => Some((*valve, *effective_tick, *failsafe_voltage)),
            _ => None,
        })
        .collect()
}

#[test]
fn deadlines_are_absolute_and_a_tick_less_than_a_period_late_is_not_late() {
    let mut c = core(ClockMode::Wall, |_| {});
    let mut out = Vec::new();
    assert_eq!(c.poll_timeout(), Some(P));
    for n in 1..=5 {
        // Waking 0.9 periods late does not shift the series.
        let late = c.handle_timeout(at(p(n) + P.mul_f64(0.9)), &mut out);
        assert_eq!(late, Some(P.mul_f64(0.9)));
        assert_eq!(c.poll_timeout(), Some(p(n + 1)));
    }
    assert_eq!(c.counts().late_ticks, 0);
    assert_eq!(c.counts().ticks, 5);
    assert_eq!(ticks(&out).len(), 5);
}

#[test]
fn a_tick_starting_a_period_late_counts_as_late_and_the_next_catches_up() {
    let mut c = core(ClockMode::Wall, |_| {});
    let mut out = Vec::new();
    on_time(&mut c, &mut out);
    // Deadline 2 ms, started at 3 ms: one period late.
    assert_eq!(c.handle_timeout(at(p(3)), &mut out), Some(P));
    assert_eq!(c.counts().late_ticks, 1);
    // The next deadline (3 ms) has already passed: the loop runs it at once, on time.
    assert_eq!(c.poll_timeout(), Some(p(3)));
    assert_eq!(c.handle_timeout(at(p(3)), &mut out), Some(Duration::ZERO));
    assert_eq!(c.counts().late_ticks, 1);
    assert_eq!(c.counts().missed_ticks, 0);
    assert!(resyncs(&out).is_empty());
}

#[test]
fn a_stall_longer_than_resync_after_skips_ahead_once_and_counts_missed_ticks() {
    let mut c = core(ClockMode::Wall, |_| {});
    let mut out = Vec::new();
    on_time(&mut c, &mut out);
    // Deadline 2 ms; the thread stalls and wakes 150.3 ms after it.
    let woke = p(2) + Duration::from_micros(150_300);
    let late = c.handle_timeout(at(woke), &mut out);
    assert_eq!(late, Some(Duration::from_micros(150_300)));
    assert_eq!(resyncs(&out), [150]);
    assert_eq!(c.counts().missed_ticks, 150);
    assert_eq!(c.counts().late_ticks, 1);
    // Realigned on the original grid: 2 ms + 150 skipped + this tick.
    assert_eq!(c.poll_timeout(), Some(p(153)));
    assert_eq!(on_time(&mut c, &mut out), Some(Duration::ZERO));
    assert_eq!(resyncs(&out), [150], "one notice per stall");
    // A second stall adds its own skipped ticks.
    let deadline = c.poll_timeout().unwrap();
    c.handle_timeout(at(deadline + Duration::from_millis(200)), &mut out);
    assert_eq!(resyncs(&out), [150, 200]);
    assert_eq!(c.counts().missed_ticks, 350);
    assert_eq!(c.poll_timeout(), Some(deadline + p(201)));
    // Missed ticks never ran: the model only advanced once per call.
    assert_eq!(c.counts().ticks, 4);
    assert_eq!(ticks(&out).last().unwrap().output.tick, 4);
}

#[test]
fn a_stall_of_resync_after_or_less_is_caught_up_tick_by_tick() {
    let mut c = core(ClockMode::Wall, |_| {});
    let mut out = Vec::new();
    on_time(&mut c, &mut out);
    // Deadline 2 ms, woken exactly RESYNC_AFTER late: no skipping, the loop bursts through
    // the 100 overdue deadlines, each late by one period less.
    let woke = p(2) + RESYNC_AFTER;
    let mut lateness = Vec::new();
    while c.poll_timeout().unwrap() <= woke {
        lateness.push(c.handle_timeout(at(woke), &mut out).unwrap());
    }
    assert_eq!(lateness.len(), 101);
    assert_eq!(lateness[0], RESYNC_AFTER);
    assert_eq!(lateness[100], Duration::ZERO);
    assert_eq!(c.counts().late_ticks, 100);
    assert_eq!(c.counts().missed_ticks, 0);
    assert!(resyncs(&out).is_empty());
}

#[test]
fn resynchronising_waits_for_at_least_ten_periods() {
    // sim at real_time_factor 0.05: 20 ms of wall time per tick, so ten periods are 200 ms.
    let mut c = core(ClockMode::Sim, |s| s.real_time_factor = 0.05);
    let mut out = Vec::new();
    let period = c.poll_timeout().unwrap();
    assert_eq!(period, Duration::from_millis(20));
    c.handle_timeout(at(period + Duration::from_millis(150)), &mut out);
    assert!(resyncs(&out).is_empty());
    assert_eq!(c.counts().late_ticks, 1);
    let deadline = c.poll_timeout().unwrap();
    c.handle_timeout(at(deadline + Duration::from_millis(250)), &mut out);
    assert_eq!(resyncs(&out), [12]);
    assert_eq!(c.counts().missed_ticks, 12);
}

#[test]
fn wall_ticks_are_stamped_with_the_system_time_they_start_at() {
    let mut c = core(ClockMode::Wall, |_| {});
    let mut out = Vec::new();
    let wall = Time::from_nanos(1_765_000_000_123_456_789);
    c.handle_timeout(Now { mono: P, wall }, &mut out);
    assert_eq!(ticks(&out)[0].stamp, wall);
    assert_eq!(c.counts().last_stamp, wall);
}

#[test]
fn wall_watchdog_trips_after_command_timeout_of_simulated_time_and_recovers() {
    let mut c = core(ClockMode::Wall, |s| {
        s.watchdogs[0].timeout_s = 0.05;
        s.watchdogs[0].failsafe_voltage = 2.0;
    });
    let mut out = Vec::new();
    // Not armed before the first command.
    run(&mut c, 100, &mut out);
    assert!(trips(&out).is_empty());
    c.command(command(7.5), &mut out);
    out.clear();
    // 50 ticks (50 ms at 1 kHz) after the command took effect at tick 101.
    run(&mut c, 200, &mut out);
    assert_eq!(trips(&out), [(0, 151, 2.0)]);
    let t = ticks(&out);
    assert_eq!(t[49].output.tick, 150);
    assert_eq!(t[49].output.applied_voltage, 7.5);
    assert_eq!(
        t[50].output.applied_voltage, 2.0,
        "fail-safe applied at the trip's tick"
    );
    assert!(out.iter().any(|e| matches!(
        e,
        Effect::Notice(Notice::WatchdogTripped { valve: 0, timeout_s, failsafe_voltage })
            if *timeout_s == 0.05 && *failsafe_voltage == 2.0
    )));
    assert!(c.counts().watchdog_tripped);
    assert_eq!(c.counts().watchdog_trips, 1);
    // A rejected command does not release it; an accepted one does, at the next tick.
    out.clear();
    c.command(command(f64::NAN), &mut out);
    assert!(c.counts().watchdog_tripped);
    c.command(command(6.0), &mut out);
    assert!(matches!(
        out[..],
        [
            Effect::Valve { .. },
            Effect::Notice(Notice::WatchdogRecovered {
                valve: 0,
                voltage: 6.0
            }),
            Effect::Valve { .. }
        ]
    ));
    assert!(!c.counts().watchdog_tripped);
    on_time(&mut c, &mut out);
    assert_eq!(ticks(&out)[0].output.applied_voltage, 6.0);
    // And re-arms: it trips again 50 ticks later.
    run(&mut c, 60, &mut out);
    assert_eq!(trips(&out), [(0, 351, 2.0)]);
    assert_eq!(c.counts().watchdog_trips, 2);
}

#[test]
fn a_command_timeout_of_zero_never_trips() {
    let (mut c, mut out) = commanded(ClockMode::Wall, 0.0);
    run(&mut c, 1000, &mut out);
    assert!(trips(&out).is_empty());
}

/// What one tick's effects say, in order.
fn kinds(out: &[Effect]) -> Vec<(&'static str, u64)> {
    out.iter()
        .map(|e| match e {
            Effect::Valve {
                event: Event::Command(c),
                ..
            } => ("command", c.effective_tick),
            Effect::Bank(Event::ParamChange(p)) => ("param", p.effective_tick),
            Effect::Valve {
                event: Event::Tick(t),
                ..
            } => ("tick", t.output.tick),
            _ => ("other", 0),
        })
        .collect()
}

#[test]
fn a_command_and_a_parameter_change_before_one_tick_take_effect_at_it_in_queue_order() {
    for command_first in [true, false] {
        let mut c = core(ClockMode::Wall, |_| {});
        let mut out = Vec::new();
        run(&mut c, 3, &mut out);
        let before = ticks(&out)[2].output;
        assert_ne!(before.supply_pressure, 5e5);
        out.clear();
        let mut new = plant_update(&c, vec![(0, "supply_pressure", ParamValue::F64(5e5))]);
        new.announce = vec![("supply_pressure".into(), ParamValue::F64(5e5))];
        if command_first {
            c.command(command(7.5), &mut out);
            c.configure(new, &mut out);
        } else {
            c.configure(new, &mut out);
            c.command(command(7.5), &mut out);
        }
        on_time(&mut c, &mut out);
        let expected = if command_first {
            [("command", 4), ("param", 4), ("tick", 4)]
        } else {
            [("param", 4), ("command", 4), ("tick", 4)]
        };
        assert_eq!(kinds(&out), expected);
        let after = ticks(&out)[0].output;
        assert_eq!(after.supply_pressure, 5e5);
        assert_eq!(after.command_voltage, 7.5);
        assert_eq!(c.bank().params()[0].supply_pressure, 5e5);
    }
}

#[test]
fn parameters_the_model_rejects_change_nothing() {
    let mut c = core(ClockMode::Wall, |_| {});
    let mut out = Vec::new();
    let mut bad = default_params();
    (bad.substeps, bad.rate_hz) = (1, 1.0);
    let expected = Valve::new(bad).unwrap_err();
    let changes = vec![
        (0, "substeps", ParamValue::I64(1)),
        (0, "rate_hz", ParamValue::F64(1.0)),
    ];
    c.configure(plant_update(&c, changes), &mut out);
    assert!(matches!(
        &out[..],
        [Effect::Notice(Notice::ParamsRejectedByModel(e))] if *e == expected
    ));
    assert_eq!(c.bank().params()[0].substeps, default_params().substeps);
}

#[test]
fn sim_runs_at_real_time_factor_with_simulated_stamps() {
    let mut c = core(ClockMode::Sim, |s| s.real_time_factor = 2.0);
    let mut out = Vec::new();
    assert_eq!(c.poll_timeout(), Some(P / 2));
    for _ in 0..4 {
        // Woken late, stamped on time: the stamp is simulated time.
        let deadline = c.poll_timeout().unwrap();
        c.handle_timeout(at(deadline + P / 4), &mut out);
    }
    assert_eq!(c.poll_timeout(), Some(p(5) / 2));
    let stamps: Vec<i64> = ticks(&out).iter().map(|t| t.stamp.to_nanos()).collect();
    assert_eq!(stamps, [1_000_000, 2_000_000, 3_000_000, 4_000_000]);
}

#[test]
fn a_changed_real_time_factor_restarts_the_deadline_series() {
    let mut c = core(ClockMode::Sim, |s| s.real_time_factor = 1.0);
    let mut out = Vec::new();
    on_time(&mut c, &mut out);
    set_factor(&mut c, 4.0, &mut out);
    // The tick at 2 ms still ran on the old series; the next is a quarter period after it.
    let woke = p(2) + Duration::from_micros(300);
    c.handle_timeout(at(woke), &mut out);
    assert_eq!(c.poll_timeout(), Some(woke + P / 4));
    // 0: as fast as possible, no deadlines, nothing is late.
    set_factor(&mut c, 0.0, &mut out);
    c.handle_timeout(at(woke), &mut out);
    assert_eq!(c.poll_timeout(), None);
    assert_eq!(c.handle_timeout(at(p(10_000)), &mut out), None);
    assert_eq!(c.counts().late_ticks, 0);
    // Back to real time: a new series starting at the tick that saw the change.
    set_factor(&mut c, 1.0, &mut out);
    c.handle_timeout(at(p(20_000)), &mut out);
    assert_eq!(c.poll_timeout(), Some(p(20_001)));
    assert_eq!(c.counts().late_ticks, 0);
}

#[test]
fn reset_restarts_ticks_at_one_disarms_the_watchdog_and_keeps_the_clock() {
    let (mut c, mut out) = commanded(ClockMode::Sim, 0.005);
    run(&mut c, 10, &mut out);
    assert!(c.counts().watchdog_tripped);
    out.clear();
    assert_eq!(c.reset(&mut out), 10);
    assert!(matches!(
        out[..],
        [Effect::Bank(Event::Reset { after_tick: 10 })]
    ));
    assert!(!c.counts().watchdog_tripped);
    c.command(command(f64::NAN), &mut out); // rejected: does not arm
    run(&mut c, 20, &mut out);
    assert!(
        trips(&out).is_empty(),
        "disarmed until the next accepted command"
    );
    let t = ticks(&out);
    assert_eq!(t[0].output.tick, 1);
    assert_eq!(
        t[0].stamp.to_nanos(),
        11_000_000,
        "the simulated clock is never reset"
    );
    assert!(matches!(
        out[1],
        Effect::Valve {
            event: Event::Command(CommandEvent {
                effective_tick: 1,
                outcome: CommandOutcome::Rejected,
                ..
            }),
            ..
        }
    ));
}

/// A `~/step` request of `ticks` ticks at `command_voltage` (NaN keeps the setpoints).
pub(crate) fn voltage_step(command_voltage: f64, ticks: u32) -> StepRequest {
    StepRequest {
        command_voltage,
        ticks,
        ..StepRequest::default()
    }
}

/// Runs `~/step` at `command` for `ticks` ticks: the first valve's last tick.
fn step(
    c: &mut Core,
    command: f64,
    ticks: u32,
    out: &mut Vec<Effect>,
) -> Result<TickEvent, StepError> {
    for _ in 0..c.begin_step(&voltage_step(command, ticks), Time::default(), out)? {
        c.step_tick(out);
    }
    Ok(c.last_step()?.valves[0])
}

#[test]
fn lockstep_advances_only_through_step_with_simulated_stamps() {
    let mut c = core(ClockMode::Lockstep, |_| {});
    let mut out = Vec::new();
    assert_eq!(c.poll_timeout(), None);
    assert!(matches!(
        step(&mut c, f64::NAN, 0, &mut out),
        Err(StepError::NoTickYet)
    ));
    let t = step(&mut c, 7.5, 30, &mut out).unwrap();
    assert_eq!(t.output.tick, 30);
    assert_eq!(t.stamp.to_nanos(), 30_000_000);
    assert_eq!(step(&mut c, f64::NAN, 0, &mut out).unwrap(), t);
    assert!(matches!(
        step(&mut c, 5.0, MAX_STEP_TICKS + 1, &mut out),
        Err(StepError::TooManyTicks { ticks }) if ticks == MAX_STEP_TICKS + 1
    ));
    assert_eq!(c.counts().ticks, 30, "a refused step runs nothing");
    let mut w = core(ClockMode::Wall, |_| {});
    assert!(matches!(
        step(&mut w, 5.0, 1, &mut out),
        Err(StepError::NeedsLockstep {
            mode: ClockMode::Wall
        })
    ));
}

/// A terminal of valves `names` at the default preset in `mode`.
fn terminal(mode: ClockMode, names: &[&str], edit: impl FnOnce(&mut Settings)) -> Core {
    core_of(&bank(names, |_, _| {}, Vec::new()), mode, edit)
}

#[test]
fn each_valve_of_a_bank_ticks_together_and_has_its_own_watchdog() {
    let mut c = terminal(ClockMode::Wall, &["a", "b"], |s| {
        s.watchdogs.iter_mut().for_each(|w| w.timeout_s = 0.005)
    });
    let mut out = Vec::new();
    c.command(
        Command {
            valve: 1,
            ..command(7.5)
        },
        &mut out,
    );
    run(&mut c, 10, &mut out);
    assert_eq!(trips(&out), [(1, 6, 5.0)]);
    let per_valve: Vec<(usize, u64)> = out
        .iter()
        .filter_map(|e| match e {
            Effect::Valve {
                valve,
                event: Event::Tick(t),
            } => Some((*valve, t.output.tick)),
            _ => None,
        })
        .take(4)
        .collect();
    assert_eq!(per_valve, [(0, 1), (1, 1), (0, 2), (1, 2)]);
    assert_eq!(c.counts().ticks, 10);
    // An index outside the bank is ignored.
    out.clear();
    c.command(
        Command {
            valve: 2,
            ..command(7.5)
        },
        &mut out,
    );
    assert!(out.is_empty());
    assert_eq!(c.counts().commands, 1);
}

/// The valves' last applied voltages, in bank order.
fn applied(out: &[Effect]) -> Vec<f64> {
    let mut last = Vec::new();
    for e in out {
        if let Effect::Valve {
            valve,
            event: Event::Tick(t),
        } = e
        {
            last.resize(last.len().max(valve + 1), f64::NAN);
            last[*valve] = t.output.applied_voltage;
        }
    }
    last
}

#[test]
fn a_terminal_s_valves_have_their_own_parameters_watchdogs_and_commands() {
    let names = ["flexor", "extensor", "wrist"];
    let spec = bank(
        &names,
        |i, p| {
            if i == 0 {
                p.supply_pressure = 5e5;
            }
        },
        Vec::new(),
    );
    let mut c = core_of(&spec, ClockMode::Sim, |s| {
        s.watchdogs[1] = Watchdog {
            timeout_s: 0.01,
            failsafe_voltage: 3.0,
        }
    });
    let pressures: Vec<f64> = (c.bank().params().iter())
        .map(|p| p.supply_pressure)
        .collect();
    assert_eq!(pressures[0], 5e5);
    assert!(pressures[1] != 5e5 && pressures[1] == pressures[2]);
    let mut out = Vec::new();
    let at = |valve, value| Command {
        valve,
        ..command(value)
    };
    c.command(at(1, 7.0), &mut out);
    c.command(at(2, 6.0), &mut out);
    c.handle_timeout(at_time(0), &mut out);
    // Each valve answers only its own command; valve 0 keeps the closed centre.
    assert_eq!(applied(&out), [5.0, 7.0, 6.0]);
    // Only the extensor's watchdog is set: 10 ticks at 1 kHz after its command took effect.
    for _ in 0..20 {
        c.handle_timeout(at_time(0), &mut out);
    }
    assert_eq!(trips(&out), [(1, 11, 3.0)]);
    assert_eq!(applied(&out), [5.0, 3.0, 6.0]);
    let counts: Vec<ValveCounts> = c.valve_counts().collect();
    assert_eq!(
        counts
            .iter()
            .map(|v| (v.commands, v.tripped, v.trips))
            .collect::<Vec<_>>(),
        [(0, false, 0), (1, true, 1), (1, false, 0)]
    );
    // `states` and the reply to `~/step` come from one tick of the whole bank.
    assert_eq!(ticks(&out).len(), 21 * 3);
}

fn at_time(ms: u64) -> Now {
    at(p(ms))
}

#[test]
fn command_voltages_set_every_valve_at_once_nan_keeps_one_and_a_wrong_length_is_refused() {
    let mut c = terminal(ClockMode::Sim, &["a", "b", "c"], |_| {});
    let mut out = Vec::new();
    c.command_all(vec![6.0, 7.0, 8.0], command(f64::NAN), &mut out);
    c.handle_timeout(at_time(0), &mut out);
    assert_eq!(applied(&out), [6.0, 7.0, 8.0]);
    c.command_all(vec![1.0, f64::NAN, 2.0], command(f64::NAN), &mut out);
    c.handle_timeout(at_time(0), &mut out);
    assert_eq!(applied(&out), [1.0, 7.0, 2.0]);
    out.clear();
    for wrong in [vec![9.0, 9.0], vec![9.0; 4], vec![]] {
        c.command_all(wrong, command(f64::NAN), &mut out);
    }
    // Each refused array is still handed on (the recording keeps it), with no commands.
    let arrays: Vec<usize> = out
        .iter()
        .map(|e| match e {
            Effect::Bank(Event::CommandArray { values, .. }) => values.len(),
            e => panic!("only arrays, got {e:?}"),
        })
        .collect();
    assert_eq!(arrays, [2, 4, 0]);
    c.handle_timeout(at_time(0), &mut out);
    assert_eq!(applied(&out), [1.0, 7.0, 2.0]);
    let n = c.counts();
    assert_eq!((n.command_arrays, n.rejected_arrays, n.commands), (2, 3, 5));
}

#[test]
fn a_terminal_step_drives_every_valve_and_answers_with_the_first_and_reset_resets_all() {
    let mut c = terminal(ClockMode::Lockstep, &["a", "b"], |_| {});
    let mut out = Vec::new();
    c.command(
        Command {
            valve: 1,
            ..command(9.0)
        },
        &mut out,
    );
    let first = step(&mut c, 7.5, 3, &mut out).unwrap();
    assert_eq!((first.output.tick, first.output.applied_voltage), (3, 7.5));
    assert_eq!(applied(&out), [7.5, 7.5]);
    step(&mut c, f64::NAN, 1, &mut out).unwrap();
    c.reset(&mut out);
    out.clear();
    let after = step(&mut c, f64::NAN, 1, &mut out).unwrap();
    assert_eq!(after.output.tick, 1);
    assert_eq!(
        applied(&out),
        [5.0, 5.0],
        "every valve back to its initial state"
    );
}

#[test]
fn a_parameter_the_model_refuses_for_one_valve_changes_no_valve() {
    let mut c = terminal(ClockMode::Sim, &["a", "b"], |_| {});
    let mut out = Vec::new();
    let changes = vec![
        (0, "supply_pressure", ParamValue::F64(5e5)),
        (1, "substeps", ParamValue::I64(1)),
        (1, "rate_hz", ParamValue::F64(1.0)),
    ];
    c.configure(plant_update(&c, changes), &mut out);
    assert!(matches!(
        &out[..],
        [Effect::Notice(Notice::ParamsRejectedByModel(_))]
    ));
    assert_ne!(c.bank().params()[0].supply_pressure, 5e5);
    out.clear();
    c.handle_timeout(at_time(0), &mut out);
    let first = ticks(&out)[0];
    assert_ne!(first.output.supply_pressure, 5e5, "valve a rolled back");
}

/// The joint ticks of `out`: (joint index, tick, state).
fn joint_ticks(out: &[Effect]) -> Vec<(usize, u64, JointState)> {
    out.iter()
        .filter_map(|e| match e {
            Effect::Bank(Event::Joint(j)) => Some((j.joint, j.tick, j.state)),
            _ => None,
        })
        .collect()
}

/// The single valve (two chambers) on a DSNU-25 cylinder at 10 substeps (the cylinder
/// needs 9 at 1 kHz with the default preset).
fn cylinder_core(mode: ClockMode) -> Core {
    cylinder_core_in(mode, crate::model::ControlMode::Voltage)
}

/// [`cylinder_core`] with its valve in `control` mode.
pub(crate) fn cylinder_core_in(mode: ClockMode, control: crate::model::ControlMode) -> Core {
    let cylinder = JointDraft {
        name: "cylinder".into(),
        valves: vec![String::new()],
        actuator: table::actuator_of("cylinder").unwrap(),
    };
    let spec = bank(
        &[""],
        |_, p| (p.substeps, p.chambers, p.control) = (10, 2, control),
        vec![cylinder],
    );
    core_of(&spec, mode, |_| {})
}

#[test]
fn an_actuated_slot_steps_the_model_s_actuated_system_bit_for_bit() {
    let mut c = cylinder_core(ClockMode::Lockstep);
    let mut reference = {
        let j = &c.bank().joints()[0];
        Actuated::new(c.bank().params(), j.actuator).unwrap()
    };
    let mut out = Vec::new();
    c.begin_step(&voltage_step(8.0, 30), Time::default(), &mut out)
        .unwrap();
    reference.command(0, 8.0);
    for _ in 0..30 {
        c.step_tick(&mut out);
    }
    let want: Vec<_> = (0..30).map(|_| reference.step()).collect();
    let valve: Vec<Output> = ticks(&out).iter().map(|t| t.output).collect();
    assert_eq!(valve, want.iter().map(|o| o.valves[0]).collect::<Vec<_>>());
    let joints = joint_ticks(&out);
    let states: Vec<JointState> = want.iter().map(|o| o.joint.unwrap()).collect();
    assert_eq!(joints.iter().map(|j| j.2).collect::<Vec<_>>(), states);
    assert_eq!(joints[29].0, 0);
    assert_eq!(joints[29].1, 30);
    // The piston moved out and the joint tick follows its valve's tick.
    assert!(states[29].position > 0.0 && states[29].velocity > 0.0);
    let last_two: Vec<bool> = out[out.len() - 2..]
        .iter()
        .map(|e| matches!(e, Effect::Bank(Event::Joint(_))))
        .collect();
    assert_eq!(last_two, [false, true]);
}

#[test]
fn an_actuated_slot_takes_a_new_load_refuses_a_bad_one_and_resets() {
    let mut c = cylinder_core(ClockMode::Wall);
    let mut out = Vec::new();
    c.command(command(8.0), &mut out);
    run(&mut c, 20, &mut out);
    let load = |c: &Core, x: f64| plant_update(c, vec![(0, "load_force", ParamValue::F64(x))]);
    let (heavy, light) = (load(&c, 250.0), load(&c, 0.0));
    let mut twin = cylinder_core(ClockMode::Wall);
    twin.command(command(8.0), &mut Vec::new());
    run(&mut twin, 20, &mut Vec::new());
    c.configure(heavy, &mut out);
    twin.configure(light, &mut Vec::new());
    out.clear();
    let mut twin_out = Vec::new();
    run(&mut c, 20, &mut out);
    run(&mut twin, 20, &mut twin_out);
    let (a, b) = (joint_ticks(&out), joint_ticks(&twin_out));
    // 250 N against the piston slows it: a lower speed after 20 ms.
    assert!(a[19].2.velocity < b[19].2.velocity - 1e-3, "{a:?} vs {b:?}");
    // An out-of-range load is refused by the actuator, nothing changes.
    let before = c.bank().joints().to_vec();
    out.clear();
    c.configure(load(&c, 1e9), &mut out);
    assert!(matches!(
        out[..],
        [Effect::Notice(Notice::ParamsRejectedByActuator { .. })]
    ));
    assert_eq!(c.bank().joints(), &before[..]);
    // Reset: the piston (out by millimetres) back at rest: the first tick is a fresh loop's
    // (same load).
    assert!(a[19].2.position > 1e-3);
    c.reset(&mut out);
    out.clear();
    run(&mut c, 1, &mut out);
    let spec = BankSpec::new(
        vec![ValveSpec {
            name: String::new(),
            params: c.bank().params()[0].clone(),
        }],
        vec![JointDraft {
            name: "cylinder".into(),
            valves: vec![String::new()],
            actuator: c.bank().joints()[0].actuator,
        }],
    )
    .unwrap();
    let mut fresh = core_of(&spec, ClockMode::Wall, |_| {});
    let mut fresh_out = Vec::new();
    run(&mut fresh, 1, &mut fresh_out);
    assert_eq!(joint_ticks(&out), joint_ticks(&fresh_out));
}

#[test]
fn a_muscle_pair_spans_two_valves_of_a_terminal_and_moves_its_joint() {
    muscle_pair_swings(&["flexor", "extensor", "spare"]);
}

/// The pair's valves are its flexor and extensor, wherever they stand in `valves` (regression:
/// a joint's outputs assigned to its valves in bank order, not in the actuator's).
#[test]
fn a_muscle_pair_drives_its_valves_in_its_own_order_not_the_banks() {
    muscle_pair_swings(&["extensor", "spare", "flexor"]);
}

/// A terminal of `valves` (flexor, extensor and spare in some order) with joint `elbow` on
/// flexor and extensor: the joint flexes when the flexor fills, extends when the extensor does,
/// and each valve's ticks are its own.
fn muscle_pair_swings(valves: &[&str]) {
    let elbow = JointDraft {
        name: "elbow".into(),
        valves: vec!["flexor".into(), "extensor".into()],
        actuator: table::actuator_of("muscle_pair").unwrap(),
    };
    let named = |n: &str| valves.iter().position(|v| *v == n).unwrap();
    let one_chamber = [named("flexor"), named("extensor")];
    let spec = bank(
        valves,
        |i, p| {
            p.substeps = 8;
            if one_chamber.contains(&i) {
                p.chambers = 1;
            }
        },
        vec![elbow],
    );
    let mut c = core_of(&spec, ClockMode::Lockstep, |_| {});
    let at = |name: &str| valves.iter().position(|v| *v == name).unwrap();
    let mut out = Vec::new();
    let mut swing = |c: &mut Core, flexor: f64, extensor: f64| {
        out.clear();
        let mut array = vec![5.0; 3];
        (array[at("flexor")], array[at("extensor")]) = (flexor, extensor);
        c.command_all(array, command(0.0), &mut out);
        for _ in 0..300 {
            c.step_tick(&mut out);
        }
        let j = joint_ticks(&out);
        assert_eq!(j.len(), 300);
        assert_eq!(ticks(&out).len(), 900);
        // The filled muscle's valve shows the supply pressure in its chamber, the other's not.
        let pressure = |name: &str| {
            let last = out.iter().rev().find_map(|e| match e {
                Effect::Valve {
                    valve,
                    event: Event::Tick(t),
                } if *valve == at(name) => Some(t.output.pressure_a),
                _ => None,
            });
            last.unwrap()
        };
        let (filled, vented) = if flexor > extensor {
            ("flexor", "extensor")
        } else {
            ("extensor", "flexor")
        };
        assert!(
            pressure(filled) > 5e5 && pressure(vented) < 2e5,
            "{valves:?}"
        );
        j[299].2.position
    };
    let flexed = swing(&mut c, 10.0, 0.0);
    let extended = swing(&mut c, 0.0, 10.0);
    assert!(flexed > 0.05 && extended < -0.05, "{flexed} {extended}");
}

/// A split recording's seam: the loop hands the state over once per request, after the step
/// (its outputs first), and the state is the bank's after that step.
#[test]
fn a_requested_state_comes_after_the_steps_outputs_and_is_the_banks() {
    let spec = bank(&["a", "b"], |_, _| {}, Vec::new());
    let seam = Arc::new(Seam::default());
    let mut core = core_of(&spec, ClockMode::Lockstep, |_| {}).with_seam(Some(seam.clone()));
    let mut out = Vec::new();
    let seams = |out: &[Effect]| {
        (out.iter())
            .filter(|e| matches!(e, Effect::Bank(Event::Seam { .. })))
            .count()
    };
    core.step_tick(&mut out);
    assert_eq!(seams(&out), 0, "none asked for");
    let c = Command {
        valve: 1,
        value: 8.0,
        receive_time: Time::default(),
        source_time: None,
    };
    core.command(c, &mut out);
    seam.request();
    out.clear();
    core.step_tick(&mut out);
    assert!(
        matches!(
            out.last(),
            Some(Effect::Bank(Event::Seam { after_tick: 2 }))
        ),
        "{out:?}"
    );
    seam.with_state(|s| assert_eq!(*s, core.bank().state()));
    out.clear();
    core.step_tick(&mut out);
    assert_eq!(seams(&out), 0, "one state per request");
}

mod setpoints;
