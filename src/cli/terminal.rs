//! `valve_sim simulate --valves N|a,b,c` and `--terminal FILE.yaml`: a valve terminal run
//! headless. Every valve is advanced in the same tick (one `rate_hz`), each fed its own input
//! profile; the CSV has one row per valve and tick with a leading `valve` column, and the
//! recording is a terminal's (per-valve channels and schedules, `states`).
//!
//! The description file (README.md, "A valve terminal headless") lists the valves:
//!
//! ```yaml
//! valves:
//!   - name: flexor
//!     preset: mpye_5_1_8_hf        # optional, default mpye_5_1_8_hf
//!     flow_model: series           # optional, default the preset's
//!     params: {supply_pressure: 6.0e5}  # optional overrides, validated like --set
//!     input: "step:to=7.5,at=0.01"
//! ```
//!
//! and, optionally, actuated joints, each driven by one valve (a cylinder, a muscle) or two (a
//! muscle pair: flexor first), stepped with their valves as the node steps them
//! ([`crate::model::plants`]):
//!
//! ```yaml
//! joints:
//!   - name: elbow
//!     actuator: muscle_pair         # cylinder, muscle or muscle_pair
//!     valves: [flexor, extensor]
//!     params: {load_torque: 0.5}    # the node's names (docs/actuators.md); muscle_preset
//! ```
//!
//! It is validated once, before anything runs; errors name the field (`valves[1].input`,
//! `joints[0].params.bore`), the value and what is allowed.

use std::collections::BTreeMap;
use std::io;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::str::FromStr;
use std::time::Instant;

use serde::Deserialize;
use strum::VariantNames;

use crate::cli::profile::{Profile, ProfileError};
use crate::cli::record::TerminalRecording;
use crate::cli::simulate::{
    self, open_csv, tick_count, Args, CsvSink, ProfileDriver, ProgressSink, TickSink,
};
use crate::model::{
    self, check_stability, Actuated, ActuatorError, BankError, ConfigError, FlowModel, JointState,
    Output, ValveParams, DEFAULT_PRESET,
};
use crate::node::joints::{self, BuildError, JointConfig, MUSCLE_PRESET_PARAM};
use crate::node::record::joint_runs;
use crate::record::meta::check_valve_name;
use crate::record::RunInfo;

/// The topic of the recorded joints, as a node `valve_sim` in `/` has it.
const JOINT_STATES: &str = "/joint_states";

/// Most valves of one terminal run.
pub const MAX_VALVES: usize = 256;

/// Errors in a terminal's description (`--valves` or `--terminal`).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("`{field}` = {value} is invalid: allowed {allowed}")]
    Field {
        field: String,
        value: String,
        allowed: String,
    },
    #[error("--terminal `{path}`: cannot read: {source}")]
    Read { path: PathBuf, source: io::Error },
    #[error("--terminal `{path}`: {source}")]
    Yaml {
        path: PathBuf,
        source: serde_yaml_ng::Error,
    },
    #[error("`{field}`: {source}")]
    Param { field: String, source: ConfigError },
    #[error("`{field}`: {source}")]
    Profile { field: String, source: ProfileError },
    #[error("`{field}`: {source}")]
    Actuator { field: String, source: BuildError },
    #[error("`{field}`: {source}")]
    Joint {
        field: String,
        source: ActuatorError,
    },
}

/// A terminal run, validated: its valves, and its actuated joints (bank indices of their
/// valves).
#[derive(Debug, Clone)]
pub struct Terminal {
    pub valves: Vec<TerminalValve>,
    pub joints: Vec<JointConfig>,
}

/// One valve of a terminal run, validated.
#[derive(Debug, Clone)]
pub struct TerminalValve {
    pub name: String,
    pub params: ValveParams,
    /// The input profile as written, and parsed.
    pub input: String,
    pub profile: Profile,
}

/// A valve as the description file gives it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ValveSpec {
    name: String,
    preset: Option<String>,
    flow_model: Option<String>,
    #[serde(default)]
    params: BTreeMap<String, serde_yaml_ng::Value>,
    input: String,
}

/// A joint as the description file gives it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointSpec {
    name: String,
    actuator: String,
    valves: Vec<String>,
    #[serde(default)]
    params: BTreeMap<String, serde_yaml_ng::Value>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpec {
    valves: Vec<ValveSpec>,
    #[serde(default)]
    joints: Vec<JointSpec>,
}

fn field(field: impl Into<String>, value: impl Into<String>, allowed: impl Into<String>) -> Error {
    Error::Field {
        field: field.into(),
        value: value.into(),
        allowed: allowed.into(),
    }
}

/// The names of `--valves`: `N` gives `v0`..`v{N-1}`, else a comma-separated list.
pub fn parse_valves(spec: &str) -> Result<Vec<String>, Error> {
    let count = format!("1 to {MAX_VALVES} valves");
    if let Ok(n) = spec.trim().parse::<usize>() {
        if !(1..=MAX_VALVES).contains(&n) {
            return Err(field("--valves", spec, count));
        }
        return Ok((0..n).map(|i| format!("v{i}")).collect());
    }
    let names: Vec<String> = spec.split(',').map(|s| s.trim().to_string()).collect();
    check_names(&names, |_| "--valves".to_string())?;
    Ok(names)
}

/// Names are ROS name tokens, each once, at most [`MAX_VALVES`]; `what(i)` names the field.
fn check_names(names: &[String], what: impl Fn(usize) -> String) -> Result<(), Error> {
    if names.is_empty() || names.len() > MAX_VALVES {
        let allowed = format!("1 to {MAX_VALVES} valves");
        return Err(field(what(0), names.len().to_string(), allowed));
    }
    for (i, name) in names.iter().enumerate() {
        let allowed = "a ROS name token ([A-Za-z_][A-Za-z0-9_]*), each name once";
        if check_valve_name(name).is_err() || names[..i].contains(name) {
            return Err(field(what(i), format!("`{name}`"), allowed));
        }
    }
    Ok(())
}

/// The valves of `--valves`: each with the valve options and `--input`.
fn from_args(args: &Args, spec: &str) -> Result<Terminal, simulate::Error> {
    let names = parse_valves(spec)?;
    let params = args.valve.params()?;
    let input = args.input.clone().unwrap_or_default();
    let profile: Profile = input.parse()?;
    let valves = names
        .into_iter()
        .map(|name| TerminalValve {
            name,
            params: params.clone(),
            input: input.clone(),
            profile: profile.clone(),
        })
        .collect();
    Ok(Terminal {
        valves,
        joints: Vec::new(),
    })
}

/// The valves and joints of a description file (YAML text `text`, from `path`).
pub fn parse_file(path: &Path, text: &str) -> Result<Terminal, Error> {
    let spec: FileSpec = serde_yaml_ng::from_str(text).map_err(|source| Error::Yaml {
        path: path.to_path_buf(),
        source,
    })?;
    let names: Vec<String> = spec.valves.iter().map(|v| v.name.clone()).collect();
    check_names(&names, |i| format!("valves[{i}].name"))?;
    let valves = spec
        .valves
        .into_iter()
        .enumerate()
        .map(|(i, v)| valve_from_spec(i, v))
        .collect::<Result<Vec<_>, _>>()?;
    let rate = valves[0].params.rate_hz;
    if let Some((i, v)) = valves
        .iter()
        .enumerate()
        .find(|(_, v)| v.params.rate_hz != rate)
    {
        let allowed = format!("{rate:?} Hz, valves[0]'s: one loop runs the terminal");
        return Err(field(
            format!("valves[{i}].params.rate_hz"),
            format!("{:?}", v.params.rate_hz),
            allowed,
        ));
    }
    let mut used = vec![false; valves.len()];
    let mut joints: Vec<JointConfig> = Vec::new();
    for (i, j) in spec.joints.into_iter().enumerate() {
        let joint = joint_from_spec(i, j, &valves, &joints, &mut used)?;
        joints.push(joint);
    }
    Ok(Terminal { valves, joints })
}

/// Joint `i` of the file, checked against the terminal's `valves` (`used`: the valves that
/// drive a joint already) and the joints before it, and with its valves as the node checks it.
fn joint_from_spec(
    i: usize,
    j: JointSpec,
    valves: &[TerminalValve],
    before: &[JointConfig],
    used: &mut [bool],
) -> Result<JointConfig, Error> {
    let at = |f: &str| format!("joints[{i}].{f}");
    let token = "a ROS name token ([A-Za-z_][A-Za-z0-9_]*), not a valve's or another joint's";
    if check_valve_name(&j.name).is_err()
        || valves.iter().any(|v| v.name == j.name)
        || before.iter().any(|b| b.name == j.name)
    {
        return Err(field(at("name"), format!("`{}`", j.name), token));
    }
    let mut of = Vec::new();
    for name in &j.valves {
        let k = valves.iter().position(|v| &v.name == name);
        match k {
            Some(k) if !std::mem::replace(&mut used[k], true) => of.push(k),
            _ => {
                let allowed = "names of `valves`, each driving one joint at most";
                return Err(field(at("valves"), format!("`{name}`"), allowed));
            }
        }
    }
    let mut preset = None;
    let mut numbers = Vec::new();
    for (name, value) in &j.params {
        let f = at(&format!("params.{name}"));
        match (name.as_str(), value) {
            (MUSCLE_PRESET_PARAM, serde_yaml_ng::Value::String(p)) => preset = Some(p.as_str()),
            (_, serde_yaml_ng::Value::Number(n)) if n.as_f64().is_some() => {
                numbers.push((name.as_str(), n.as_f64().expect("checked")));
            }
            _ => {
                return Err(field(
                    f,
                    format!("{value:?}"),
                    "a number (muscle_preset: a string)",
                ))
            }
        }
    }
    let actuator = joints::build(&j.actuator, preset, numbers).map_err(|source| {
        let f = match &source {
            BuildError::Kind(_) => at("actuator"),
            BuildError::Preset(_) => at(&format!("params.{MUSCLE_PRESET_PARAM}")),
            BuildError::NoParam { name, .. } => at(&format!("params.{name}")),
        };
        Error::Actuator { field: f, source }
    })?;
    let params: Vec<ValveParams> = of.iter().map(|&k| valves[k].params.clone()).collect();
    Actuated::new(&params, actuator).map_err(|e| Error::Joint {
        field: format!("joints[{i}]"),
        source: joints::named(&actuator, e),
    })?;
    Ok(JointConfig {
        name: j.name,
        valves: of,
        actuator,
    })
}

/// Text of a YAML scalar parameter value, for `ValveParams::set_str`.
fn scalar_text(v: &serde_yaml_ng::Value) -> Option<String> {
    match v {
        serde_yaml_ng::Value::Number(n) => Some(n.to_string()),
        serde_yaml_ng::Value::String(s) => Some(s.clone()),
        _ => None,
    }
}

fn valve_from_spec(i: usize, v: ValveSpec) -> Result<TerminalValve, Error> {
    let at = |f: &str| format!("valves[{i}].{f}");
    let preset = v.preset.as_deref().unwrap_or(DEFAULT_PRESET);
    let mut params = ValveParams::preset(preset).map_err(|source| Error::Param {
        field: at("preset"),
        source,
    })?;
    if let Some(m) = &v.flow_model {
        params.flow_model = FlowModel::from_str(m)
            .map_err(|_| field(at("flow_model"), m.as_str(), FlowModel::VARIANTS.join(", ")))?;
    }
    for (name, value) in &v.params {
        let f = at(&format!("params.{name}"));
        let text = scalar_text(value)
            .ok_or_else(|| field(f.as_str(), format!("{value:?}"), "a number or a string"))?;
        params
            .set_str(name, &text)
            .map_err(|source| Error::Param { field: f, source })?;
    }
    check_stability(&params).map_err(|source| Error::Param {
        field: format!("valves[{i}]"),
        source,
    })?;
    let profile = v.input.parse().map_err(|source| Error::Profile {
        field: at("input"),
        source,
    })?;
    Ok(TerminalValve {
        name: v.name,
        params,
        input: v.input,
        profile,
    })
}

/// Read and validate `--terminal FILE`.
pub fn load(path: &Path) -> Result<Terminal, Error> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_file(path, &text)
}

/// The run metadata of a terminal run: each valve's input is an `extra.input.<name>`; the
/// joints, if any, on [`JOINT_STATES`].
fn run_info(t: &Terminal, duration_s: f64) -> RunInfo {
    let mut extra: BTreeMap<String, String> = (t.valves.iter())
        .map(|v| (format!("input.{}", v.name), v.input.clone()))
        .collect();
    extra.insert("duration_s".into(), format!("{duration_s:?}"));
    let list = t.valves.iter().map(|v| (v.name.clone(), v.params.clone()));
    let mut info = RunInfo::simulate_terminal(list.collect(), extra);
    info.joints = joint_runs(&t.joints, JOINT_STATES);
    info
}

/// `simulate` with `--valves` or `--terminal`.
pub fn run(args: Args) -> Result<ExitCode, simulate::Error> {
    let terminal = match (&args.terminal, &args.valves) {
        (Some(path), _) => load(path)?,
        (None, Some(spec)) => from_args(&args, spec)?,
        (None, None) => unreachable!("simulate::run dispatches terminals only"),
    };
    let (valves, n) = (&terminal.valves, terminal.valves.len());
    let rate_hz = valves[0].params.rate_hz;
    let ticks = tick_count(args.duration, rate_hz)?;
    let params: Vec<ValveParams> = valves.iter().map(|v| v.params.clone()).collect();
    let of = (terminal.joints.iter()).map(|j| (j.valves.as_slice(), j.actuator));
    let (mut plants, seats) = model::plants(&params, of).map_err(|e| match e {
        BankError::Valve { source, .. } => simulate::Error::Config(source),
        BankError::Joint { joint, source } => Error::Joint {
            field: format!("joints[{joint}]"),
            source,
        }
        .into(),
    })?;
    // The recording starts first, so a recording that cannot start leaves no CSV behind.
    let mut rec = match args.record.options() {
        Some(o) => Some(TerminalRecording::start(
            &o,
            &run_info(&terminal, args.duration),
        )?),
        None => None,
    };
    let names = valves.iter().map(|v| v.name.clone()).collect();
    let joint_columns = !terminal.joints.is_empty();
    let (csv, target) = open_csv(&args.out, |w| {
        CsvSink::with_valve_column(w, names, joint_columns)
    })?;
    let mut sinks = (csv, ProgressSink::new(ticks * n as u64));
    let started = Instant::now();
    let mut drivers: Vec<ProfileDriver> = valves
        .iter()
        .map(|v| ProfileDriver::new(&v.profile))
        .collect();
    let mut commands = vec![None; n];
    let mut outs = vec![Output::default(); n];
    let mut steps = vec![([Output::default(); 2], None); plants.len()];
    let mut states = vec![JointState::default(); terminal.joints.len()];
    let write = simulate::Error::Write;
    for i in 0..ticks {
        for (k, driver) in drivers.iter_mut().enumerate() {
            let seat = seats[k];
            let plant = &mut plants[seat.plant];
            commands[k] = driver.before_step_with(rate_hz, i, |v| plant.command(seat.sub, v));
            if let (Some(rec), Some(c)) = (&mut rec, &commands[k]) {
                rec.command(k, c);
            }
        }
        for (step, plant) in steps.iter_mut().zip(&mut plants) {
            *step = plant.step();
        }
        for (state, step) in states.iter_mut().zip(&steps) {
            *state = step.1.unwrap_or_default();
        }
        for (k, seat) in seats.iter().enumerate() {
            let (plant_outs, joint) = &steps[seat.plant];
            outs[k] = plant_outs[seat.sub];
            sinks.joint(joint.as_ref());
            sinks.tick(commands[k].as_ref(), &outs[k]).map_err(write)?;
        }
        if let Some(rec) = &mut rec {
            rec.tick(i, &outs, &states);
        }
    }
    sinks.finish().map_err(write)?;
    if let Some(rec) = rec {
        rec.finish().map_err(write)?;
    }
    eprintln!(
        "valve_sim simulate: {n} valves, {ticks} ticks ({:.6} s simulated) in {:.3} s wall -> {target}",
        ticks as f64 / rate_hz,
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn valves_by_count_or_names() {
        assert_eq!(parse_valves("3").unwrap(), ["v0", "v1", "v2"]);
        assert_eq!(parse_valves("a, b").unwrap(), ["a", "b"]);
        for (bad, value) in [("0", "0"), ("257", "257"), ("a,a", "`a`"), ("a,9b", "`9b`")] {
            let e = parse_valves(bad).unwrap_err().to_string();
            assert!(e.contains("--valves") && e.contains(value), "{bad}: {e}");
        }
    }

    fn parse(text: &str) -> Result<Vec<TerminalValve>, Error> {
        parse_file(Path::new("t.yaml"), text).map(|t| t.valves)
    }

    /// Two one-chamber valves and a spare, and `joints` (YAML).
    fn with_joints(joints: &str) -> Result<Terminal, Error> {
        let text = format!(
            "valves:\n\
             - {{name: spare, input: 'step:to=7'}}\n\
             - {{name: extensor, input: 'step:to=2', params: {{substeps: 10}}}}\n\
             - {{name: flexor, input: 'step:to=8', params: {{substeps: 10}}}}\n\
             joints:\n{joints}"
        );
        parse_file(Path::new("t.yaml"), &text)
    }

    #[test]
    fn a_joint_takes_its_valves_in_its_own_order_and_its_parameters_by_node_names() {
        let t = with_joints(
            "- {name: elbow, actuator: muscle_pair, valves: [flexor, extensor],\n   \
             params: {load_torque: 0.5, pulley_radius: 0.03}}\n",
        )
        .unwrap();
        assert_eq!(t.joints.len(), 1);
        let j = &t.joints[0];
        assert_eq!(
            (j.name.as_str(), j.valves.as_slice()),
            ("elbow", &[2, 1][..])
        );
        let crate::model::Actuator::MusclePair(pair) = j.actuator else {
            panic!("{:?}", j.actuator);
        };
        assert_eq!((pair.load_torque, pair.pulley_radius), (0.5, 0.03));
        let muscle = with_joints(
            "- {name: lift, actuator: muscle, valves: [flexor], params: {muscle_preset: dmsp_40}}\n",
        )
        .unwrap();
        assert_eq!(
            joints::muscle_preset(&muscle.joints[0].actuator),
            Some("dmsp_40")
        );
    }

    #[test]
    fn joint_errors_name_the_field_the_value_and_the_range() {
        let pair = "{name: elbow, actuator: muscle_pair, valves: [flexor, extensor]";
        let cases = [
            (format!("- {pair}, colour: red}}"), "colour"),
            ("- {name: spare, actuator: muscle_pair, valves: [flexor, extensor]}".to_string(), "`joints[0].name` = `spare`"),
            (format!("- {pair}}}\n- {pair}}}"), "`joints[1].name` = `elbow`"),
            ("- {name: elbow, actuator: valve, valves: [flexor]}".to_string(), "`joints[0].actuator`: `valve` is not an actuator"),
            ("- {name: elbow, actuator: muscle_pair, valves: [flexor, wrist]}".to_string(), "`joints[0].valves` = `wrist`"),
            ("- {name: a, actuator: muscle, valves: [flexor]}\n- {name: b, actuator: muscle, valves: [flexor]}".to_string(), "`joints[1].valves` = `flexor`"),
            (format!("- {pair}, params: {{bore: 0.02}}}}"), "`joints[0].params.bore`: a muscle_pair has no parameter `bore`"),
            (format!("- {pair}, params: {{pulley_radius: wide}}}}"), "`joints[0].params.pulley_radius`"),
            (format!("- {pair}, params: {{pulley_radius: 5}}}}"), "`joints[0]`: actuator parameter `pulley_radius` = 5 is out of range"),
            ("- {name: e, actuator: muscle, valves: [flexor], params: {muscle_preset: dmsp_30}}".to_string(), "`joints[0].params.muscle_preset`: `dmsp_30`"),
            ("- {name: e, actuator: cylinder, valves: [flexor]}".to_string(), "`joints[0]`: the cylinder actuator needs 1 valve(s) with `chambers` = 2"),
            ("- {name: e, actuator: muscle_pair, valves: [flexor, spare]}".to_string(), "`joints[0]`: "),
        ];
        for (text, expected) in cases {
            let e = with_joints(&text).unwrap_err().to_string();
            assert!(e.contains(expected), "{text}: {e}");
        }
    }

    #[test]
    fn a_description_file_gives_each_valve_its_own_settings() {
        let v = parse(
            "valves:\n\
             - {name: flexor, input: 'step:to=7'}\n\
             - name: extensor\n  preset: mpye_5_1_4\n  flow_model: series\n  \
               params: {supply_pressure: 5.5e5, substeps: 4}\n  input: 'sine:amplitude=1,freq=5'\n",
        )
        .unwrap();
        assert_eq!(v.len(), 2);
        assert_eq!(v[0].params, ValveParams::preset(DEFAULT_PRESET).unwrap());
        assert_eq!(v[1].params.preset, "mpye_5_1_4");
        assert_eq!(v[1].params.flow_model, FlowModel::Series);
        assert_eq!(
            (v[1].params.supply_pressure, v[1].params.substeps),
            (5.5e5, 4)
        );
        assert_eq!(v[1].input, "sine:amplitude=1,freq=5");
    }

    #[test]
    fn description_errors_name_the_field_the_value_and_the_range() {
        let cases = [
            ("valves: []", "`valves[0].name` = 0"),
            ("valves:\n- {name: a, input: 'step:to=7', colour: red}", "colour"),
            ("valves:\n- {name: 1a, input: 'step:to=7'}", "valves[0].name"),
            ("valves:\n- {name: a, input: 'step:to=7'}\n- {name: a, input: 'step:to=7'}", "valves[1].name"),
            ("valves:\n- {name: a, input: 'wobble'}", "valves[0].input"),
            ("valves:\n- {name: a, preset: mpye_9, input: 'step:to=7'}", "valves[0].preset"),
            ("valves:\n- {name: a, flow_model: magic, input: 'step:to=7'}", "valves[0].flow_model"),
            (
                "valves:\n- {name: a, input: 'step:to=7', params: {supply_pressure: -1}}",
                "valves[0].params.supply_pressure",
            ),
            (
                "valves:\n- {name: a, input: 'step:to=7'}\n- {name: b, input: 'step:to=7', params: {rate_hz: 500}}",
                "valves[1].params.rate_hz",
            ),
        ];
        for (text, expected) in cases {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(expected), "{text}: {e}");
        }
        let e = parse("valves:\n- {name: a, input: 'step:to=7', params: {supply_pressure: -1}}")
            .unwrap_err()
            .to_string();
        assert!(e.contains("-1") && e.contains("allowed"), "{e}");
    }
}
