//! `valve_sim replay --info`: what a recording holds, from one linear pass over it (also over
//! the readable part of a truncated file).

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;

use crate::model::actuator::table;
use crate::model::{param_specs, ControlMode};
use crate::record::meta::{
    param_values, value_text, JointRun, RunInfo, FINAL_METADATA, RUN_METADATA,
};
use crate::record::reader::{scan, Scan};
use crate::record::start::{Start, CONTINUES, START_STATE};

use super::Error;

fn seconds(ns: u64) -> String {
    format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000)
}

/// `writeln!` into a String (cannot fail).
macro_rules! outln {
    ($o:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($o, $($arg)*);
    }};
}

/// Print what `file` holds; a file that is not finalized is reported, then an error (exit 1).
pub fn info(file: &Path) -> Result<ExitCode, Error> {
    let s = scan(file)?;
    let mut o = String::new();
    summary(&mut o, file, &s);
    topics(&mut o, &s);
    match s.metadata(RUN_METADATA) {
        None => {
            outln!(
                o,
                "run:       not a valve_sim recording (no `{RUN_METADATA}` metadata record)"
            )
        }
        Some(m) => run(&mut o, m),
    }
    if let Some(f) = s.metadata(FINAL_METADATA) {
        recorder(&mut o, f);
    }
    split(&mut o, &s);
    // One write; a closed pipe (`| head`) is not an error worth a panic.
    let _ = std::io::Write::write_all(&mut std::io::stdout().lock(), o.as_bytes());
    match s.problem {
        None => Ok(ExitCode::SUCCESS),
        Some(source) => Err(Error::Incomplete {
            path: file.display().to_string(),
            source,
        }),
    }
}

/// Where a file of a split run stands in its run (nothing for a run in one file).
fn split(o: &mut String, s: &Scan) {
    let Some(m) = s.metadata(START_STATE) else {
        return;
    };
    let text = match Start::from_metadata(m) {
        Err(e) => format!("unreadable start record: {e}"),
        Ok(start) => {
            let next = s.metadata(FINAL_METADATA).map(|f| f.get(CONTINUES));
            format!(
                "file {} of run `{}`, from step {}, {}",
                start.index,
                start.run_id,
                start.first_step,
                match next {
                    Some(Some(n)) => format!("continues in {n}"),
                    Some(None) => "the run's last file".to_string(),
                    None => "not finalized".to_string(),
                }
            )
        }
    };
    outln!(o, "split:     {text}");
}

/// File, status, profile, duration and message count.
fn summary(o: &mut String, file: &Path, s: &Scan) {
    let size = std::fs::metadata(file).map(|m| m.len()).unwrap_or(0);
    outln!(o, "file:      {} ({size} bytes)", file.display());
    outln!(
        o,
        "status:    {}",
        match &s.problem {
            None => "complete (finalized: summary and indexes)".to_string(),
            Some(e) => format!("INCOMPLETE: {e}"),
        }
    );
    outln!(
        o,
        "checks:    {}",
        if s.problem.is_none() {
            "chunk, data section and summary CRCs checked: all match"
        } else {
            "chunk CRCs checked up to the point above"
        }
    );
    outln!(o, "profile:   {:?}, written by {:?}", s.profile, s.library);
    if let Some((a, b)) = s.time_range() {
        outln!(
            o,
            "duration:  {} s (log time {} .. {} s)",
            seconds(b - a),
            seconds(a),
            seconds(b)
        );
    }
    outln!(o, "messages:  {}", s.messages);
}

/// One line per channel: topic, type, count, rate.
fn topics(o: &mut String, s: &Scan) {
    outln!(o, "topics:");
    let width = s
        .channels
        .values()
        .map(|c| c.topic.len())
        .max()
        .unwrap_or(0);
    for c in s.channels.values() {
        let rate = match (c.first_log_time, c.last_log_time) {
            (Some(a), Some(b)) if b > a && c.count > 1 => {
                format!("{:10.1} Hz", (c.count - 1) as f64 * 1e9 / (b - a) as f64)
            }
            _ => String::new(),
        };
        outln!(
            o,
            "  {:width$}  {:34} {:>9} msgs {rate}",
            c.topic,
            c.schema_name,
            c.count
        );
    }
}

/// The `valve_sim` metadata record: the run, the model and every parameter.
fn run(o: &mut String, m: &BTreeMap<String, String>) {
    let g = |k: &str| m.get(k).map_or("?", |v| v.as_str());
    outln!(
        o,
        "run:       {} `{}` in namespace `{}`, clock {}, valve_sim {} ({})",
        g("source"),
        g("node_name"),
        g("namespace"),
        g("clock_mode"),
        g("program_version"),
        g("ros_distro")
    );
    if let Some(names) = m.get("valves") {
        terminal(o, m, names);
    } else {
        outln!(
            o,
            "model:     preset {}, flow model {}, rate {} Hz, {} substeps",
            g("preset"),
            g("flow_model"),
            g("rate_hz"),
            g("substeps")
        );
    }
    outln!(o, "parameters:");
    let with = |prefix: &'static str| {
        m.iter()
            .filter_map(move |(k, v)| k.strip_prefix(prefix).map(|k| (k, v)))
    };
    for (k, v) in with("param.") {
        let unit = param_specs()
            .iter()
            .find(|p| p.name == k)
            .map_or("", |p| p.unit);
        outln!(o, "  {k} = {v} {unit}");
    }
    for (k, v) in with("extra.") {
        outln!(o, "  ({k} = {v})");
    }
    let info = RunInfo::from_metadata(m);
    if let Ok(info) = &info {
        joints(o, info);
    }
    if let Err(e) = info {
        outln!(o, "  WARNING: cannot be replayed: {e}");
    }
}

/// The actuated joints: one line per joint (name, actuator and its preset if recorded, valves),
/// then its parameters with their units (from the node's table, docs/actuators.md).
fn joints(o: &mut String, info: &RunInfo) {
    let Some(j) = &info.joints else {
        return;
    };
    outln!(o, "joints:    on `{}`", j.topic);
    for joint in &j.joints {
        let valves: Vec<&str> = (joint.valves.iter())
            .map(|&v| match info.valves[v].name.as_str() {
                "" => "the valve",
                name => name,
            })
            .collect();
        let preset = joint
            .preset
            .as_ref()
            .map_or(String::new(), |p| format!(" {p}"));
        let actuator = table::actuator_of(&joint.actuator);
        // The units of its `joint_states` entry (and of its CSV columns).
        let units = (actuator.as_ref().and_then(|a| a.motion())).map_or(String::new(), |m| {
            let [p, v, e] = m.units();
            format!(" (position {p}, velocity {v}, effort {e})")
        });
        outln!(
            o,
            "  {}  {}{preset} on {}{units}",
            joint.name,
            joint.actuator,
            valves.join(", ")
        );
        outln!(o, "    {}", control_and_range(info, joint));
        for (name, value) in &joint.params {
            let unit = actuator
                .as_ref()
                .and_then(|a| table::param(a, name))
                .and_then(|p| p.description.rsplit_once(", "))
                .map_or("", |(_, unit)| unit);
            outln!(o, "    {name} = {value:?} {unit}");
        }
    }
}

/// What drives `joint` and where it can go: `control position` when its valves' recorded
/// `control` is `position` (its position servo drives them), else `control valves` (each
/// valve's own); then its end stops ([`Actuator::limits`] of the actuator rebuilt from the
/// recorded parameters, as replay rebuilds it), exact, in the units of its `joint_states`.
///
/// [`Actuator::limits`]: crate::model::Actuator::limits
fn control_and_range(info: &RunInfo, joint: &JointRun) -> String {
    let position = !joint.valves.is_empty()
        && (joint.valves.iter()).all(|&v| info.valves[v].params.control == ControlMode::Position);
    let control = if position { "position" } else { "valves" };
    let params = joint.params.iter().map(|(n, x)| (n.as_str(), *x));
    let range = match table::build(&joint.actuator, joint.preset.as_deref(), params) {
        Err(e) => format!("unknown ({e})"),
        Ok(a) => match (a.limits(), a.motion()) {
            (Some((lo, hi)), Some(m)) => format!("{lo:?}..{hi:?} {}", m.units()[0]),
            _ => "none".to_string(),
        },
    };
    format!("control {control}, range {range}")
}

/// A valve terminal: one line per valve (name, preset, flow model), then its parameters that
/// differ from its preset's.
fn terminal(o: &mut String, m: &BTreeMap<String, String>, names: &str) {
    let g = |k: &str| m.get(k).map_or("?", |v| v.as_str());
    let names: Vec<&str> = names.split(',').collect();
    outln!(
        o,
        "terminal:  {} valves, rate {} Hz, {} substeps",
        names.len(),
        g("rate_hz"),
        g("substeps")
    );
    outln!(o, "valves:");
    let width = names.iter().map(|n| n.len()).max().unwrap_or(0);
    for name in names {
        let key = |k: &str| format!("valve.{name}.{k}");
        let preset = g(&key("preset"));
        outln!(
            o,
            "  {name:width$}  preset {preset}, flow model {}",
            g(&key("flow_model"))
        );
        let Ok(defaults) = crate::model::ValveParams::preset(preset) else {
            continue;
        };
        for (p, v) in param_values(&defaults) {
            let recorded = g(&key(&format!("param.{p}")));
            if recorded != value_text(&v) && p != "flow_model" {
                let unit = param_specs()
                    .iter()
                    .find(|s| s.name == p)
                    .map_or("", |s| s.unit);
                outln!(
                    o,
                    "  {:width$}    {p} = {recorded} {unit} (preset: {})",
                    "",
                    value_text(&v)
                );
            }
        }
    }
}

/// The `valve_sim.final` metadata record: what the recorder wrote and dropped.
fn recorder(o: &mut String, f: &BTreeMap<String, String>) {
    let g = |k: &str| f.get(k).map_or("?", |v| v.as_str());
    outln!(
        o,
        "recorder:  {} ticks written, {} ticks not recorded (thinned under overload; replay \
         re-simulates through them), {} input events lost",
        g("ticks_written"),
        g("dropped_ticks"),
        g("dropped_events")
    );
    if let Some(step) = f.get("inputs_lost_from_step") {
        outln!(
            o,
            "           inputs lost from step {step}: the file replays up to there (replay \
             exits 3)"
        );
    }
    let changes = g("parameter_changes");
    if !changes.is_empty() {
        outln!(o, "parameter changes (step name=value):");
        for line in changes.lines() {
            outln!(o, "  {line}");
        }
    }
}
