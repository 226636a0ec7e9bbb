//! Table 1 and every preset's catalogue figures, computed by the analysis code itself.

use valve_sim::model::analysis::{self, PAPER_INLET, PAPER_OUTLET};
use valve_sim::model::gas::{CRITICAL_FLOW_CONSTANT, R_AIR};
use valve_sim::model::orifice::Orifice;
use valve_sim::model::spool::{jet_velocity, Spool};
use valve_sim::model::{
    catalogue, param_specs, FlowModel, ParamKind, ParamValue, ValveParams,
    FESTO_FLOW_CHARACTERISTIC, PRESETS,
};

#[test]
fn paper_preset_reproduces_table_1_to_the_printed_digits() {
    let p = ValveParams::preset("paper").unwrap();
    let t = analysis::table1(&p, PAPER_INLET, PAPER_OUTLET);
    assert_eq!(format!("{:.5e}", t.t_m_s), "1.59155e-3");
    assert_eq!(format!("{:.4}", t.xi), "0.5000");
    assert_eq!(format!("{:.5e}", t.t_m_gd_s), "1.59028e-3");
    assert_eq!(format!("{:.4}", t.xi_gd), "0.5013");
    assert!((t.zeta - t.xi / 2.0).abs() < 1e-15);
}

#[test]
fn mpye_presets_meet_the_catalogue_with_every_flow_model() {
    for name in PRESETS.iter().filter(|n| **n != "paper") {
        let p = ValveParams::preset(name).unwrap();
        let c = catalogue(name).unwrap();
        for m in FlowModel::ALL {
            let q = analysis::nominal_flow_l_min(&p, m);
            assert!(
                (q / c.nominal_flow_l_min - 1.0).abs() <= 0.10,
                "{name} {m:?}: nominal flow {q} vs {}",
                c.nominal_flow_l_min
            );
            let leak = analysis::leakage_l_min(&p, m);
            assert!(
                leak > 0.0 && leak < c.max_leakage_l_min,
                "{name} {m:?}: leakage {leak}"
            );
        }
    }
}

#[test]
fn mpye_presets_meet_the_catalogue_limit_frequency_and_hysteresis() {
    for name in PRESETS.iter().filter(|n| **n != "paper") {
        let p = ValveParams::preset(name).unwrap();
        let c = catalogue(name).unwrap();
        let f = analysis::limit_frequency_hz(&p).unwrap();
        assert!(
            (f / c.limit_frequency_hz - 1.0).abs() <= 0.10,
            "{name}: limit frequency {f} vs {}",
            c.limit_frequency_hz
        );
        let h = analysis::hysteresis_percent(&p).unwrap();
        assert!(
            h > 0.3 && h <= c.max_hysteresis_percent,
            "{name}: hysteresis {h} %"
        );
    }
}

#[test]
fn without_dry_friction_there_is_no_hysteresis() {
    let mut p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    p.set_str("friction_model", "none").unwrap();
    let without = analysis::hysteresis_percent(&p).unwrap();
    let with =
        analysis::hysteresis_percent(&ValveParams::preset("mpye_5_1_8_hf").unwrap()).unwrap();
    assert!(
        without < 0.1 && without < 0.25 * with,
        "{without} vs {with}"
    );
}

#[test]
fn flow_characteristic_is_antisymmetric_with_an_overlap_zone() {
    let p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    let ch = analysis::flow_characteristic(
        &p,
        p.flow_model,
        analysis::NOMINAL_INLET,
        analysis::NOMINAL_OUTLET,
    );
    assert_eq!(ch.len(), 101);
    assert!((ch[100].voltage - 10.0).abs() < 1e-12);
    for i in 0..=50 {
        let (a, b) = (ch[50 + i].flow_l_min, ch[50 - i].flow_l_min);
        assert!((a + b).abs() <= 1e-9 * a.abs().max(1e-9), "{i}: {a} {b}");
    }
    assert_eq!(ch[50].flow_l_min, 0.0);
    // monotone, and small inside the overlap zone
    assert!(ch.windows(2).all(|w| w[1].flow_l_min >= w[0].flow_l_min));
    assert!(ch[51].flow_l_min < 0.1 * ch[55].flow_l_min);
    assert!(ch[100].flow_l_min > 0.8 * catalogue("mpye_5_1_8_hf").unwrap().nominal_flow_l_min);
}

#[test]
fn the_registry_covers_every_parameter_and_round_trips() {
    let p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    let values = p.values();
    assert_eq!(values.len(), param_specs().len());
    let mut q = p.clone();
    for (name, v) in &values {
        q.set(name, v).unwrap();
        let text = v.to_string();
        q.set_str(name, &text).unwrap();
        assert_eq!(&q.get(name).unwrap(), v, "{name}");
    }
    assert_eq!(q, p);
    for name in [
        "spool_mass",
        "spring_stiffness",
        "k_em",
        "t_em",
        "x_max",
        "overlap",
        "port_width",
        "mu",
        "channel_loss",
        "channel_area",
        "volume_a",
        "dead_volume_b",
        "chambers",
        "thermo_process",
        "friction_model",
        "supply_temperature",
    ] {
        assert!(param_specs().iter().any(|s| s.name == name), "{name}");
    }
    assert!(matches!(p.get("flow_model").unwrap(), ParamValue::Str(s) if s == "series"));
}

#[test]
fn setting_a_parameter_by_name_changes_that_field_and_no_other() {
    let p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    for spec in param_specs() {
        let old = p.get(spec.name).unwrap();
        let candidates = match (&spec.kind, &old) {
            (ParamKind::Float { min, max }, ParamValue::F64(v)) => {
                // the midpoint of the range for a default of 0 (heat_transfer), which scaling
                // cannot change
                vec![
                    ParamValue::F64(v * 1.001),
                    ParamValue::F64(v * 0.999),
                    ParamValue::F64(0.5 * (min + max)),
                ]
            }
            (ParamKind::Int { .. }, ParamValue::I64(v)) => {
                vec![ParamValue::I64(v + 1), ParamValue::I64(v - 1)]
            }
            (ParamKind::Choice(c), _) => c.iter().map(|s| ParamValue::Str(s.to_string())).collect(),
            other => panic!("{}: value of the wrong kind {other:?}", spec.name),
        };
        let mut q = p.clone();
        let new = candidates
            .into_iter()
            .filter(|v| *v != old)
            .find(|v| q.set(spec.name, v).is_ok())
            .unwrap_or_else(|| panic!("{}: no other value accepted", spec.name));
        assert_eq!(q.get(spec.name).unwrap(), new, "{}", spec.name);
        for other in param_specs().iter().filter(|o| o.name != spec.name) {
            assert_eq!(
                q.get(other.name),
                p.get(other.name),
                "{} changed {}",
                spec.name,
                other.name
            );
        }
    }
}

#[test]
fn a_value_of_the_wrong_type_is_a_wrong_type_error_not_a_false_range_error() {
    let mut p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    let before = p.clone();
    for (name, value, text) in [
        (
            "supply_pressure",
            ParamValue::I64(800_000),
            "parameter `supply_pressure`: wrong type: expected float, got integer 800000",
        ),
        (
            "substeps",
            ParamValue::F64(4.0),
            "parameter `substeps`: wrong type: expected integer, got float 4",
        ),
        (
            "flow_model",
            ParamValue::I64(1),
            "parameter `flow_model`: wrong type: expected string, got integer 1",
        ),
    ] {
        let e = p.set(name, &value).unwrap_err().to_string();
        assert_eq!(e, text);
        assert!(!e.contains("out of range"), "{e}");
    }
    assert_eq!(p, before);
    // The right type out of range is still a range error.
    let e = p.set("supply_pressure", &ParamValue::F64(1e9)).unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
}

#[test]
fn stribeck_friction_also_gives_hysteresis() {
    let mut p = ValveParams::preset("mpye_5_1_8_hf").unwrap();
    let fc = p.coulomb_friction;
    p.set_str("friction_model", "stribeck").unwrap();
    p.set_str("coulomb_friction", &(0.8 * fc).to_string())
        .unwrap();
    let h = analysis::hysteresis_percent(&p).unwrap();
    assert!(h > 0.2 && h < 0.6, "{h}");
}

#[test]
fn eq_12_uses_the_specific_gas_constant() {
    // c_gd = (n_c + cos 69 deg) C^2 R mu^2 b p: 0.218 mu^2 b p, not the paper's 5.88e-3 mu^2 b p
    // (which is 0.465 * 0.039^2 * 8.314, the universal gas constant).
    let p = ValveParams::preset("paper").unwrap();
    let c = valve_sim::model::spool::paper_c_gd(&p, 5e5);
    let coefficient = c / (p.mu * p.mu * p.port_width * 5e5);
    assert!((coefficient - 0.2180).abs() < 5e-4, "{coefficient}");
    assert!((0.465 * 0.039f64.powi(2) * 8.314 - 5.88e-3).abs() < 1e-5);
}

/// Normalised flow (% of the branch maximum) of a preset's characteristic at `voltage`.
fn normalised_flow(p: &ValveParams, voltage: f64, maximum: f64) -> f64 {
    let g = analysis::valve_mass_flow(
        p,
        p.flow_model,
        voltage,
        analysis::NOMINAL_INLET,
        analysis::NOMINAL_OUTLET,
    );
    100.0 * g / maximum
}

#[test]
fn mpye_flow_characteristic_follows_festos_curve_on_both_branches() {
    for name in PRESETS.iter().filter(|n| **n != "paper") {
        let p = ValveParams::preset(name).unwrap();
        let ch = analysis::flow_characteristic(
            &p,
            p.flow_model,
            analysis::NOMINAL_INLET,
            analysis::NOMINAL_OUTLET,
        );
        let up_max = ch.iter().map(|c| c.flow_l_min).fold(0.0, f64::max);
        let down_max = ch.iter().map(|c| -c.flow_l_min).fold(0.0, f64::max);
        let g_up = up_max / 60_000.0 * valve_sim::model::gas::RHO_NORMAL;
        let g_down = -down_max / 60_000.0 * valve_sim::model::gas::RHO_NORMAL;
        for (u, festo) in FESTO_FLOW_CHARACTERISTIC {
            let up = normalised_flow(&p, u, g_up);
            let down = normalised_flow(&p, 10.0 - u, g_down);
            for (branch, q) in [("5-10 V", up), ("0-5 V", down)] {
                assert!(
                    (q - festo).abs() <= 10.0,
                    "{name} {branch} at {u} V: {q:.1} % vs Festo {festo} %"
                );
            }
        }
        // ~100 % just before 10 V
        assert!(normalised_flow(&p, 9.8, g_up) > 95.0, "{name}");
    }
}

/// The vena-contracta flow force at a stated point, derived by hand. 1/4 preset, `simple`
/// flow model, no leakage, holes fully uncovered (A = 8 pi (2.5995 mm)^2 / 4 = 42.458 mm^2),
/// 7 -> 1 bar absolute at 293.15 K, so choked:
///
/// ```text
/// G      = C mu A p / sqrt(theta) = 0.0404149 0.6049 42.458e-6 7e5 / 17.1216 = 42.44 g/s
/// r*     = 0.52828 (the vena contracta of a choked jet), rho_vc = rho_u r*^(1/kappa)
///        = 0.63394 rho_u
/// v      = G / (rho_vc mu A) = C sqrt(theta) R / r*^(1/kappa) = 313.33 m/s (any mu, A)
/// F      = (n_c + cos 69 deg) G v = 0.465 0.04244 313.33 = 6.18 N
/// paper: v = G R theta / (p A) gives 2.37 N, smaller by 1 / (mu r*^(1/kappa)) = 2.608
/// ```
#[test]
fn vena_contracta_flow_force_matches_the_hand_derivation() {
    let mut p = ValveParams::preset("mpye_5_1_4").unwrap();
    assert_eq!(
        p.get("flow_force_model").unwrap().to_string(),
        "vena_contracta"
    );
    p.set_str("flow_model", "simple").unwrap();
    p.set_str("leak_opening", "0").unwrap();
    let (pu, t) = (7.0e5, 293.15);
    let force = |p: &ValveParams| {
        let o = Orifice::new(p, FlowModel::Simple);
        let x = o.port.full_opening;
        let e = o.flow(x, pu, t, 1.0e5, t);
        let f = Spool::new(p).edge_force(x, x, &e);
        (f.stiffness * f.opening, e)
    };
    let (f_vc, e) = force(&p);
    let area = 8.0 * std::f64::consts::PI * 2.5995e-3_f64.powi(2) / 4.0;
    let g = CRITICAL_FLOW_CONSTANT * p.mu * area * pu / t.sqrt();
    assert!((e.mass_flow / g - 1.0).abs() < 1e-12);
    assert!((e.mass_flow - 0.042_44).abs() < 1e-5, "{}", e.mass_flow);
    let v = jet_velocity(&e);
    assert!((v - 313.33).abs() < 0.01, "jet velocity {v}");
    assert!((f_vc - 0.465 * g * v).abs() < 1e-9 * f_vc);
    assert!((f_vc - 6.18).abs() < 0.005, "force {f_vc} N");
    p.set_str("flow_force_model", "paper").unwrap();
    let (f_paper, _) = force(&p);
    let paper = 0.465 * g * g * R_AIR * t / (pu * area);
    assert!((f_paper / paper - 1.0).abs() < 1e-12);
    assert!((f_vc / f_paper - 1.0 / (p.mu * 0.528_28_f64.powf(1.0 / 1.4))).abs() < 1e-4);
}
