//! `valve_sim plot position-step`: the step response of a joint in `position` control, its
//! servo driving its valves ([`crate::model::control::servo`]): the target and the joint's
//! position, both muscles' or chambers' pressures (with a muscle pair's pressure setpoints,
//! which its servo hands its valves' pressure loops), and the valves' voltages, one panel each
//! over a shared time axis.
//!
//! Two joints, as `simulate --terminal` builds them (docs/examples/): `elbow`, a muscle pair of
//! two DMSP-20 on a flexor and an extensor valve (one chamber each), its target in rad; and
//! `cylinder`, a DSNU-25 on ports A and B of one valve, its target in m. The target profile
//! reaches the bank as `simulate`'s does ([`Setpoint::before_step`]). `--set` takes the
//! joint's parameters by the node's names (its gains: `position_gain`, `velocity_gain`, ...),
//! every other `--set` goes to the valves (`pressure_gain`, `supply_pressure`, ...).

use crate::cli::simulate::inputs::{Input, Setpoint};
use crate::cli::simulate::ticks::ProfileDriver;
use crate::cli::simulate::{self, single, tick_count, ValveArgs};
use crate::model::{Bank, BankSpec, ControlMode, JointDraft, SpecError, ValveSpec};

use super::canvas::{
    render, time_panels, ImageArgs, PlotError, Series, BLUE_, BROWN_, GREEN_, ORANGE_, PURPLE_,
    RED_,
};
use super::Error;

/// The joints `--joint` names.
pub const JOINTS: &[&str] = &["elbow", "cylinder"];

/// Arguments of `valve_sim plot position-step`.
#[derive(Debug, clap::Args)]
pub struct PositionArgs {
    /// The joint: `elbow` (a muscle pair, target in rad) or `cylinder` (a DSNU-25, target in m).
    #[arg(long, value_name = "J", value_parser = clap::builder::PossibleValuesParser::new(JOINTS))]
    pub joint: String,
    #[command(flatten)]
    pub valve: ValveArgs,
    /// The target's profile (the syntax of `simulate --input`), in the joint's unit, from its
    /// rest position 0 (default: elbow `step:to=0.5,at=0.1`, cylinder
    /// `step:from=0.01,to=0.09,at=0.5`: 10 mm, then 90 mm).
    #[arg(long, value_name = "PROFILE")]
    pub input: Option<String>,
    /// Simulated time, s.
    #[arg(long, value_name = "T", default_value_t = 1.5)]
    pub duration: f64,
    #[command(flatten)]
    pub image: ImageArgs,
}

/// A joint of `--joint`: its actuator kind, its valves and their chambers, its default target.
struct Joint {
    kind: &'static str,
    valves: &'static [&'static str],
    chambers: i64,
    input: &'static str,
    /// The position's unit and its factor from the model's (m or rad).
    unit: &'static str,
    scale: f64,
    title: &'static str,
}

fn joint(name: &str) -> Joint {
    match name {
        "elbow" => Joint {
            kind: "muscle_pair",
            valves: &["flexor", "extensor"],
            chambers: 1,
            input: "step:to=0.5,at=0.1",
            unit: "rad",
            scale: 1.0,
            title: "muscle-pair elbow (2 x DMSP-20)",
        },
        _ => Joint {
            kind: "cylinder",
            valves: &["valve"],
            chambers: 2,
            input: "step:from=0.01,to=0.09,at=0.5",
            unit: "mm",
            scale: 1e3,
            title: "DSNU-25 cylinder",
        },
    }
}

/// One tick: time (ms), target and position (the joint's unit), and per valve its pressures
/// A and B, its pressure setpoint (bar) and its applied voltage (V).
struct Row {
    t_ms: f64,
    target: f64,
    position: f64,
    valves: Vec<[f64; 4]>,
}

/// The bank of joint `j`, its valves and their `--set`s (RK4 substeps 10, what the actuators
/// need at 1 kHz, and the chambers first; `control=position` last).
fn bank(j: &Joint, a: &PositionArgs) -> Result<BankSpec, Error> {
    let (actuator, valve) = single::actuator(j.kind, &a.valve).map_err(simulate::Error::from)?;
    let set = [
        vec![
            "substeps=10".to_string(),
            format!("chambers={}", j.chambers),
        ],
        valve.set.clone(),
    ]
    .concat();
    let mut params = ValveArgs { set, ..valve }.params()?;
    params.control = ControlMode::Position;
    let valves = (j.valves.iter())
        .map(|name| ValveSpec {
            name: name.to_string(),
            params: params.clone(),
        })
        .collect();
    let draft = JointDraft {
        name: a.joint.clone(),
        valves: j.valves.iter().map(|v| v.to_string()).collect(),
        actuator,
    };
    BankSpec::new(valves, vec![draft]).map_err(|e| match e {
        SpecError::Actuator { source, .. } => Error::Actuator(source),
        SpecError::Valve { source, .. } => simulate::Error::Config(source).into(),
        e => unreachable!("a joint of JOINTS with its valves breaks no other rule: {e}"),
    })
}

/// Runs the joint and draws it into `--out`.
pub(super) fn position_step(a: &PositionArgs) -> Result<(), Error> {
    let j = joint(&a.joint);
    let spec = bank(&j, a)?;
    let text = a.input.as_deref().unwrap_or(j.input);
    let setpoint = Setpoint::Target { joint: 0 };
    let input = Input::parse(&spec, setpoint, text).map_err(simulate::Error::from)?;
    let rate_hz = spec.rate_hz();
    let ticks = tick_count(a.duration, rate_hz)?;
    let mut bank = Bank::new(&spec);
    let mut driver = ProfileDriver::new(&input.profile);
    let rows: Vec<Row> = (0..ticks)
        .map(|i| {
            setpoint.before_step(&mut driver, &mut bank, rate_hz, i);
            bank.step(&mut ());
            let outs = bank.outputs();
            let valves = (outs.iter().zip(bank.pressure_setpoints()))
                .map(|(o, p)| [o.pressure_a, o.pressure_b, p].map(|p| p * 1e-5))
                .zip(outs)
                .map(|([a, b, p], o)| [a, b, p, o.applied_voltage])
                .collect();
            let target = bank.targets().next().expect("one joint").position;
            Row {
                t_ms: outs[0].time_s * 1e3,
                target: target * j.scale,
                position: bank.joint_states()[0].position * j.scale,
                valves,
            }
        })
        .collect();
    let title = format!(
        "{} in position control: target {text} {}",
        j.title,
        setpoint.unit(&spec)
    );
    Ok(render(&a.image, |img| draw(img, &title, &j, &rows))?)
}

fn draw(img: &ImageArgs, title: &str, j: &Joint, rows: &[Row]) -> Result<(), PlotError> {
    let series = |f: &dyn Fn(&Row) -> f64| -> Vec<(f64, f64)> {
        rows.iter().map(|r| (r.t_ms, f(r))).collect()
    };
    let valve = |v: usize, k: usize| series(&|r: &Row| r.valves[v][k]);
    let t_end = rows.last().map_or(1.0, |r| r.t_ms);
    let position = format!("position / {}", j.unit);
    let (pressures, voltages): (Vec<Series>, Vec<Series>) = if j.valves.len() == 2 {
        (
            vec![
                ("flexor", RED_, valve(0, 0)),
                ("extensor", BLUE_, valve(1, 0)),
                ("flexor setpoint", PURPLE_, valve(0, 2)),
                ("extensor setpoint", BROWN_, valve(1, 2)),
            ],
            vec![
                ("flexor valve", GREEN_, valve(0, 3)),
                ("extensor valve", ORANGE_, valve(1, 3)),
            ],
        )
    } else {
        (
            vec![
                ("chamber A (piston side)", RED_, valve(0, 0)),
                ("chamber B (rod side)", BLUE_, valve(0, 1)),
            ],
            vec![("valve", GREEN_, valve(0, 3))],
        )
    };
    let content: [(&str, Vec<Series>); 3] = [
        (
            &position,
            vec![
                ("target", ORANGE_, series(&|r| r.target)),
                ("position", BLUE_, series(&|r| r.position)),
            ],
        ),
        ("pressure / bar abs", pressures),
        ("applied voltage / V", voltages),
    ];
    time_panels(img, title, t_end, &content)
}
