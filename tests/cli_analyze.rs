//! `valve_sim analyze` as a user runs it: JSON keys and values, text output, bad input.

mod common;

use std::process::Output;

fn analyze(args: &[&str]) -> Output {
    common::run(&[&["analyze"][..], args].concat())
}

#[test]
fn json_has_table1_datasheet_figures_and_the_characteristic() {
    let out = analyze(&["--preset", "paper", "--format", "json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["preset"], "paper");
    assert_eq!(v["flow_model"], "series");
    let t = &v["table1"];
    assert_eq!(
        format!("{:.5e}", t["t_m_s"].as_f64().unwrap()),
        "1.59155e-3"
    );
    assert_eq!(format!("{:.4}", t["xi"].as_f64().unwrap()), "0.5000");
    assert_eq!(
        format!("{:.5e}", t["t_m_gd_s"].as_f64().unwrap()),
        "1.59028e-3"
    );
    assert_eq!(format!("{:.4}", t["xi_gd"].as_f64().unwrap()), "0.5013");
    for key in [
        "nominal_flow_l_min",
        "limit_frequency_hz",
        "leakage_l_min",
        "hysteresis_percent",
    ] {
        assert!(v[key].as_f64().unwrap().is_finite(), "{key}");
    }
    let ch = v["flow_characteristic"].as_array().unwrap();
    assert_eq!(ch.len(), 101);
    for (i, p) in ch.iter().enumerate() {
        assert!((p["voltage"].as_f64().unwrap() - i as f64 * 0.1).abs() < 1e-9);
    }
    let q = |i: usize| ch[i]["flow_l_min"].as_f64().unwrap();
    assert!(q(100) > 0.0 && q(0) < 0.0 && q(50) == 0.0);
    assert!((q(100) + q(0)).abs() < 1e-6 * q(100));
}

#[test]
fn set_and_flow_model_change_the_result() {
    let nominal = |args: &[&str]| {
        let out = analyze(args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        (
            v["flow_model"].as_str().unwrap().to_string(),
            v["nominal_flow_l_min"].as_f64().unwrap(),
        )
    };
    let (m, base) = nominal(&["--format", "json", "--flow-model", "simple"]);
    assert_eq!(m, "simple");
    let (_, wider) = nominal(&[
        "--format",
        "json",
        "--flow-model",
        "simple",
        "--set",
        "mu=0.7",
    ]);
    let p = valve_sim::model::ValveParams::preset("mpye_5_1_8_hf").unwrap();
    assert!((wider / base - 0.7 / p.mu).abs() < 1e-9, "{base} {wider}");
}

#[test]
fn text_output_names_the_figures() {
    let out = analyze(&["--preset", "mpye_5_m5"]);
    assert!(out.status.success());
    let s = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "Table 1",
        "nominal flow",
        "limit frequency",
        "leakage",
        "hysteresis",
        "iso6358",
    ] {
        assert!(s.contains(needle), "{needle} missing in\n{s}");
    }
}

#[test]
fn bad_input_exits_2_with_a_message_naming_it() {
    for (args, needle) in [
        (vec!["--preset", "nope"], "nope"),
        (vec!["--set", "x_max=-1"], "x_max"),
        (vec!["--set", "mu"], "NAME=VALUE"),
        (vec!["--flow-model", "magic"], "magic"),
        (
            vec![
                "--set",
                "substeps=1",
                "--set",
                "volume_a=1e-8",
                "--set",
                "dead_volume_a=0",
            ],
            "stably",
        ),
    ] {
        let out = analyze(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// `analyze` reports the small-signal view: poles, the spool mode and its time constants; for
/// the `paper` preset Table 1's T_m and xi from the poles agree with the `table1` object
/// within 1e-7; the MPYE default preset's solenoid time constant is its T_em (0.2 ms).
#[test]
fn json_reports_the_poles_and_table1_from_them() {
    let json = |args: &[&str]| -> serde_json::Value {
        let out = analyze(args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let v = json(&["--preset", "paper", "--format", "json"]);
    let s = &v["small_signal"];
    assert_eq!(s["operating_point"]["setpoint_v"], 7.5);
    assert!(s["solenoid_time_constant_s"].is_null(), "paper: no lag");
    assert!(s["chamber_time_constants_s"][1].is_null(), "one chamber");
    let f_n = s["spool"]["natural_frequency_hz"].as_f64().unwrap();
    assert!((f_n - 100.06).abs() < 0.01, "{f_n}");
    assert!(!s["poles"].as_array().unwrap().is_empty());
    for key in ["t_m_s", "xi", "t_m_gd_s", "xi_gd"] {
        let (lin, table) = (
            s["table1_from_poles"][key].as_f64().unwrap(),
            v["table1"][key].as_f64().unwrap(),
        );
        assert!(
            (lin - table).abs() < 1e-7 * table,
            "{key}: {lin} vs {table}"
        );
    }
    let v = json(&["--format", "json", "--setpoint", "6.5"]);
    let s = &v["small_signal"];
    assert_eq!(s["operating_point"]["setpoint_v"], 6.5);
    assert!(
        s["table1_from_poles"].is_null(),
        "only for the paper preset"
    );
    let t = s["solenoid_time_constant_s"].as_f64().unwrap();
    assert!((t - 2.0e-4).abs() < 1e-10, "{t}");
    assert!(s["position_minus_3db_hz"].as_f64().unwrap() > 50.0);
}

#[test]
fn text_reports_the_spool_mode_and_refuses_a_bad_operating_point() {
    let out = analyze(&["--preset", "paper"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("spool mode        f_n 100.057 Hz   zeta 0.2508"),
        "{text}"
    );
    assert!(
        text.contains("T_m,gd, s  1.590281e-3   Table 1 1.590281e-3"),
        "{text}"
    );
    let out = analyze(&["--setpoint", "11"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("`setpoint` = 11") && err.contains("[0, 10] V"),
        "{err}"
    );
}
