//! Comparing a recorded output message with the re-simulated one, bit for bit, and saying
//! where they first differ ([`Divergence`]: topic, step, field, both values).

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::model::{JointState, Output};
use crate::msgs::{
    self, Float64, FluidPressure, Header, TickMessages, Time, ValveState, ValveStateArray,
};

use super::super::meta::RunInfo;
use super::super::topics::Role;
use super::super::{cdr, Error};
use super::{decode, Divergence};

/// Where a recorded output is: (topic, log time, model step).
pub(super) type At<'a> = (&'a str, u64, u64);

/// Compare a terminal's recorded `states` with the ones recomputed from `outs` (one per
/// valve, in order): the divergence names the first valve that differs.
pub(super) fn compare_states(
    names: &[String],
    (topic, log_time, step): At,
    outs: &[Output],
    data: &[u8],
) -> Result<Option<Divergence>, Error> {
    let rec: ValveStateArray = decode(topic, step as u32, data)?;
    let diverged =
        |valve: Option<&String>, what| diverged(valve.cloned(), (topic, log_time, step), what);
    if rec.names != names || rec.states.len() != outs.len() {
        let (a, b) = (
            to_json(&(&rec.names, rec.states.len())),
            to_json(&(&names, outs.len())),
        );
        let what = (
            "(names, number of states)".into(),
            a.to_string(),
            b.to_string(),
        );
        return Ok(Some(diverged(None, what)));
    }
    let ours = ValveStateArray {
        header: rec.header.clone(),
        names: names.to_vec(),
        states: rec
            .states
            .iter()
            .zip(outs)
            .map(|(s, o)| ValveState::from_output(o, s.header.clone()))
            .collect(),
    };
    if cdr::encode(&ours) == data {
        return Ok(None);
    }
    let differs = |(r, o): &(&ValveState, &ValveState)| cdr::encode(*r) != cdr::encode(*o);
    let Some((i, (r, o))) = rec
        .states
        .iter()
        .zip(&ours.states)
        .enumerate()
        .find(|(_, p)| differs(p))
    else {
        let what = ("header".into(), to_json(&rec.header).to_string(), "".into());
        return Ok(Some(diverged(None, what)));
    };
    let what = first_difference("", &to_json(r), &to_json(o)).unwrap_or_else(bit_pattern);
    Ok(Some(diverged(Some(&names[i]), what)))
}

/// Compare a recorded `joint_states` with the one recomputed from `states` (one per joint, in
/// [`RunInfo::joints`] order), header kept: the divergence names the joint and the field.
pub(super) fn compare_joints(
    info: &RunInfo,
    (topic, log_time, step): At,
    states: &[JointState],
    data: &[u8],
) -> Result<Option<Divergence>, Error> {
    let rec: msgs::JointState = decode(topic, step as u32, data)?;
    let mut ours = super::super::recorder::joint_message(info);
    ours.header = rec.header.clone();
    for (i, s) in states.iter().enumerate() {
        (ours.position[i], ours.velocity[i], ours.effort[i]) = (s.position, s.velocity, s.effort);
    }
    if cdr::encode(&ours) == data {
        return Ok(None);
    }
    let fields = |m: &msgs::JointState, i: usize| {
        let at = |v: &[f64]| v.get(i).map_or("none".to_string(), |x| format!("{x:?}"));
        [
            ("position", at(&m.position)),
            ("velocity", at(&m.velocity)),
            ("effort", at(&m.effort)),
        ]
    };
    let first = (0..ours.name.len()).find_map(|i| {
        let (r, o) = (fields(&rec, i), fields(&ours, i));
        let (f, a, b) = r
            .into_iter()
            .zip(o)
            .find(|(a, b)| a.1 != b.1)
            .map(|(a, b)| (a.0, a.1, b.1))?;
        Some((format!("joint `{}` {f}", ours.name[i]), a, b))
    });
    let what = first.unwrap_or_else(|| {
        let (a, b) = (
            to_json(&(&rec.name, &rec.position)),
            to_json(&(&ours.name, &ours.position)),
        );
        ("(name, position)".into(), a.to_string(), b.to_string())
    });
    Ok(Some(diverged(None, (topic, log_time, step), what)))
}

/// The divergence at `at` of (field, recorded, recomputed), of `valve` (None: of no valve in
/// particular).
pub(super) fn diverged(
    valve: Option<String>,
    (topic, log_time, step): At,
    (field, recorded, recomputed): (String, String, String),
) -> Divergence {
    Divergence {
        valve,
        topic: topic.to_string(),
        log_time_ns: log_time,
        step,
        field,
        recorded,
        recomputed,
    }
}

/// What a divergence of identical JSON values is.
fn bit_pattern() -> (String, String, String) {
    (
        "(bytes)".into(),
        "a value".into(),
        "a different bit pattern (sign of zero or NaN payload)".into(),
    )
}

/// Compare a recorded output message with the one recomputed from `out`.
pub(super) fn compare(
    role: Role,
    (topic, log_time, step): At,
    out: &Output,
    data: &[u8],
) -> Result<Option<Divergence>, Error> {
    let seq = step as u32;
    // The recorded header is kept: stamps and frame ids are not model outputs.
    let ours = |h: &Header| TickMessages::new(out, h.stamp, &h.frame_id);
    let plain = || TickMessages::new(out, Time::default(), "");
    let (recorded, recomputed) = match role {
        Role::SpoolPosition => check::<Float64>(topic, seq, data, |_| plain().spool_position)?,
        Role::MassFlow => check::<Float64>(topic, seq, data, |_| plain().mass_flow)?,
        Role::ChamberPressure => {
            check::<FluidPressure>(topic, seq, data, |rec| ours(&rec.header).chamber_pressure)?
        }
        Role::State => check::<ValveState>(topic, seq, data, |rec| ours(&rec.header).state)?,
        Role::Command | Role::Schedule => return Ok(None),
    };
    let Some(recomputed) = recomputed else {
        return Ok(None); // identical bytes
    };
    let what = first_difference("", &recorded, &recomputed).unwrap_or_else(bit_pattern);
    Ok(Some(diverged(None, (topic, log_time, step), what)))
}

pub(super) fn to_json<T: Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// Decode the recorded message, build ours from it and compare the bytes. Returns the recorded message as
/// JSON and, if the bytes differ, ours.
fn check<T: Serialize + DeserializeOwned>(
    topic: &str,
    seq: u32,
    data: &[u8],
    ours: impl FnOnce(&T) -> T,
) -> Result<(serde_json::Value, Option<serde_json::Value>), Error> {
    let rec: T = decode(topic, seq, data)?;
    let ours = ours(&rec);
    let diff = (cdr::encode(&ours) != data).then(|| to_json(&ours));
    Ok((to_json(&rec), diff))
}

/// First differing leaf of two JSON values, as (path, a, b).
pub(super) fn first_difference(
    path: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => x.iter().find_map(|(k, va)| {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            first_difference(&p, va, y.get(k).unwrap_or(&Value::Null))
        }),
        _ if a != b => Some((path.to_string(), a.to_string(), b.to_string())),
        _ => None,
    }
}
