//! Golden determinism: for every preset x flow model (one and two chambers), and for the
//! default preset with the other thermodynamic processes and friction models, a fixed setpoint
//! history (steps, a clamped and a rejected command, a sine) through `Valve::new`, `command`
//! and `step`, hashed over the bits of every output field. The expected hashes are committed in
//! `tests/golden/determinism.txt` together with the `MODEL_VERSION` they belong to, so a change
//! of any output bit, in any build, shows up here and must come with a version bump.
//!
//! Regenerate after bumping `valve_sim::model::MODEL_VERSION`:
//! `VALVE_SIM_BLESS=1 cargo test --release --test model_golden`.

mod common;

use std::fmt::Write as _;
use std::path::PathBuf;

use common::Fnv1a;
use valve_sim::model::{
    FlowModel, Output, Valve, ValveParams, DEFAULT_PRESET, MODEL_VERSION, PRESETS,
};

/// Output ticks per case (3 s at the presets' 1 kHz).
const TICKS: u64 = 3000;

/// The setpoint from tick `i` on, or `None` to send nothing at that tick.
fn setpoint(i: u64) -> Option<f64> {
    match i {
        0 => Some(8.0),
        400 => Some(2.0),
        700 => Some(f64::NAN),
        800 => Some(5.0),
        1000 => Some(11.0),
        1300 => Some(0.0),
        1600.. => Some(5.0 + 4.0 * (std::f64::consts::TAU * 7.0 * (i - 1600) as f64 * 1e-3).sin()),
        _ => None,
    }
}

/// Hashes every field of an output (floats as their bits) as little-endian words.
trait HashOutput {
    fn output(&mut self, o: &Output);
}

impl HashOutput for Fnv1a {
    fn output(&mut self, o: &Output) {
        // Exhaustive destructuring: a new output field must be added to the hash.
        let Output {
            tick,
            time_s,
            command_voltage,
            applied_voltage,
            control_force,
            spool_position,
            spool_velocity,
            opening,
            edge_mass_flow,
            mass_flow,
            volume_flow,
            standard_volume_flow,
            pressure_a,
            pressure_b,
            supply_pressure,
            exhaust_pressure,
            flow_regime,
            gas_dynamic_force,
            clamped_commands,
            rejected_commands,
        } = *o;
        self.word(tick);
        let [g0, g1, g2, g3] = edge_mass_flow;
        for x in [
            time_s,
            command_voltage,
            applied_voltage,
            control_force,
            spool_position,
            spool_velocity,
            opening,
            g0,
            g1,
            g2,
            g3,
            mass_flow,
            volume_flow,
            standard_volume_flow,
            pressure_a,
            pressure_b,
            supply_pressure,
            exhaust_pressure,
        ] {
            self.word(x.to_bits());
        }
        self.word(flow_regime as u64);
        self.word(gas_dynamic_force.to_bits());
        self.word(clamped_commands);
        self.word(rejected_commands);
    }
}

/// The hash of the fixed setpoint history with parameters `p`.
fn hash_run(p: ValveParams) -> u64 {
    let mut valve = Valve::new(p).expect("a stable parameter set");
    let mut h = Fnv1a::default();
    for i in 0..TICKS {
        if let Some(u) = setpoint(i) {
            valve.command(u);
        }
        h.output(&valve.step());
    }
    h.finish()
}

/// Settings beyond the presets' own (isothermal, Karnopp or no friction), on the default preset.
const VARIANTS: &[&str] = &[
    "thermo_process=adiabatic",
    "thermo_process=polytropic",
    "friction_model=stribeck",
    "gas_dynamic_forces=off",
    "t_em=0",
];

/// `(case name, hash)` of every case, in a fixed order.
fn hashes() -> Vec<(String, u64)> {
    let mut cases = Vec::new();
    for model in FlowModel::ALL {
        for preset in PRESETS {
            for chambers in [1, 2] {
                let mut p = ValveParams::preset(preset).expect("preset");
                p.flow_model = model;
                p.chambers = chambers;
                let name = format!("{preset} {model} chambers={chambers}");
                cases.push((name, hash_run(p)));
            }
        }
        for variant in VARIANTS {
            let mut p = ValveParams::preset(DEFAULT_PRESET).expect("preset");
            p.flow_model = model;
            p.chambers = 2;
            p.set_assignment(variant).expect("variant");
            let name = format!("{DEFAULT_PRESET} {model} chambers=2 {variant}");
            cases.push((name, hash_run(p)));
        }
    }
    cases
}

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/determinism.txt")
}

const REGENERATE: &str = "VALVE_SIM_BLESS=1 cargo test --release --test model_golden";

/// The committed file: its model version and `(case name, hash)` lines.
fn read_golden() -> Option<(u32, Vec<(String, u64)>)> {
    let text = std::fs::read_to_string(golden_path()).ok()?;
    let mut version = None;
    let mut cases = Vec::new();
    for line in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        if let Some(v) = line.strip_prefix("model_version ") {
            version = Some(v.trim().parse().expect("model_version is an integer"));
        } else {
            let (name, hash) = line.rsplit_once(' ').expect("`case hash` line");
            let hash = u64::from_str_radix(hash, 16).expect("hex hash");
            cases.push((name.to_string(), hash));
        }
    }
    Some((version.expect("a model_version line"), cases))
}

fn write_golden(cases: &[(String, u64)]) {
    let mut text = String::from(
        "# Golden output hashes of the model (tests/model_golden.rs): FNV-1a 64 over the bits\n\
         # of every Output field of a fixed setpoint history, per preset, flow model, chambers.\n",
    );
    writeln!(text, "# Regenerate: {REGENERATE}").unwrap();
    writeln!(text, "model_version {MODEL_VERSION}").unwrap();
    for (name, hash) in cases {
        writeln!(text, "{name} {hash:016x}").unwrap();
    }
    std::fs::create_dir_all(golden_path().parent().unwrap()).unwrap();
    std::fs::write(golden_path(), text).unwrap();
}

#[test]
fn model_output_bits_match_the_golden_hashes_of_this_model_version() {
    let actual = hashes();
    let golden = read_golden();
    if std::env::var_os("VALVE_SIM_BLESS").is_some_and(|v| v == "1") {
        if let Some((version, expected)) = &golden {
            assert!(
                *version != MODEL_VERSION || expected == &actual,
                "refusing to overwrite the hashes of model version {version} with different \
                 ones: bump MODEL_VERSION (src/model/mod.rs) first"
            );
        }
        write_golden(&actual);
        return;
    }
    let (version, expected) = golden.unwrap_or_else(|| {
        panic!(
            "{} is missing: generate it with {REGENERATE}",
            golden_path().display()
        )
    });
    assert_eq!(
        version,
        MODEL_VERSION,
        "{} holds the hashes of model version {version}, the model is version {MODEL_VERSION}: \
         regenerate it with {REGENERATE}",
        golden_path().display()
    );
    let changed: Vec<&str> = actual
        .iter()
        .filter(|case| !expected.contains(case))
        .map(|(name, _)| name.as_str())
        .collect();
    assert!(
        changed.is_empty() && expected.len() == actual.len(),
        "the model's output bits changed for {} of {} cases (first: {:?}); if the change is \
         intended, bump MODEL_VERSION (src/model/mod.rs) and regenerate the hashes with \
         {REGENERATE}",
        changed.len().max(expected.len().abs_diff(actual.len())),
        actual.len(),
        changed.first(),
    );
}
