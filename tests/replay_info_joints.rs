//! `valve_sim replay --info` on recordings with actuated joints: each joint's control mode
//! (`position` when its valves' recorded `control` is `position`, else `valves`) and its
//! range (the end stops of the actuator rebuilt from the recorded parameters, exact, in the
//! units of its `joint_states`).

mod common;
mod record_common;

use std::path::{Path, PathBuf};

use common::text;
use record_common::*;
use valve_sim::model::actuator::table::{actuator_of, params_of};
use valve_sim::model::{Actuator, ParamValue, ValveParams};
use valve_sim::record::{
    Compression, JointRun, Joints, Recorder, RunInfo, TerminalTopicNames, TopicNames, ValveRun,
};

/// The joint `name` of kind `kind` with `edit` applied to its preset, on `valves`, as the node
/// writes it.
fn joint(name: &str, kind: &str, valves: Vec<usize>, edit: impl Fn(&mut Actuator)) -> JointRun {
    let mut actuator = actuator_of(kind).unwrap();
    edit(&mut actuator);
    JointRun {
        name: name.into(),
        actuator: kind.into(),
        preset: None,
        valves,
        params: params_of(&actuator)
            .map(|p| (p.name.to_string(), (p.get)(&actuator).unwrap()))
            .collect(),
    }
}

fn valve_params(chambers: i64, control: &str) -> ValveParams {
    let mut p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    p.set("chambers", &ParamValue::I64(chambers)).unwrap();
    p.set("substeps", &ParamValue::I64(10)).unwrap();
    p.set("control", &ParamValue::Str(control.into())).unwrap();
    p
}

/// `info` recorded with no step (the metadata is what `--info` reads); `replay --info`'s output.
fn info_of(dir: &Path, info: &RunInfo) -> String {
    let rec = Recorder::create(&options(dir, Compression::Zstd), info).unwrap();
    rec.finish().unwrap();
    let path: PathBuf = dir.join("run.mcap");
    let o = common::run(&["replay", "--info", path.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    out
}

/// The muscle pair elbow of a terminal, `flexor` and `extensor` at `control`.
fn elbow(control: &str, edit: impl Fn(&mut Actuator)) -> RunInfo {
    let valves = ["flexor", "extensor"].map(|n| ValveRun {
        name: n.to_string(),
        params: valve_params(1, control),
        topics: TopicNames::for_valve("/arm", "valve_sim", n),
    });
    RunInfo {
        node_name: "valve_sim".into(),
        namespace: "/arm".into(),
        valves: valves.into(),
        terminal: Some(TerminalTopicNames::for_node("/arm")),
        joints: Some(Joints {
            topic: "/arm/joint_states".into(),
            joints: vec![joint("elbow", "muscle_pair", vec![0, 1], edit)],
        }),
        ..info("lockstep")
    }
}

/// The range `--info` prints for a joint with these end stops.
fn range(actuator: Actuator, unit: &str) -> String {
    let (lo, hi) = actuator.limits().unwrap();
    format!("range {lo:?}..{hi:?} {unit}")
}

#[test]
fn info_names_a_position_controlled_muscle_pair_and_its_range_from_the_recorded_parameters() {
    let tmp = tempfile::tempdir().unwrap();
    // A pulley of 25 mm instead of the preset's 20 mm: the range is the recorded pair's.
    let edit = |a: &mut Actuator| {
        let Actuator::MusclePair(p) = a else {
            unreachable!()
        };
        p.pulley_radius = 0.025;
    };
    let out = info_of(tmp.path(), &elbow("position", edit));
    let mut pair = actuator_of("muscle_pair").unwrap();
    edit(&mut pair);
    let (lo, hi) = pair.limits().unwrap();
    assert!(lo < 0.0 && hi > 0.0, "{lo}..{hi}");
    let expected = format!("    control position, {}", range(pair, "rad"));
    assert!(
        out.lines().any(|l| l == expected),
        "no `{expected}` in\n{out}"
    );
    assert_ne!(
        range(pair, "rad"),
        range(actuator_of("muscle_pair").unwrap(), "rad")
    );
}

#[test]
fn info_says_a_joint_of_voltage_valves_is_driven_by_its_valves() {
    let tmp = tempfile::tempdir().unwrap();
    let out = info_of(tmp.path(), &elbow("voltage", |_| {}));
    let expected = format!(
        "    control valves, {}",
        range(actuator_of("muscle_pair").unwrap(), "rad")
    );
    assert!(
        out.lines().any(|l| l == expected),
        "no `{expected}` in\n{out}"
    );
}

#[test]
fn info_names_a_position_controlled_cylinder_and_its_stroke() {
    let tmp = tempfile::tempdir().unwrap();
    let mut run = info("lockstep");
    run.valves[0].params = valve_params(2, "position");
    run.joints = Some(Joints {
        topic: "/left/joint_states".into(),
        joints: vec![joint("cylinder", "cylinder", vec![0], |_| {})],
    });
    let out = info_of(tmp.path(), &run);
    let cylinder = actuator_of("cylinder").unwrap();
    assert_eq!(cylinder.limits().unwrap().0, 0.0);
    let expected = format!("    control position, {}", range(cylinder, "m"));
    assert!(
        out.lines().any(|l| l == expected),
        "no `{expected}` in\n{out}"
    );
}
