use super::*;
use crate::model::actuator::cylinder::Cylinder;
use crate::model::Actuator;

fn joints() -> Vec<JointSpec> {
    let j = |name: &str, valve| JointSpec {
        name: name.into(),
        valves: vec![valve],
        actuator: Actuator::Cylinder(Cylinder::dsnu_25()),
    };
    vec![j("x", 0), j("y", 1)]
}

fn point(t: f64, p: &[f64], v: &[f64], a: &[f64]) -> PointDraft {
    PointDraft {
        positions: p.to_vec(),
        velocities: v.to_vec(),
        accelerations: a.to_vec(),
        effort: vec![],
        time_from_start: t,
    }
}

fn draft(points: Vec<PointDraft>) -> TrajectoryDraft {
    TrajectoryDraft {
        joint_names: vec!["x".into()],
        points,
        ..Default::default()
    }
}

fn build(d: &TrajectoryDraft) -> Result<Trajectory, TrajectoryError> {
    Trajectory::new(d, &joints(), |j| j == 0)
}

fn at(t: &Trajectory, time: f64, start: Sample) -> Sample {
    let mut out = [Sample::default()];
    t.sample(time, &[start], &mut out);
    out[0]
}

const START: Sample = Sample {
    position: 0.01,
    velocity: 0.02,
    acceleration: 0.0,
};

/// The knots of a three-point goal of each kind, and the values either side of each knot.
fn check_exact_and_continuous(t: &Trajectory, points: &[PointDraft]) {
    assert_eq!(at(t, 0.0, START).position, START.position);
    for p in points {
        let s = at(t, p.time_from_start, START);
        assert!((s.position - p.positions[0]).abs() < 1e-12, "{s:?} {p:?}");
        if let Some(&v) = p.velocities.first() {
            assert!((s.velocity - v).abs() < 1e-12, "{s:?} {p:?}");
        }
        let eps = 1e-7;
        let (before, after) = (
            at(t, p.time_from_start - eps, START),
            at(t, p.time_from_start + eps, START),
        );
        assert!(
            (before.position - after.position).abs() < 1e-6,
            "{before:?} {after:?}"
        );
    }
}

#[test]
fn linear_segments_meet_their_knots_with_the_segment_velocity() {
    let points = vec![point(1.0, &[0.05], &[], &[]), point(3.0, &[0.09], &[], &[])];
    let t = build(&draft(points.clone())).unwrap();
    assert_eq!(t.interpolation(0), Interpolation::Linear);
    check_exact_and_continuous(&t, &points);
    let mid = at(&t, 2.0, START);
    assert!((mid.position - 0.07).abs() < 1e-12);
    assert!((mid.velocity - 0.02).abs() < 1e-12);
    // From the start state to the first point.
    assert!((at(&t, 0.5, START).position - 0.03).abs() < 1e-12);
    // After the last point: the last point, at rest.
    assert_eq!(
        at(&t, 9.0, START),
        Sample {
            position: 0.09,
            ..Sample::default()
        }
    );
}

#[test]
fn cubic_segments_meet_positions_and_velocities_at_their_knots() {
    let points = vec![
        point(1.0, &[0.05], &[0.1], &[]),
        point(2.5, &[0.08], &[0.0], &[]),
    ];
    let t = build(&draft(points.clone())).unwrap();
    assert_eq!(t.interpolation(1), Interpolation::Cubic);
    check_exact_and_continuous(&t, &points);
    // The first segment starts with the joint's velocity.
    assert!((at(&t, 0.0, START).velocity - START.velocity).abs() < 1e-12);
    let eps = 1e-7;
    let (b, a) = (at(&t, 1.0 - eps, START), at(&t, 1.0 + eps, START));
    assert!((b.velocity - a.velocity).abs() < 1e-5, "{b:?} {a:?}");
}

#[test]
fn quintic_segments_meet_accelerations_at_their_knots() {
    let points = vec![
        point(1.0, &[0.05], &[0.1], &[0.3]),
        point(2.0, &[0.08], &[0.0], &[-0.2]),
    ];
    let t = build(&draft(points.clone())).unwrap();
    assert_eq!(t.interpolation(1), Interpolation::Quintic);
    check_exact_and_continuous(&t, &points);
    for p in &points {
        let s = at(&t, p.time_from_start - 1e-9, START);
        assert!(
            (s.acceleration - p.accelerations[0]).abs() < 1e-5,
            "{s:?} {p:?}"
        );
    }
    // The start: the joint's position and velocity, acceleration 0.
    let s0 = at(&t, 0.0, START);
    assert!((s0.velocity - START.velocity).abs() < 1e-12);
    assert!(s0.acceleration.abs() < 1e-12);
}

#[test]
fn a_first_point_at_time_zero_is_the_first_sample() {
    let t = build(&draft(vec![point(0.0, &[0.1], &[], &[])])).unwrap();
    assert_eq!(at(&t, 0.0, START).position, 0.1);
}

#[test]
fn sampling_is_deterministic() {
    let points = vec![
        point(0.7, &[0.05], &[0.1], &[0.3]),
        point(1.9, &[0.08], &[0.0], &[0.0]),
    ];
    let t = build(&draft(points)).unwrap();
    let run = || {
        (0..3000)
            .map(|k| at(&t, k as f64 * 1e-3, START).position.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn malformed_goals_name_the_field_the_value_and_the_range() {
    let e = |d: TrajectoryDraft| build(&d).unwrap_err();
    let err = e(draft(vec![
        point(1.0, &[0.05], &[], &[]),
        point(1.0, &[0.06], &[], &[]),
    ]));
    assert!(matches!(
        err,
        TrajectoryError::TimeNotIncreasing { point: 1, .. }
    ));
    assert!(
        err.to_string().contains("points[1].time_from_start = 1 s"),
        "{err}"
    );
    let err = e(draft(vec![point(1.0, &[0.05, 0.0], &[], &[])]));
    assert!(
        err.to_string()
            .contains("points[0].positions has 2 values: expected 1"),
        "{err}"
    );
    let err = e(draft(vec![point(1.0, &[0.05], &[0.0, 0.0], &[])]));
    assert!(matches!(
        err,
        TrajectoryError::WrongSize {
            field: "velocities",
            ..
        }
    ));
    let err = e(draft(vec![point(1.0, &[0.5], &[], &[])]));
    let (lo, hi) = joints()[0].actuator.limits().unwrap();
    assert_eq!(
        err,
        TrajectoryError::OutOfRange {
            point: 0,
            joint: 0,
            name: "x".into(),
            value: 0.5,
            lo,
            hi
        }
    );
    assert!(err.to_string().contains("outside its range"), "{err}");
    let err = e(draft(vec![point(1.0, &[f64::NAN], &[], &[])]));
    assert!(matches!(err, TrajectoryError::NotFinite { .. }));
    let err = e(draft(vec![point(1.0, &[0.05], &[0.2], &[])]));
    assert!(matches!(err, TrajectoryError::MovingAtEnd { .. }));
    assert_eq!(e(draft(vec![])), TrajectoryError::NoPoints);
    let mut d = draft(vec![point(1.0, &[0.05], &[], &[])]);
    d.goal_tolerance = vec![ToleranceDraft {
        name: "x".into(),
        position: -2.0,
        ..Default::default()
    }];
    assert!(e(d.clone()).to_string().contains("position = -2"));
    d.goal_tolerance[0].name = "y".into();
    assert!(matches!(e(d), TrajectoryError::ToleranceJoint { .. }));
}

#[test]
fn unknown_joints_and_joints_not_in_position_mode_are_joint_errors() {
    let mut d = draft(vec![point(1.0, &[0.05], &[], &[])]);
    d.joint_names = vec!["z".into()];
    let err = build(&d).unwrap_err();
    assert!(err.joints(), "{err}");
    assert!(err.to_string().contains("joints: x, y"), "{err}");
    d.joint_names = vec!["y".into()];
    let err = build(&d).unwrap_err();
    assert!(matches!(err, TrajectoryError::NotPositionControlled { .. }) && err.joints());
    d.joint_names = vec![];
    assert!(!build(&d).unwrap_err().joints());
}

#[test]
fn tolerances_follow_jtc_defaults_and_special_values() {
    let mut d = draft(vec![point(1.0, &[0.05], &[], &[])]);
    let t = build(&d).unwrap();
    let tol = t.tolerances();
    assert_eq!(tol.path[0], Tolerance::default());
    assert_eq!(tol.goal[0].velocity, STOPPED_VELOCITY_TOLERANCE);
    assert_eq!(tol.goal_time, 0.0);
    d.goal_tolerance = vec![ToleranceDraft {
        name: "x".into(),
        position: 0.001,
        velocity: ERASE_TOLERANCE,
        acceleration: 0.0,
    }];
    d.goal_time_tolerance = 0.5;
    let t = build(&d).unwrap();
    assert_eq!(t.tolerances().goal[0].position, 0.001);
    assert_eq!(t.tolerances().goal[0].velocity, 0.0);
    assert_eq!(t.tolerances().goal_time, 0.5);
}

#[test]
fn verdicts_follow_jtc_order() {
    let mut d = draft(vec![point(1.0, &[0.05], &[], &[])]);
    d.path_tolerance = vec![ToleranceDraft {
        name: "x".into(),
        position: 0.01,
        ..Default::default()
    }];
    d.goal_tolerance = vec![ToleranceDraft {
        name: "x".into(),
        position: 0.001,
        ..Default::default()
    }];
    d.goal_time_tolerance = 0.2;
    let t = build(&d).unwrap();
    let s = |p: f64| Sample {
        position: p,
        ..Sample::default()
    };
    let desired = [s(0.05)];
    assert_eq!(
        t.verdict(0.5, false, &desired, &[s(0.045)]),
        Verdict::Running
    );
    assert_eq!(
        t.verdict(0.5, false, &desired, &[s(0.03)]),
        Verdict::PathViolated { joint: 0 }
    );
    // Past the end the path is not checked; the goal is, within goal_time.
    assert_eq!(
        t.verdict(1.1, false, &desired, &[s(0.03)]),
        Verdict::Running
    );
    assert_eq!(
        t.verdict(1.3, false, &desired, &[s(0.03)]),
        Verdict::GoalViolated { joint: 0 }
    );
    assert_eq!(
        t.verdict(1.0, false, &desired, &[s(0.0505)]),
        Verdict::Succeeded
    );
    // The goal's first sample checks the path even past the end.
    assert_eq!(
        t.verdict(1.0, true, &desired, &[s(0.03)]),
        Verdict::PathViolated { joint: 0 }
    );
    // The default goal velocity tolerance: not at rest, not done (goal_time 0 waits).
    d.goal_time_tolerance = 0.0;
    let t = build(&d).unwrap();
    let moving = Sample {
        velocity: 0.1,
        ..s(0.05)
    };
    assert_eq!(t.verdict(5.0, false, &desired, &[moving]), Verdict::Running);
}
