//! The active goal under simulated time.

use super::*;
use crate::model::trajectory::{PointDraft, ToleranceDraft, TrajectoryDraft};
use crate::model::ControlMode;
use crate::node::rt::core::tests::{cylinder_core_in, voltage_step};
use crate::node::rt::ClockMode;
use crate::node::sink::{Event, Setpoint};

fn goal(id: u64, to: f64, at: f64, edit: impl FnOnce(&mut TrajectoryDraft)) -> Goal {
    let mut d = TrajectoryDraft {
        joint_names: vec!["cylinder".into()],
        points: vec![PointDraft {
            positions: vec![to],
            time_from_start: at,
            ..Default::default()
        }],
        ..Default::default()
    };
    edit(&mut d);
    let c = cylinder_core_in(ClockMode::Lockstep, ControlMode::Position);
    let trajectory = Trajectory::new(&d, c.bank().joints(), |_| true).unwrap();
    Goal {
        id,
        trajectory,
        start: None,
    }
}

fn run(c: &mut Core, ticks: usize, out: &mut Vec<Effect>) {
    c.begin_step(&voltage_step(f64::NAN, ticks as u32), Time::default(), out)
        .unwrap();
    for _ in 0..ticks {
        c.step_tick(out);
    }
}

fn endings(out: &[Effect]) -> Vec<(u64, Ending)> {
    out.iter()
        .filter_map(|e| match e {
            Effect::Follow(Report::Ended { id, ending }) => Some((*id, *ending)),
            _ => None,
        })
        .collect()
}

fn targets(out: &[Effect]) -> Vec<JointTarget> {
    out.iter()
        .filter_map(|e| match e {
            Effect::Bank(Event::Setpoint(s)) => match s.setpoint {
                Setpoint::Target { target, .. } => Some(target),
                _ => None,
            },
            _ => None,
        })
        .collect()
}

#[test]
fn a_goal_is_sampled_every_tick_into_targets_handed_on_as_inputs_and_succeeds() {
    let mut c = cylinder_core_in(ClockMode::Lockstep, ControlMode::Position);
    let mut out = Vec::new();
    c.follow(goal(1, 0.05, 0.5, |_| {}), &mut out);
    run(&mut c, 500, &mut out);
    let t = targets(&out);
    assert_eq!(t.len(), 500, "one target a tick");
    // Linear from the rest position 0 to 0.05 m in 0.5 s: 0.1 m/s.
    assert!((t[249].position - 0.025).abs() < 1e-3, "{:?}", t[249]);
    assert!((t[249].velocity - 0.1).abs() < 1e-9, "{:?}", t[249]);
    let feedback = (out.iter())
        .filter(|e| matches!(e, Effect::Follow(Report::Feedback(_))))
        .count();
    assert_eq!(feedback, 500 / 20, "50 Hz at 1 kHz");
    run(&mut c, 2500, &mut out);
    assert_eq!(endings(&out), vec![(1, Ending::Succeeded)]);
    let x = c.bank().joint_states()[0].position;
    assert!(x > 0.04, "the piston followed: {x}");
    assert_eq!(
        c.bank().targets().next().unwrap().position,
        0.05,
        "holds the last point"
    );
}

#[test]
fn a_new_goal_preempts_and_a_cancel_holds_the_joint_where_it_is() {
    let mut c = cylinder_core_in(ClockMode::Lockstep, ControlMode::Position);
    let mut out = Vec::new();
    c.follow(goal(1, 0.08, 2.0, |_| {}), &mut out);
    run(&mut c, 300, &mut out);
    c.follow(goal(2, 0.02, 2.0, |_| {}), &mut out);
    assert_eq!(endings(&out), vec![(1, Ending::Preempted)]);
    run(&mut c, 300, &mut out);
    out.clear();
    c.cancel_follow(1, &mut out);
    assert!(endings(&out).is_empty(), "not the running goal");
    c.cancel_follow(2, &mut out);
    assert_eq!(endings(&out), vec![(2, Ending::Canceled)]);
    let held = targets(&out)[0];
    assert_eq!(held.position, c.bank().joint_states()[0].position);
    assert_eq!(held.velocity, 0.0);
    out.clear();
    run(&mut c, 10, &mut out);
    assert!(targets(&out).is_empty(), "no goal runs");
}

#[test]
fn path_and_goal_tolerances_abort() {
    let mut c = cylinder_core_in(ClockMode::Lockstep, ControlMode::Position);
    let mut out = Vec::new();
    let tight = |field: &mut Vec<ToleranceDraft>| {
        field.push(ToleranceDraft {
            name: "cylinder".into(),
            position: 1e-6,
            ..Default::default()
        })
    };
    c.follow(
        goal(1, 0.08, 0.2, |d| tight(&mut d.path_tolerance)),
        &mut out,
    );
    run(&mut c, 200, &mut out);
    assert!(matches!(
        endings(&out)[..],
        [(1, Ending::PathViolated { joint: 0 })]
    ));
    out.clear();
    let g = goal(2, 0.02, 0.1, |d| {
        tight(&mut d.goal_tolerance);
        d.goal_time_tolerance = 0.05;
    });
    c.follow(g, &mut out);
    run(&mut c, 300, &mut out);
    match endings(&out)[..] {
        [(2, Ending::GoalViolated { joint: 0, late })] => assert!(late > 0.05 && late < 0.052),
        ref e => panic!("{e:?}"),
    }
}

#[test]
fn a_stamped_goal_waits_for_its_stamp_and_an_old_one_ends_at_once() {
    let mut c = cylinder_core_in(ClockMode::Lockstep, ControlMode::Position);
    let mut out = Vec::new();
    let mut g = goal(1, 0.05, 0.1, |_| {});
    g.start = Some(Time::from_nanos(200_000_000));
    c.follow(g, &mut out);
    run(&mut c, 199, &mut out);
    assert!(targets(&out).is_empty(), "before its stamp");
    run(&mut c, 1, &mut out);
    assert_eq!(targets(&out).len(), 1);
    let mut g = goal(2, 0.05, 0.1, |_| {});
    g.start = Some(Time::from_nanos(50_000_000));
    c.follow(g, &mut out);
    out.clear();
    run(&mut c, 1, &mut out);
    assert!(matches!(endings(&out)[..], [(2, Ending::OldHeader { .. })]));
}

#[test]
fn a_reset_ends_the_goal() {
    let mut c = cylinder_core_in(ClockMode::Lockstep, ControlMode::Position);
    let mut out = Vec::new();
    c.follow(goal(1, 0.05, 0.5, |_| {}), &mut out);
    run(&mut c, 10, &mut out);
    c.reset(&mut out);
    assert_eq!(endings(&out), vec![(1, Ending::Reset)]);
}
