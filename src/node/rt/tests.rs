//! The driver in `lockstep`: what reaches the sinks and the shared counters.

use std::sync::{atomic::Ordering::Relaxed, Arc};

use super::core::tests::{bank, core_of, voltage_step};
use super::*;
use crate::model::CommandOutcome;
use crate::node::sink::{CommandEvent, Event, RecordReceivers, RecordSinks, Sink};

/// One valve at the default preset in lock-step, its watchdog at 10 ms.
fn lockstep_loop() -> (Loop, Arc<LoopStats>, RecordReceivers) {
    let spec = bank(&[""], |_, _| {}, Vec::new());
    let mut settings = core_of(&spec, ClockMode::Lockstep, |_| {})
        .settings()
        .clone();
    settings.watchdogs[0].timeout_s = 0.01;
    let (sinks, rx) = RecordSinks::bounded(100_000, 100_000);
    let (_ctl_tx, ctl_rx) = std::sync::mpsc::sync_channel(1);
    let (ntx, _nrx) = Sink::bounded(16);
    let stats = Arc::new(LoopStats::default());
    let wiring = Wiring {
        sinks: Sinks::new(None, Some(sinks)),
        stats: stats.clone(),
        control: ctl_rx,
        notices: ntx,
        stop: Arc::default(),
        seam: None,
    };
    let l = Loop::new(&spec, settings, OsRequests::default(), wiring);
    (l, stats, rx)
}

#[test]
fn lockstep_is_deterministic() {
    let run = || {
        let (mut l, _, _rx) = lockstep_loop();
        let mut states = Vec::new();
        for (v, n) in [(7.5, 30), (f64::NAN, 5), (2.5, 40), (1e9, 3), (-3.0, 2)] {
            states.push(l.step(&voltage_step(v, n)).unwrap().valves[0].output);
        }
        states
    };
    let bits = |states: &[crate::model::Output]| -> Vec<Vec<u64>> {
        let of = |o: &crate::model::Output| {
            [
                o.spool_position,
                o.spool_velocity,
                o.mass_flow,
                o.pressure_a,
                o.pressure_b,
            ]
            .map(f64::to_bits)
            .to_vec()
        };
        states.iter().map(of).collect()
    };
    let (a, b) = (run(), run());
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a, b);
    assert_eq!(a[0].tick, 30);
    assert_eq!(a[4].tick, 80);
}

#[test]
fn events_carry_effective_ticks_and_watchdog_trips() {
    let (mut l, stats, rx) = lockstep_loop();
    l.step(&voltage_step(7.5, 3)).unwrap();
    // 0.01 s at the preset's rate, then the watchdog applies the fail-safe.
    let limit = (0.01 * l.core.rate_hz()).round() as u32;
    l.step(&voltage_step(f64::NAN, limit + 2)).unwrap();
    assert!(stats.watchdog_tripped.load(Relaxed));
    assert_eq!(stats.watchdog_trips.load(Relaxed), 1);
    assert_eq!(stats.ticks.load(Relaxed), limit as u64 + 5);
    assert_eq!(stats.commands.load(Relaxed), 1);
    let inputs: Vec<Event> = rx.inputs.try_iter().map(|r| r.event).collect();
    assert!(matches!(
        inputs[0],
        Event::Command(CommandEvent {
            value: 7.5,
            effective_tick: 1,
            outcome: CommandOutcome::Accepted,
            ..
        })
    ));
    let trip = inputs
        .iter()
        .find_map(|e| match e {
            Event::WatchdogTrip { effective_tick, .. } => Some(*effective_tick),
            _ => None,
        })
        .unwrap();
    assert_eq!(trip, limit as u64 + 1);
    // Every tick reached the output queue, in order, each numbered with its step.
    let ticks: Vec<(u64, u64)> = (rx.outputs.try_iter())
        .filter_map(|r| match r.event {
            Event::Tick(t) => Some((r.step, t.output.tick)),
            _ => None,
        })
        .collect();
    let ticks: Vec<u64> = (ticks.iter())
        .map(|&(step, tick)| {
            assert_eq!(step + 1, tick, "no reset: step = tick - 1");
            tick
        })
        .collect();
    assert_eq!(ticks, (1..=limit as u64 + 5).collect::<Vec<_>>());
    // A command recovers.
    l.step(&voltage_step(6.0, 1)).unwrap();
    assert!(!stats.watchdog_tripped.load(Relaxed));
}

#[test]
fn step_needs_lockstep_and_bounds_ticks() {
    let (mut l, _, _rx) = lockstep_loop();
    let e = l.step(&voltage_step(5.0, MAX_STEP_TICKS + 1)).unwrap_err();
    assert!(e.to_string().contains("ticks"), "{e}");
    l.core = core_of(&bank(&[""], |_, _| {}, Vec::new()), ClockMode::Wall, |_| {});
    let e = l.step(&voltage_step(5.0, 1)).unwrap_err();
    assert!(e.to_string().contains("lockstep"), "{e}");
}

#[test]
fn joint_commands_select_joints_by_name_and_refuse_unknown_names_and_bad_sizes() {
    let joints = ["elbow".to_string(), "wrist".to_string()];
    let msg = |name: &[&str], position: Vec<f64>, velocity: Vec<f64>| JointState {
        name: name.iter().map(|n| n.to_string()).collect(),
        position,
        velocity,
        ..JointState::default()
    };
    let (targets, unknown) = targets_of(
        &msg(
            &["wrist", "knee", "elbow"],
            vec![0.1, 0.2, 0.3],
            vec![1.0, 2.0, 3.0],
        ),
        &joints,
    );
    let t = |position, velocity| JointTarget {
        position,
        velocity,
        effort: 0.0,
    };
    assert_eq!(targets, [(1, t(0.1, 1.0)), (0, t(0.3, 3.0))]);
    assert_eq!(unknown, 1);
    // A velocity of another length is left out, not refused; a position of another length
    // refuses the message.
    let (targets, unknown) = targets_of(&msg(&["elbow"], vec![0.5], vec![1.0, 2.0]), &joints);
    assert_eq!((targets, unknown), (vec![(0, t(0.5, 0.0))], 0));
    let (targets, unknown) = targets_of(&msg(&["elbow", "wrist"], vec![0.5], vec![]), &joints);
    assert_eq!((targets.len(), unknown), (0, 2));
}
