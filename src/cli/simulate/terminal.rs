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
//! muscle pair: flexor first), stepped with their valves as the node steps them (one
//! [`Bank`]):
//!
//! ```yaml
//! joints:
//!   - name: elbow
//!     actuator: muscle_pair         # cylinder, muscle or muscle_pair
//!     valves: [flexor, extensor]
//!     params: {load_torque: 0.5}    # the node's names (docs/actuators.md); muscle_preset
//! ```
//!
//! A valve's `input` is the setpoint of its `control` parameter ([`super::inputs`]): volts in
//! `voltage` control (the default), its chamber A pressure in Pa absolute in `pressure`
//! control. A joint with `control: position` (an alias: it sets each of its valves' `control`
//! to `position`; `valves`, the default, leaves them as they are) is driven by its position
//! servo, and its `input` is the target position, m (a cylinder) or rad (a muscle pair); its
//! valves then take no `input`:
//!
//! ```yaml
//! joints:
//!   - {name: elbow, actuator: muscle_pair, valves: [flexor, extensor],
//!      control: position, input: "step:to=0.5,at=0.05"}
//! ```
//!
//! A `trajectory: FILE.yaml` entry drives the position-mode joints along a joint trajectory
//! ([`super::trajectory`]).
//!
//! It is validated once, before anything runs, by the rules every bank obeys
//! ([`BankSpec::new`]); errors name the field (`valves[1].input`, `joints[0].params.bore`), the
//! value and what is allowed.

use std::collections::BTreeMap;
use std::io;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::str::FromStr;
use std::time::Instant;

use serde::Deserialize;
use strum::VariantNames;

use super::csv::{open_csv, CsvSink, RowColumns};
use super::inputs::{row_columns, row_setpoints, Given, Input, InputError, Setpoint};
use super::interrupt::Interrupt;
use super::recording::TerminalRecording;
use super::ticks::{tick_count, ProfileDriver, ProgressSink, TickSink};
use super::trajectory::Follow;
use crate::cli::simulate::{self, Args};
use crate::model::actuator::table::{self, BuildError, MUSCLE_PRESET_PARAM};
use crate::model::spec::{check_valve_names, MAX_VALVES};
use crate::model::{
    ActuatorError, Bank, BankSpec, ConfigError, ControlMode, FlowModel, JointDraft, SpecError,
    ValveParams, ValveSpec, DEFAULT_PRESET,
};
use crate::record::meta::joint_runs;
use crate::record::RunInfo;

/// The topic of the recorded joints, as a node `valve_sim` in `/` has it.
const JOINT_STATES: &str = "/joint_states";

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
    Input { field: String, source: InputError },
    #[error("`{field}`: {source}")]
    Actuator { field: String, source: BuildError },
    #[error("`{field}`: {source}")]
    Joint {
        field: String,
        source: ActuatorError,
    },
    #[error(transparent)]
    Trajectory(#[from] super::trajectory::Error),
}

/// A terminal run, validated: its bank, and its input profiles: each valve's that takes one,
/// in bank order, then each position-mode joint's, in joint order.
#[derive(Debug, Clone)]
pub struct Terminal {
    pub bank: BankSpec,
    pub inputs: Vec<Input>,
    /// `trajectory:`, driving position-mode joints.
    pub trajectory: Option<Follow>,
}

/// A valve as the description file gives it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ValveEntry {
    name: String,
    preset: Option<String>,
    flow_model: Option<String>,
    #[serde(default)]
    params: BTreeMap<String, serde_yaml_ng::Value>,
    input: Option<String>,
}

/// A joint as the description file gives it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointEntry {
    name: String,
    actuator: String,
    valves: Vec<String>,
    #[serde(default)]
    params: BTreeMap<String, serde_yaml_ng::Value>,
    /// `valves` (default) or `position` ([`JOINT_CONTROLS`]).
    control: Option<String>,
    input: Option<String>,
}

/// The values of a joint's `control`: `valves` leaves its valves' own `control` as set,
/// `position` sets each of them to `position`.
const JOINT_CONTROLS: [&str; 2] = ["valves", "position"];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileEntries {
    valves: Vec<ValveEntry>,
    #[serde(default)]
    joints: Vec<JointEntry>,
    /// A trajectory file ([`super::trajectory`]), relative to this file's directory.
    trajectory: Option<PathBuf>,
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
    let names: Vec<String> = match spec.trim().parse::<usize>() {
        Ok(n) => (0..n).map(|i| format!("v{i}")).collect(),
        Err(_) => spec.split(',').map(|s| s.trim().to_string()).collect(),
    };
    check_names(&names, &|_| "--valves".into())?;
    Ok(names)
}

/// What a valve's name may be.
const NAMES: &str = "a ROS name token ([A-Za-z_][A-Za-z0-9_]*), each name once";

/// The bank's name rules ([`check_valve_names`]), and a name for every valve: a terminal has
/// no unnamed single valve. Valve `i`'s name is field `valve(i)`.
fn check_names(names: &[String], valve: &dyn Fn(usize) -> String) -> Result<(), Error> {
    if let [one] = names {
        if one.is_empty() {
            return Err(field(valve(0), "``", NAMES));
        }
    }
    check_valve_names(names).map_err(|e| spec_error(e, valve))
}

/// `e` said as the file's fields, valve `i`'s name being field `valve(i)`.
fn spec_error(e: SpecError, valve: &dyn Fn(usize) -> String) -> Error {
    let joint = |j: usize, f: &str| format!("joints[{j}].{f}");
    let count = format!("1 to {MAX_VALVES} valves");
    let token = "a ROS name token ([A-Za-z_][A-Za-z0-9_]*), not a valve's or another joint's";
    match e {
        SpecError::ValveCount { count: n } => field(valve(0), n.to_string(), count),
        SpecError::ValveName { valve: i, name } | SpecError::ValveTwice { valve: i, name } => {
            field(valve(i), format!("`{name}`"), NAMES)
        }
        SpecError::Rate {
            valve: i,
            rate,
            first,
        } => field(
            format!("valves[{i}].params.rate_hz"),
            format!("{rate:?}"),
            format!("{first:?} Hz, valves[0]'s: one loop runs the terminal"),
        ),
        SpecError::JointName { joint: j, name } | SpecError::JointTaken { joint: j, name } => {
            field(joint(j, "name"), format!("`{name}`"), token)
        }
        SpecError::UnknownValve { joint: j, name } | SpecError::SharedValve { joint: j, name } => {
            let allowed = "names of `valves`, each driving one joint at most";
            field(joint(j, "valves"), format!("`{name}`"), allowed)
        }
        SpecError::Actuator { joint: j, source } => Error::Joint {
            field: format!("joints[{j}]"),
            source,
        },
        SpecError::Valve { valve: i, source } => Error::Param {
            field: format!("valves[{i}]"),
            source,
        },
        e @ SpecError::Control { valve: i, .. } => field(
            format!("valves[{i}].params.control"),
            "`position`",
            e.to_string(),
        ),
    }
}

/// The valves of `--valves`: each with the valve options and `--input`.
fn from_args(args: &Args, spec: &str) -> Result<Terminal, simulate::Error> {
    let names = parse_valves(spec)?;
    let params = args.valve.params()?;
    let valves = (names.into_iter())
        .map(|name| ValveSpec {
            name,
            params: params.clone(),
        })
        .collect();
    let bank = BankSpec::new(valves, Vec::new()).map_err(|e| match e {
        e @ SpecError::Control { .. } => field("--set control", "`position`", e.to_string()),
        e => spec_error(e, &|_| "--valves".into()),
    })?;
    let input = args.input.clone().unwrap_or_default();
    let inputs = (0..bank.valves().len())
        .map(|v| {
            let setpoint = Setpoint::of_valve(&bank, v).expect("no valve in position control");
            Input::parse(&bank, setpoint, &input)
        })
        .collect::<Result<_, _>>()?;
    Ok(Terminal {
        bank,
        inputs,
        trajectory: None,
    })
}

/// The valves and joints of a description file (YAML text `text`, from `path`).
pub fn parse_file(path: &Path, text: &str) -> Result<Terminal, Error> {
    let file: FileEntries = serde_yaml_ng::from_str(text).map_err(|source| Error::Yaml {
        path: path.to_path_buf(),
        source,
    })?;
    let names: Vec<String> = file.valves.iter().map(|v| v.name.clone()).collect();
    let has_trajectory = file.trajectory.is_some();
    let valve_field = |i: usize| format!("valves[{i}].name");
    check_names(&names, &valve_field)?;
    let mut valves = Vec::with_capacity(names.len());
    let mut texts = Vec::with_capacity(names.len());
    for (i, v) in file.valves.into_iter().enumerate() {
        let (valve, input) = valve_from_entry(i, v)?;
        valves.push(valve);
        texts.push(input);
    }
    let mut joints = Vec::with_capacity(file.joints.len());
    let mut joint_texts = Vec::with_capacity(file.joints.len());
    for (i, j) in file.joints.into_iter().enumerate() {
        let at = |f: &str| format!("joints[{i}].{f}");
        match j.control.as_deref() {
            None | Some("valves") => {}
            Some("position") => {
                for v in valves.iter_mut().filter(|v| j.valves.contains(&v.name)) {
                    v.params.control = ControlMode::Position;
                }
            }
            Some(c) => {
                return Err(field(
                    at("control"),
                    format!("`{c}`"),
                    JOINT_CONTROLS.join(", "),
                ))
            }
        }
        joint_texts.push(j.input.clone());
        joints.push(joint_from_entry(i, j)?);
    }
    let bank = BankSpec::new(valves, joints).map_err(|e| spec_error(e, &valve_field))?;
    let mut inputs = Vec::with_capacity(texts.len() + joint_texts.len());
    let valve_inputs = texts.into_iter().enumerate().map(|(v, text)| {
        (
            format!("valves[{v}].input"),
            Setpoint::of_valve(&bank, v),
            text,
        )
    });
    let joint_inputs = joint_texts.into_iter().enumerate().map(|(j, text)| {
        (
            format!("joints[{j}].input"),
            Setpoint::of_joint(&bank, j),
            text,
        )
    });
    for (f, setpoint, text) in valve_inputs.chain(joint_inputs) {
        let input = match (setpoint, text) {
            (Some(setpoint), Some(text)) => Input::parse(&bank, setpoint, &text)
                .map_err(|source| Error::Input { field: f, source })?,
            // A trajectory drives position-mode joints that have no profile of their own.
            (Some(_), None) if has_trajectory && f.starts_with("joints") => continue,
            (Some(setpoint), None) => {
                let allowed = format!(
                    "a profile of its setpoint in {} (see README.md, \"Input profiles\")",
                    setpoint.unit(&bank)
                );
                return Err(field(f, "missing", allowed));
            }
            (None, Some(text)) => {
                let allowed = if f.starts_with("joints") {
                    "none: a joint takes an input with `control: position` only (its target)"
                } else {
                    "none: a valve in position control is driven by its joint's servo (the \
                     joint's `input` is the target)"
                };
                return Err(field(f, format!("`{text}`"), allowed));
            }
            (None, None) => continue,
        };
        inputs.push(input);
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let trajectory = (file.trajectory)
        .map(|t| super::trajectory::load(&dir.join(t), &bank))
        .transpose()?;
    Ok(Terminal {
        bank,
        inputs,
        trajectory,
    })
}

/// Joint `i` of the file: its actuator by the node's names ([`table::build`]); its valves and
/// name are checked with the bank.
fn joint_from_entry(i: usize, j: JointEntry) -> Result<JointDraft, Error> {
    let at = |f: &str| format!("joints[{i}].{f}");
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
    let actuator = table::build(&j.actuator, preset, numbers).map_err(|source| {
        let f = match &source {
            BuildError::Kind(_) => at("actuator"),
            BuildError::Preset(_) => at(&format!("params.{MUSCLE_PRESET_PARAM}")),
            BuildError::NoParam { name, .. } => at(&format!("params.{name}")),
        };
        Error::Actuator { field: f, source }
    })?;
    Ok(JointDraft {
        name: j.name,
        valves: j.valves,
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

/// Valve `i` of the file and its input's text; its stability is checked with the bank, its
/// input with the bank's control modes.
fn valve_from_entry(i: usize, v: ValveEntry) -> Result<(ValveSpec, Option<String>), Error> {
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
    let valve = ValveSpec {
        name: v.name,
        params,
    };
    Ok((valve, v.input))
}

/// Read and validate `--terminal FILE`.
pub fn load(path: &Path) -> Result<Terminal, Error> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_file(path, &text)
}

/// The name of what `input` drives: its valve's or its joint's.
fn input_name<'a>(t: &'a Terminal, input: &Input) -> &'a str {
    match input.setpoint {
        Setpoint::Voltage { valve } | Setpoint::Pressure { valve } => &t.bank.valves()[valve].name,
        Setpoint::Target { joint } => &t.bank.joints()[joint].name,
    }
}

/// The run metadata of a terminal run: each input is an `extra.input.<name>` of its valve or
/// joint; the joints, if any, on [`JOINT_STATES`].
fn run_info(t: &Terminal, duration_s: f64) -> RunInfo {
    let mut extra: BTreeMap<String, String> = (t.inputs.iter())
        .map(|input| {
            (
                format!("input.{}", input_name(t, input)),
                input.text.clone(),
            )
        })
        .collect();
    extra.insert("duration_s".into(), format!("{duration_s:?}"));
    let list = t
        .bank
        .valves()
        .iter()
        .map(|v| (v.name.clone(), v.params.clone()));
    let mut info = RunInfo::simulate_terminal(list.collect(), extra);
    info.joints = joint_runs(t.bank.joints(), JOINT_STATES);
    info
}

/// `simulate` with `--valves` or `--terminal`. A signal stops it before the next tick
/// ([`Interrupt`]).
pub fn run(args: Args, interrupt: &Interrupt) -> Result<ExitCode, simulate::Error> {
    let terminal = match (&args.terminal, &args.valves) {
        (Some(path), _) => load(path)?,
        (None, Some(spec)) => from_args(&args, spec)?,
        (None, None) => unreachable!("simulate::run dispatches terminals only"),
    };
    let spec = &terminal.bank;
    let n = spec.valves().len();
    let rate_hz = spec.rate_hz();
    let ticks = tick_count(args.duration, rate_hz)?;
    let mut bank = Bank::new(spec);
    let mut follow = terminal.trajectory.clone();
    // The recording starts first, so a recording that cannot start leaves no CSV behind.
    let mut rec = match args.record.options() {
        Some(o) => Some(TerminalRecording::start(
            &o,
            &run_info(&terminal, args.duration),
            args.record.split()?,
        )?),
        None => None,
    };
    let names = spec.valves().iter().map(|v| v.name.clone()).collect();
    let rows: Vec<RowColumns> = (0..n).map(|k| row_columns(spec, k)).collect();
    let (csv, target) = open_csv(&args.out, |w| {
        CsvSink::with_valve_column(w, names, rows.clone())
    })?;
    let mut sinks = (csv, ProgressSink::new(ticks * n as u64));
    let started = Instant::now();
    let mut drivers: Vec<ProfileDriver> = (terminal.inputs.iter())
        .map(|input| ProfileDriver::new(&input.profile))
        .collect();
    let mut commands = vec![None; n];
    let mut targets = Vec::with_capacity(spec.joints().len());
    let write = simulate::Error::Write;
    let mut done = ticks;
    for i in 0..ticks {
        if interrupt.stop() {
            done = i;
            break;
        }
        commands.fill(None);
        for (input, driver) in terminal.inputs.iter().zip(&mut drivers) {
            match input.setpoint.before_step(driver, &mut bank, rate_hz, i) {
                Some(Given::Command { valve, command }) => {
                    if let Some(rec) = &mut rec {
                        rec.command(valve, &command);
                    }
                    commands[valve] = Some(command);
                }
                Some(Given::Loop(l)) => {
                    if let Some(rec) = &mut rec {
                        rec.loop_input(&l);
                    }
                }
                None => {}
            }
        }
        if let Some(f) = &mut follow {
            f.before_step(&mut bank, i, rate_hz, |l| {
                if let Some(rec) = &mut rec {
                    rec.loop_input(l);
                }
            });
        }
        bank.step(&mut ());
        let (outs, states) = (bank.outputs(), bank.joint_states());
        targets.clear();
        targets.extend(bank.targets().map(|t| t.position));
        for (k, (out, pressure)) in outs.iter().zip(bank.pressure_setpoints()).enumerate() {
            let joint = bank.joint_of(k);
            sinks.joint(joint.map(|j| &states[j]));
            sinks.setpoints(row_setpoints(&rows[k], pressure, joint.map(|j| targets[j])));
            sinks.tick(commands[k].as_ref(), out).map_err(write)?;
        }
        if let Some(rec) = &mut rec {
            rec.tick(i, outs, states);
            rec.rotate_if_due(i + 1, &bank).map_err(write)?;
        }
    }
    sinks.finish().map_err(write)?;
    if let Some(rec) = rec {
        rec.finish().map_err(write)?;
    }
    crate::console::line(format_args!(
        "valve_sim simulate: {n} valves, {done} ticks ({:.6} s simulated) in {:.3} s wall -> {target}",
        done as f64 / rate_hz,
        started.elapsed().as_secs_f64()
    ));
    Ok(interrupt.exit_code(done, ticks))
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

    fn parse(text: &str) -> Result<Terminal, Error> {
        parse_file(Path::new("t.yaml"), text)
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
        assert_eq!(t.bank.joints().len(), 1);
        let j = &t.bank.joints()[0];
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
            table::muscle_preset(&muscle.bank.joints()[0].actuator),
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

    /// A muscle pair on `flexor` and `extensor` with `joint` (YAML flow-map entries), the
    /// valves with `valve` each.
    fn pair(valve: &str, joint: &str) -> Result<Terminal, Error> {
        parse(&format!(
            "valves:\n\
             - {{name: flexor, params: {{substeps: 10}}{valve}}}\n\
             - {{name: extensor, params: {{substeps: 10}}{valve}}}\n\
             joints:\n\
             - {{name: elbow, actuator: muscle_pair, valves: [flexor, extensor]{joint}}}\n"
        ))
    }

    #[test]
    fn a_joint_in_position_control_sets_its_valves_and_takes_its_target_in_its_unit() {
        let t = pair("", ", control: position, input: 'step:to=0.5,at=0.1'").unwrap();
        assert!((t.bank.valves().iter()).all(|v| v.params.control == ControlMode::Position));
        let [input] = &t.inputs[..] else {
            panic!("{:?}", t.inputs);
        };
        assert_eq!(input.setpoint, Setpoint::Target { joint: 0 });
        // rad, from the rest position 0
        assert_eq!(input.profile.voltage_at(0.0), 0.0);
        assert_eq!(input.profile.voltage_at(0.1), 0.5);
        // `valves` leaves the valves' own control
        let t = pair(", input: 'step:to=7'", ", control: valves").unwrap();
        assert!((t.bank.valves().iter()).all(|v| v.params.control == ControlMode::Voltage));
        assert_eq!(t.inputs.len(), 2);
    }

    #[test]
    fn a_pressure_valve_takes_pascals_from_the_exhaust_pressure() {
        let t = parse(
            "valves:\n- {name: a, params: {control: pressure}, input: 'step:to=5e5,at=0.1'}\n",
        )
        .unwrap();
        assert_eq!(t.inputs[0].setpoint, Setpoint::Pressure { valve: 0 });
        let exhaust = t.bank.valves()[0].params.exhaust_pressure;
        assert_eq!(t.inputs[0].profile.voltage_at(0.0), exhaust);
    }

    #[test]
    fn control_errors_name_the_field_the_value_and_the_range() {
        let position = ", control: position, input: 'step:to=0.5'";
        let cases = [
            (pair(", input: 'step:to=7'", ", input: 'step:to=0.5'"), "`joints[0].input` = `step:to=0.5` is invalid: allowed none"),
            (pair(", input: 'step:to=7'", ", control: servo"), "`joints[0].control` = `servo` is invalid: allowed valves, position"),
            (pair(", input: 'step:to=7'", position), "`valves[0].input` = `step:to=7` is invalid: allowed none"),
            (pair("", ", control: position"), "`joints[0].input` = missing is invalid: allowed a profile of its setpoint in rad"),
            (pair("", ""), "`valves[0].input` = missing is invalid: allowed a profile of its setpoint in V"),
            (pair("", ", control: position, input: 'step:to=5'"), "`joints[0].input`: `step:to=5` spans 0 to 5 rad: allowed"),
            (
                parse("valves:\n- {name: a, params: {control: pressure}, input: 'step:to=7.5'}\n"),
                "`valves[0].input`: `step:to=7.5` spans 7.5 to 101325 Pa: allowed 101325 to 701325 Pa",
            ),
            (
                parse("valves:\n- {name: a, params: {control: position}, input: 'step:to=7.5'}\n"),
                "`valves[0].params.control` = `position`",
            ),
        ];
        for (result, expected) in cases {
            let e = result.unwrap_err().to_string();
            assert!(e.contains(expected), "{expected}: {e}");
        }
    }

    #[test]
    fn a_description_file_gives_each_valve_its_own_settings() {
        let t = parse(
            "valves:\n\
             - {name: flexor, input: 'step:to=7'}\n\
             - name: extensor\n  preset: mpye_5_1_4\n  flow_model: series\n  \
               params: {supply_pressure: 5.5e5, substeps: 4}\n  input: 'sine:amplitude=1,freq=5'\n",
        )
        .unwrap();
        let v = t.bank.valves();
        assert_eq!(v.len(), 2);
        assert_eq!(v[0].params, ValveParams::preset(DEFAULT_PRESET).unwrap());
        assert_eq!(v[1].params.preset, "mpye_5_1_4");
        assert_eq!(v[1].params.flow_model, FlowModel::Series);
        assert_eq!(
            (v[1].params.supply_pressure, v[1].params.substeps),
            (5.5e5, 4)
        );
        assert_eq!(t.inputs[1].text, "sine:amplitude=1,freq=5");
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
