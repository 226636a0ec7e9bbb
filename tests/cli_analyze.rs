//! `valve_sim analyze` as a user runs it: JSON keys and values, text output, bad input.

use std::process::Command;

fn analyze(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_valve_sim"))
        .arg("analyze")
        .args(args)
        .output()
        .expect("run valve_sim")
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
