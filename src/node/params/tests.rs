//! The parameters: names, defaults, validation, terminal prefixes, joints.

use super::table::*;
use super::value::*;
use super::*;
use crate::model::{param_spec, Actuator, ControlMode};

fn cli(name: &str, value: ParameterValue) -> ParamAssignment {
    ParamAssignment {
        name: name.into(),
        value,
        origin: Origin::CommandLine,
    }
}

#[test]
fn node_and_model_names_do_not_collide() {
    let names = Config::from_assignments(&[]).unwrap().0.names();
    let mut dedup = names.clone();
    dedup.dedup();
    assert_eq!(names, dedup);
    for spec in param_specs() {
        assert!(names.contains(&spec.name.to_string()));
    }
}

#[test]
fn every_parameter_round_trips_and_is_described() {
    let (c, _) = Config::from_assignments(&[]).unwrap();
    assert_eq!(c.valves[0].settings.preset, DEFAULT_PRESET);
    for (name, value) in c.values() {
        let d = c.describe(&name).unwrap();
        assert_eq!(d.ptype, value.to_parameter_type(), "{name}");
        assert!(d.description.len() > 20, "{name}: {}", d.description);
        // Setting a parameter to its own value at start-up changes nothing.
        assert_eq!(c.with(&name, &value, true).unwrap(), c, "{name}");
    }
}

#[test]
fn start_up_order_preset_first_then_overrides() {
    let (c, _) = Config::from_assignments(&[
        cli("supply_pressure", ParameterValue::Integer(600_000)),
        cli("preset", ParameterValue::String(DEFAULT_PRESET.into())),
        cli("clock_mode", ParameterValue::String("lockstep".into())),
    ])
    .unwrap();
    assert_eq!(c.valves[0].params.supply_pressure, 6e5);
    assert_eq!(c.node.clock_mode, ClockMode::Lockstep);
}

#[test]
fn bad_values_are_rejected_with_a_reason() {
    let (c, _) = Config::from_assignments(&[]).unwrap();
    for (name, v, needle) in [
        (
            "supply_pressure",
            ParameterValue::Double(-1.0),
            "supply_pressure",
        ),
        (
            "supply_pressure",
            ParameterValue::String("x".into()),
            "not a number",
        ),
        ("failsafe_voltage", ParameterValue::Double(11.0), "[0, 10]"),
        (
            "failsafe_voltage",
            ParameterValue::Double(f64::NAN),
            "out of range",
        ),
        (
            "clock_mode",
            ParameterValue::String("fast".into()),
            "wall, sim, lockstep",
        ),
        ("record", ParameterValue::Integer(1), "record"),
        (
            "cpu_dma_latency_us",
            ParameterValue::Integer(-2),
            "allowed [-1, 1000000]",
        ),
        (
            "cpu_dma_latency_us",
            ParameterValue::Double(0.0),
            "not a valid integer",
        ),
        ("nonexistent", ParameterValue::Integer(1), "unknown"),
    ] {
        let e = c.with(name, &v, true).unwrap_err().to_string();
        assert!(e.contains(needle), "{name}: {e}");
    }
    let e = c.with("clock_mode", &ParameterValue::String("sim".into()), false);
    assert!(e.unwrap_err().to_string().contains("read-only"));
    let e = Config::from_assignments(&[cli("bogus", ParameterValue::Integer(1))]);
    assert!(e.unwrap_err().to_string().contains("bogus"));
}

#[test]
fn atomic_set_is_all_or_nothing() {
    let (c, _) = Config::from_assignments(&[]).unwrap();
    let r = c.with_all(&[
        ("failsafe_voltage".into(), ParameterValue::Double(4.0)),
        ("failsafe_voltage".into(), ParameterValue::Double(40.0)),
    ]);
    assert!(r.is_err());
    let (ok, _) = c
        .with_all(&[("command_timeout".into(), ParameterValue::Double(0.5))])
        .unwrap();
    assert_eq!(ok.valves[0].settings.command_timeout, 0.5);
    assert_eq!(c.valves[0].settings.command_timeout, 0.0);
}

#[test]
fn cpu_dma_latency_defaults_to_minus_one_leaving_the_system_alone_and_zero_opts_in() {
    let (c, _) = Config::from_assignments(&[]).unwrap();
    assert_eq!(c.node.cpu_dma_latency_us, None);
    let name = "cpu_dma_latency_us";
    assert_eq!(c.get(name), Some(ParameterValue::Integer(-1)));
    let on = c.with(name, &ParameterValue::Integer(0), true).unwrap();
    assert_eq!(on.node.cpu_dma_latency_us, Some(0));
    assert_eq!(on.get(name), Some(ParameterValue::Integer(0)));
    let d = c.describe(name).unwrap();
    assert!(d.read_only && d.int_range == Some((-1, MAX_CPU_DMA_LATENCY_US)));
    assert!(c
        .with(name, &ParameterValue::Integer(10), false)
        .unwrap_err()
        .to_string()
        .contains("read-only"));
}

#[test]
fn wildcard_unknowns_are_skipped() {
    let a = ParamAssignment {
        name: "another_nodes_parameter".into(),
        value: ParameterValue::Boolean(false),
        origin: Origin::WildcardFile("x.yaml".into()),
    };
    let (_, skipped) = Config::from_assignments(std::slice::from_ref(&a)).unwrap();
    assert_eq!(skipped, vec![a]);
}

#[test]
fn node_defaults_are_the_documented_ones() {
    let (c, _) = Config::from_assignments(&[]).unwrap();
    assert_eq!(
        c.node,
        NodeSettings {
            clock_mode: ClockMode::Wall,
            real_time_factor: 1.0,
            record: true,
            record_dir: "recordings".into(),
            record_max_duration: 0.0,
            record_max_size: 0,
            cpu_dma_latency_us: None,
            use_sim_time: false,
            per_valve_rate_hz: 10.0,
        }
    );
    assert_eq!(
        c.valves[0].settings,
        ValveSettings {
            preset: DEFAULT_PRESET.into(),
            command_timeout: 0.0,
            failsafe_voltage: 5.0,
        }
    );
}

#[test]
fn integer_set_on_a_float_parameter_is_applied_and_reported_as_the_double() {
    // `ros2 param set /valve_sim supply_pressure 800000` sends an integer: the loop and the
    // recording get the double the node applied, or a replay refuses the integer.
    let (c, _) = Config::from_assignments(&[]).unwrap();
    let set = [("supply_pressure".into(), ParameterValue::Integer(800_000))];
    let (next, applied) = c.with_all(&set).unwrap();
    assert_eq!(next.valves[0].params.supply_pressure, 8e5);
    assert_eq!(
        applied,
        [("supply_pressure".into(), ParameterValue::Double(8e5))]
    );
    let set = [("failsafe_voltage".into(), ParameterValue::Integer(4))];
    let applied = c.with_all(&set).unwrap().1;
    assert_eq!(
        applied,
        [("failsafe_voltage".into(), ParameterValue::Double(4.0))]
    );
}

#[test]
fn use_sim_time_is_accepted_and_says_what_it_does_here() {
    let on = |mode: &str| {
        Config::from_assignments(&[
            cli("use_sim_time", ParameterValue::Boolean(true)),
            cli("clock_mode", ParameterValue::String(mode.into())),
        ])
        .unwrap()
        .0
    };
    let c = on("wall");
    assert!(c.node.use_sim_time);
    assert_eq!(c.get("use_sim_time"), Some(ParameterValue::Boolean(true)));
    let d = c.describe("use_sim_time").unwrap();
    assert!(d.ptype == ParameterType::Bool && d.read_only);
    assert!(d.description.contains("/clock"), "{}", d.description);
    let info = |c: &Config| {
        c.startup_log()
            .into_iter()
            .filter(|(l, _)| *l == LogLevel::Info)
            .map(|(_, m)| m)
            .collect::<Vec<_>>()
    };
    assert!(
        info(&c)[0].contains("keeps the system clock"),
        "{:?}",
        info(&c)
    );
    assert!(info(&on("sim"))[0].contains("publishes /clock"));
    let (off, _) = Config::from_assignments(&[]).unwrap();
    assert!(info(&off).is_empty());
}

#[test]
fn startup_log_has_every_parameter_at_debug() {
    let (c, _) = Config::from_assignments(&[]).unwrap();
    let debug: Vec<String> = c
        .startup_log()
        .into_iter()
        .filter(|(l, _)| *l == LogLevel::Debug)
        .map(|(_, m)| m)
        .collect();
    assert_eq!(debug.len(), c.names().len());
    assert!(debug.contains(&"parameter failsafe_voltage = 5".to_string()));
}

#[test]
fn a_number_that_yaml_read_as_a_string_is_refused_saying_how_to_write_it() {
    // `ros2 param set /valve_sim supply_pressure 6e5`: YAML 1.1 reads `6e5` as a string.
    let (c, _) = Config::from_assignments(&[]).unwrap();
    for (text, hint) in [
        ("6e5", "write `6.0e+5` or `600000.0`"),
        ("2.5E-3", "write `2.5e-3` or `0.0025`"),
    ] {
        let e = c
            .with(
                "supply_pressure",
                &ParameterValue::String(text.into()),
                false,
            )
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "parameter `supply_pressure`: string `{text}` is not a number: YAML reads \
                 `{text}` as a string; {hint}"
            )
        );
    }
}

#[test]
fn start_up_errors_name_parameter_value_allowed_and_origin() {
    let allowed = |name| param_spec(name).unwrap().kind.to_string();
    for (name, value, text) in [
        (
            "supply_pressure",
            ParameterValue::String("lots".into()),
            "parameter `supply_pressure`: string `lots` is not a number (-p)".to_string(),
        ),
        (
            "substeps",
            ParameterValue::Double(2.5),
            format!(
                "parameter `substeps`: double 2.5 does not fit {} (-p)",
                allowed("substeps")
            ),
        ),
        (
            "flow_model",
            ParameterValue::Integer(3),
            format!(
                "parameter `flow_model`: integer 3 does not fit {} (-p)",
                allowed("flow_model")
            ),
        ),
        (
            "clock_mode",
            ParameterValue::String("fast".into()),
            "parameter `clock_mode` = `fast` is not one of wall, sim, lockstep (-p)".to_string(),
        ),
        (
            "record_dir",
            ParameterValue::String(String::new()),
            "parameter `record_dir`: string `` is not a valid string (-p)".to_string(),
        ),
        (
            "no_such_parameter",
            ParameterValue::Integer(1),
            "unknown parameter `no_such_parameter` (-p)".to_string(),
        ),
        (
            "preset",
            ParameterValue::Integer(3),
            "parameter `preset` (-p): integer 3 is not a string".to_string(),
        ),
    ] {
        let e = Config::from_assignments(&[cli(name, value)]).unwrap_err();
        assert_eq!(e.to_string(), text);
    }
    let e = Config::from_assignments(&[cli("preset", ParameterValue::String("x".into()))]);
    assert!(matches!(
        e,
        Err(ParamError::Preset {
            source: ConfigError::UnknownPreset(..),
            ..
        })
    ));
}

#[test]
fn ros_values_convert_to_the_models_and_back() {
    for (ros, model) in [
        (ParameterValue::Double(4.5), ParamValue::F64(4.5)),
        (ParameterValue::Integer(7), ParamValue::I64(7)),
        (
            ParameterValue::String("series".into()),
            ParamValue::Str("series".into()),
        ),
    ] {
        assert_eq!(to_model_value(&ros), Some(model.clone()));
        assert_eq!(to_ros_value(model), ros);
    }
    assert_eq!(
        to_model_value(&ParameterValue::Boolean(true)),
        Some(ParamValue::Str("true".into()))
    );
    assert_eq!(to_model_value(&ParameterValue::IntegerArray(vec![1])), None);
    assert_eq!(
        show_value(&ParameterValue::IntegerArray(vec![1, 2])),
        "[1, 2]"
    );
}

fn terminal(names: &[&str], more: &[ParamAssignment]) -> Result<Config, ParamError> {
    let names = names.iter().map(|n| n.to_string()).collect();
    let mut a = vec![cli(VALVES, ParameterValue::StringArray(names))];
    a.extend(more.iter().cloned());
    Config::from_assignments(&a).map(|(c, _)| c)
}

fn double(x: f64) -> ParameterValue {
    ParameterValue::Double(x)
}

#[test]
fn no_or_an_empty_valves_list_is_exactly_the_single_valve() {
    let (single, _) = Config::from_assignments(&[]).unwrap();
    let empty = [cli(VALVES, ParameterValue::BooleanArray(vec![]))];
    assert_eq!(Config::from_assignments(&empty).unwrap().0, single);
    assert!(!single.terminal() && single.valves.len() == 1);
    assert_eq!(
        single.get(VALVES),
        Some(ParameterValue::StringArray(vec![]))
    );
    assert!(single.has("supply_pressure") && !single.has("a.supply_pressure"));
    let d = single.describe(VALVES).unwrap();
    assert!(d.read_only && d.ptype == ParameterType::StringArray);
}

#[test]
fn a_terminal_prefixes_every_valve_parameter_and_keeps_the_node_wide_ones() {
    let c = terminal(&["flexor", "extensor"], &[]).unwrap();
    let names = c.names();
    let per_valve = VALVE_SHELL_PARAMS.len() + param_specs().len() - TERMINAL_WIDE.len();
    // `valves` and `joints` (empty) besides the tables.
    let node_wide = NODE_PARAMS.len() + 2 + TERMINAL_WIDE.len() + VALVE_SHELL_PARAMS.len();
    assert_eq!(names.len(), node_wide + 2 * per_valve);
    for n in [
        "flexor.supply_pressure",
        "extensor.flow_model",
        "flexor.preset",
        "extensor.command_timeout",
        "rate_hz",
        "substeps",
        "clock_mode",
        "per_valve_rate_hz",
        "preset",
    ] {
        assert!(names.contains(&n.to_string()), "{n}");
        assert!(
            c.get(n).is_some() && c.describe(n).unwrap().name == n,
            "{n}"
        );
    }
    for n in [
        "supply_pressure",
        "flexor.rate_hz",
        "wrist.supply_pressure",
        "flexor.",
    ] {
        assert!(!c.has(n), "{n}");
    }
    assert_eq!(
        c.get(VALVES),
        Some(ParameterValue::StringArray(vec![
            "flexor".into(),
            "extensor".into()
        ]))
    );
    // Every listed parameter round-trips and is described.
    for (name, value) in c.values() {
        assert_eq!(
            c.describe(&name).unwrap().ptype,
            value.to_parameter_type(),
            "{name}"
        );
        assert_eq!(c.with(&name, &value, true).unwrap(), c, "{name}");
    }
    assert!(c
        .describe("flexor.supply_pressure")
        .unwrap()
        .description
        .contains("Pa"));
    assert!(c.describe("preset").unwrap().read_only);
}

#[test]
fn each_valve_s_preset_sets_its_defaults_then_the_node_wide_and_own_values_apply() {
    let c = terminal(
        &["a", "b", "c"],
        &[
            cli("preset", ParameterValue::String("paper".into())),
            cli("b.preset", ParameterValue::String("mpye_5_m5".into())),
            cli("b.supply_pressure", double(6e5)),
            cli("command_timeout", double(0.5)),
            cli("c.command_timeout", double(0.2)),
            cli("rate_hz", double(500.0)),
        ],
    )
    .unwrap();
    let presets: Vec<&str> = c
        .valves
        .iter()
        .map(|v| v.settings.preset.as_str())
        .collect();
    assert_eq!(presets, ["paper", "mpye_5_m5", "paper"]);
    assert_eq!(c.valves[0].params, {
        let mut p = ValveParams::preset("paper").unwrap();
        p.rate_hz = 500.0;
        p
    });
    assert_eq!(c.valves[1].params.supply_pressure, 6e5);
    let timeouts: Vec<f64> = c
        .valves
        .iter()
        .map(|v| v.settings.command_timeout)
        .collect();
    assert_eq!(timeouts, [0.5, 0.5, 0.2]);
    assert!(c.valves.iter().all(|v| v.params.rate_hz == 500.0));
    assert_eq!(c.rate_hz(), 500.0);
}

#[test]
fn a_terminal_s_errors_name_the_prefixed_parameter() {
    let c = terminal(&["flexor", "extensor"], &[]).unwrap();
    for (name, value, text) in [
        (
            "flexor.supply_pressure",
            double(-1.0),
            "parameter `flexor.supply_pressure` = -1",
        ),
        (
            "extensor.failsafe_voltage",
            double(11.0),
            "parameter `extensor.failsafe_voltage` = 11",
        ),
        (
            "flexor.flow_model",
            ParameterValue::Integer(3),
            "parameter `flexor.flow_model`: integer 3",
        ),
        (
            "flexor.supply_pressure",
            ParameterValue::String("x".into()),
            "`flexor.supply_pressure`: string `x` is not a number",
        ),
        ("flexor.x_max", double(1.0), "flexor.x_max"),
        (
            "flexor.rate_hz",
            double(1.0),
            "unknown parameter `flexor.rate_hz`",
        ),
    ] {
        let e = c.with(name, &value, true).unwrap_err().to_string();
        assert!(e.contains(text), "{name}: {e}");
    }
    for name in ["flexor.flow_model", "preset", "command_timeout", VALVES] {
        let v = c.get(name).unwrap();
        let e = c.with(name, &v, false).unwrap_err();
        assert_eq!(e, ParamError::ReadOnly(name.into()), "{name}");
    }
    // Atomic: one bad value for one valve changes no valve.
    let r = c.with_all(&[
        ("flexor.supply_pressure".into(), double(6e5)),
        ("extensor.supply_pressure".into(), double(-6e5)),
    ]);
    assert!(r
        .unwrap_err()
        .to_string()
        .contains("extensor.supply_pressure"));
    let (ok, applied) = c
        .with_all(&[(
            "extensor.supply_pressure".into(),
            ParameterValue::Integer(600_000),
        )])
        .unwrap();
    assert_eq!(ok.valves[1].params.supply_pressure, 6e5);
    assert_eq!(ok.valves[0].params, c.valves[0].params);
    assert_eq!(applied, [("extensor.supply_pressure".into(), double(6e5))]);
}

fn muscle(more: &[ParamAssignment]) -> Result<Config, ParamError> {
    let mut a = vec![
        cli("actuator", ParameterValue::String("muscle".into())),
        cli("chambers", ParameterValue::Integer(1)),
        cli("substeps", ParameterValue::Integer(10)),
    ];
    a.extend_from_slice(more);
    Config::from_assignments(&a).map(|(c, _)| c)
}

#[test]
fn a_single_muscle_has_its_preset_length_and_load_and_refuses_bad_ones() {
    let c = muscle(&[]).unwrap();
    let text = |v: &str| ParameterValue::String(v.into());
    for (name, value) in c.values() {
        let d = c.describe(&name).unwrap();
        assert_eq!(d.ptype, value.to_parameter_type(), "{name}");
        assert_eq!(c.with(&name, &value, true).unwrap(), c, "{name}");
    }
    assert_eq!(c.get("actuator"), Some(text("muscle")));
    assert_eq!(c.get("muscle_preset"), Some(text("dmsp_20")));
    assert_eq!(c.get("muscle_length"), Some(double(0.2)));
    assert_eq!(c.get("load_mass"), Some(double(5.0)));
    assert_eq!(c.get("load_force"), Some(double(200.0)));
    assert!(c.describe("muscle_preset").unwrap().read_only);
    assert!(!c.describe("load_force").unwrap().read_only);
    assert!(c.describe("load_torque").is_none() && c.describe("bore").is_none());
    // The load changes while running; the preset and the length do not.
    let (loaded, _) = c.with_all(&[("load_force".into(), double(50.0))]).unwrap();
    assert_eq!(loaded.get("load_force"), Some(double(50.0)));
    let e = c
        .with("muscle_preset", &text("dmsp_40"), false)
        .unwrap_err();
    assert!(matches!(e, ParamError::ReadOnly(_)), "{e}");
    // The preset sets the size (DMSP-40: r0 = 20 mm), the length applies on top.
    let big = muscle(&[
        cli("muscle_preset", text("dmsp_40")),
        cli("muscle_length", double(0.5)),
    ])
    .unwrap();
    let Actuator::Muscle(m) = big.joints[0].actuator else {
        panic!("{:?}", big.joints[0].actuator)
    };
    assert_eq!((m.muscle.radius, m.muscle.length), (0.02, 0.5));
    assert_eq!(big.get("muscle_preset"), Some(text("dmsp_40")));
    let e = muscle(&[cli("muscle_preset", text("dmsp_30"))]).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("`muscle_preset` = `dmsp_30`") && msg.contains("dmsp_10, dmsp_20, dmsp_40"),
        "{msg}"
    );
    let e = muscle(&[cli("muscle_length", double(50.0))]).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("`muscle_length` = 50") && msg.contains("allowed [0.01, 10]"),
        "{msg}"
    );
    let e = muscle(&[cli("load_mass", double(0.0))]).unwrap_err();
    assert!(e.to_string().contains("`load_mass` = 0"), "{e}");
    // On two chambers the muscle (port A only) is refused, naming what it needs.
    let e = muscle(&[cli("chambers", ParameterValue::Integer(2))]).unwrap_err();
    assert!(
        e.to_string()
            .contains("muscle actuator needs 1 valve(s) with `chambers` = 1"),
        "{e}"
    );
    // In a terminal: prefixed by the joint.
    let strings =
        |v: &[&str]| ParameterValue::StringArray(v.iter().map(|s| s.to_string()).collect());
    let t = terminal(
        &["lift"],
        &[
            cli("joints", strings(&["arm"])),
            cli("arm.actuator", text("muscle")),
            cli("arm.valves", strings(&["lift"])),
            cli("arm.muscle_preset", text("dmsp_10")),
            cli("lift.chambers", ParameterValue::Integer(1)),
            cli("substeps", ParameterValue::Integer(10)),
        ],
    )
    .unwrap();
    assert_eq!(t.get("arm.muscle_preset"), Some(text("dmsp_10")));
    assert!(t.names().contains(&"arm.load_mass".to_string()));
    let e = t
        .with_all(&[("arm.load_force".into(), double(-2e6))])
        .unwrap_err();
    assert!(e.to_string().contains("`arm.load_force` = -2000000"), "{e}");
}

#[test]
fn bad_valves_lists_are_refused_naming_the_parameter() {
    let list = |names: &[&str]| names.iter().map(|n| n.to_string()).collect();
    for (value, why) in [
        (ParameterValue::StringArray(list(&["a", "a"])), "twice"),
        (ParameterValue::StringArray(list(&["a/b"])), "token"),
        (ParameterValue::StringArray(list(&["1a"])), "token"),
        (ParameterValue::StringArray(list(&[""])), "token"),
        (ParameterValue::String("a".into()), "not a list"),
        (ParameterValue::IntegerArray(vec![1]), "not a list"),
    ] {
        let e = Config::from_assignments(&[cli(VALVES, value)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("parameter `valves`") && e.contains(why), "{e}");
    }
    let e = terminal(&["a"], &[cli("b.supply_pressure", double(6e5))]).unwrap_err();
    assert!(
        e.to_string()
            .contains("unknown parameter `b.supply_pressure`"),
        "{e}"
    );
    // A wildcard section's names for other valves (or none) are skipped, not errors.
    let shared = ParamAssignment {
        name: "b.supply_pressure".into(),
        value: double(6e5),
        origin: Origin::WildcardFile("x.yaml".into()),
    };
    let names = ParameterValue::StringArray(list(&["a"]));
    let (_, skipped) = Config::from_assignments(&[cli(VALVES, names), shared.clone()]).unwrap();
    assert_eq!(skipped, [shared]);
}

#[test]
fn the_split_parameters_are_read_only_and_refused_out_of_range_naming_the_range() {
    for (name, value) in [
        ("record_max_duration", ParameterValue::Double(-1.0)),
        ("record_max_duration", ParameterValue::Double(1e9)),
        ("record_max_size", ParameterValue::Integer(-5)),
    ] {
        let e = Config::from_assignments(&[cli(name, value)])
            .unwrap_err()
            .to_string();
        assert!(e.contains(name) && e.contains("allowed ["), "{e}");
    }
    let (c, _) = Config::from_assignments(&[
        cli("record_max_duration", ParameterValue::Double(600.0)),
        cli("record_max_size", ParameterValue::Integer(1 << 30)),
    ])
    .unwrap();
    assert_eq!(
        (c.node.record_max_duration, c.node.record_max_size),
        (600.0, 1 << 30)
    );
    let d = c.describe("record_max_duration").unwrap();
    assert!(
        d.read_only && d.float_range == Some((0.0, 604_800.0)),
        "{d:?}"
    );
    let d = c.describe("record_max_size").unwrap();
    assert!(d.read_only && d.int_range == Some((0, 1 << 40)), "{d:?}");
}

#[test]
fn joint_parameters_are_described_with_the_range_a_value_outside_is_refused_by() {
    let text = |v: &str| ParameterValue::String(v.into());
    let strings =
        |v: &[&str]| ParameterValue::StringArray(v.iter().map(|s| s.to_string()).collect());
    let cylinder = vec![
        cli("actuator", text("cylinder")),
        cli("chambers", ParameterValue::Integer(2)),
        cli("substeps", ParameterValue::Integer(10)),
    ];
    let single_muscle = vec![
        cli("actuator", text("muscle")),
        cli("chambers", ParameterValue::Integer(1)),
        cli("substeps", ParameterValue::Integer(10)),
    ];
    let pair = vec![
        cli(VALVES, strings(&["flexor", "extensor"])),
        cli("flexor.chambers", ParameterValue::Integer(1)),
        cli("extensor.chambers", ParameterValue::Integer(1)),
        cli("substeps", ParameterValue::Integer(10)),
        cli("joints", strings(&["elbow"])),
        cli("elbow.actuator", text("muscle_pair")),
        cli("elbow.valves", strings(&["flexor", "extensor"])),
    ];
    let mut checked = Vec::new();
    for base in [cylinder, single_muscle, pair] {
        let (c, _) = Config::from_assignments(&base).unwrap();
        let prefix = if c.terminal() { "elbow." } else { "" };
        let actuator = c.joints[0].actuator;
        for p in crate::model::actuator::table::params_of(&actuator) {
            let name = format!("{prefix}{}", p.name);
            let d = c.describe(&name).unwrap();
            let (min, max) = d.float_range.unwrap_or_else(|| panic!("{name}: no range"));
            let range = format!("[{min}, {max}]");
            assert!(
                d.description.contains(&format!("range {range}")),
                "{name}: {}",
                d.description
            );
            // Just outside the described range, the value is refused naming that range.
            let mut outside = base.clone();
            outside.push(cli(&name, double(max + max.abs().max(1.0))));
            let e = Config::from_assignments(&outside).unwrap_err().to_string();
            assert!(
                e.contains(&format!("`{name}`")) && e.contains(&format!("allowed {range}")),
                "{e}"
            );
            checked.push(name);
        }
    }
    assert!(
        checked.contains(&"elbow.load_torque".to_string()) && checked.contains(&"bore".to_string())
    );
    let (c, _) = Config::from_assignments(&[]).unwrap();
    assert!(c.describe("bore").is_none());
}

#[test]
fn joints_on_a_single_valve_are_refused_saying_that_valves_make_a_terminal() {
    let strings =
        |v: &[&str]| ParameterValue::StringArray(v.iter().map(|s| s.to_string()).collect());
    let e = Config::from_assignments(&[cli("joints", strings(&["elbow"]))])
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("unknown parameter `joints`: joints are a valve terminal's: `-p valves:=[flexor, extensor]` makes the node a terminal"),
        "{e}"
    );
    let e = terminal(
        &["a"],
        &[cli("actuator", ParameterValue::String("cylinder".into()))],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("unknown parameter `actuator`: a terminal's actuators belong to its joints: `joints:=[elbow]`"), "{e}");
    // Other names stay plainly unknown.
    let e = Config::from_assignments(&[cli("nope", double(1.0))])
        .unwrap_err()
        .to_string();
    assert_eq!(e, "unknown parameter `nope` (-p)");
}

#[test]
fn every_numeric_parameter_is_described_with_its_range_in_the_text_and_as_numbers() {
    let text = |v: &str| ParameterValue::String(v.into());
    let strings =
        |v: &[&str]| ParameterValue::StringArray(v.iter().map(|s| s.to_string()).collect());
    let configs = [
        vec![],
        vec![
            cli("actuator", text("cylinder")),
            cli("chambers", ParameterValue::Integer(2)),
            cli("substeps", ParameterValue::Integer(10)),
        ],
        vec![
            cli(VALVES, strings(&["flexor", "extensor"])),
            cli("flexor.chambers", ParameterValue::Integer(1)),
            cli("extensor.chambers", ParameterValue::Integer(1)),
            cli("joints", strings(&["elbow"])),
            cli("elbow.actuator", text("muscle_pair")),
            cli("elbow.valves", strings(&["flexor", "extensor"])),
        ],
    ];
    for assignments in configs {
        let (c, _) = Config::from_assignments(&assignments).unwrap();
        for name in c.names() {
            let d = c.describe(&name).unwrap();
            let (min, max) = match d.ptype {
                ParameterType::Double => d.float_range.unwrap_or_else(|| panic!("{name}")),
                ParameterType::Integer => {
                    let (a, b) = d.int_range.unwrap_or_else(|| panic!("{name}"));
                    (a as f64, b as f64)
                }
                _ => continue,
            };
            let range = format!("range [{min}, {max}]");
            assert!(d.description.contains(&range), "{name}: {}", d.description);
        }
    }
}

#[test]
fn a_joint_s_control_alias_puts_its_valves_in_position_mode_and_is_described() {
    let text = |v: &str| ParameterValue::String(v.into());
    let strings =
        |v: &[&str]| ParameterValue::StringArray(v.iter().map(|s| s.to_string()).collect());
    let pair = |control: &str, kind: &str, valves: &[&str]| {
        terminal(
            &["flexor", "extensor", "spare"],
            &[
                cli("flexor.chambers", ParameterValue::Integer(1)),
                cli("extensor.chambers", ParameterValue::Integer(1)),
                cli("substeps", ParameterValue::Integer(10)),
                cli("joints", strings(&["elbow"])),
                cli("elbow.actuator", text(kind)),
                cli("elbow.valves", strings(valves)),
                cli("elbow.control", text(control)),
            ],
        )
    };
    let c = pair("position", "muscle_pair", &["flexor", "extensor"]).unwrap();
    let control = |c: &Config, v: usize| c.valves[v].params.control;
    assert_eq!(
        [control(&c, 0), control(&c, 1), control(&c, 2)],
        [
            ControlMode::Position,
            ControlMode::Position,
            ControlMode::Voltage
        ]
    );
    assert!(c.bank_spec().is_ok());
    assert!(c.names().contains(&"elbow.control".to_string()));
    assert_eq!(c.get("elbow.control"), Some(text("position")));
    let d = c.describe("elbow.control").unwrap();
    assert!(
        d.read_only && d.description.contains("one of: valves, position"),
        "{d:?}"
    );
    // Read-only while running, like `control`.
    let e = c
        .with_all(&[("elbow.control".into(), text("valves"))])
        .unwrap_err();
    assert_eq!(e, ParamError::ReadOnly("elbow.control".into()));
    let c = pair("valves", "muscle_pair", &["flexor", "extensor"]).unwrap();
    assert_eq!(control(&c, 0), ControlMode::Voltage);
    assert_eq!(c.get("elbow.control"), Some(text("valves")));
    let e = pair("servo", "muscle_pair", &["flexor", "extensor"])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`elbow.control` = `servo` is not one of valves, position"),
        "{e}"
    );
    let e = pair("position", "muscle", &["flexor"])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`elbow.control` = `position`") && e.contains("allowed: valves"),
        "{e}"
    );
}

/// The bug: a valve in `position` mode that drives no joint panicked at start-up (the bank's
/// rule had no parameter error).
#[test]
fn a_position_valve_without_a_joint_is_a_parameter_error_not_a_panic() {
    let position = cli("control", ParameterValue::String("position".into()));
    let e = Config::from_assignments(&[position])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`control` = `position`") && e.contains("it drives no joint"),
        "{e}"
    );
    assert!(e.contains("voltage, pressure, position"), "{e}");
}
