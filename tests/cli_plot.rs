//! `valve_sim plot`: the PNGs decode, have the requested size and show the plotted series.

mod common;

use std::path::Path;

use common::valve_sim;

/// Decodes a PNG into (width, height, RGB(A) pixels as RGB triples).
fn decode(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    assert!(
        channels >= 3,
        "colour image expected, got {:?}",
        info.color_type
    );
    let px = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width, info.height, px)
}

fn count(px: &[[u8; 3]], rgb: [u8; 3]) -> usize {
    px.iter().filter(|p| **p == rgb).count()
}

/// Runs `valve_sim plot KIND` at the given size and decodes the PNG it wrote.
fn plot(kind: &str, (width, height): (u32, u32)) -> (u32, u32, Vec<[u8; 3]>) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plot.png");
    let r = valve_sim()
        .args(["plot", kind, "--width", &width.to_string()])
        .args(["--height", &height.to_string(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    decode(&out)
}

/// Each of the four line colours (blue, orange, green, red) covers more than 100 pixels.
fn assert_four_series(px: &[[u8; 3]]) {
    for (name, rgb) in [
        ("blue", [31, 119, 180]),
        ("orange", [255, 127, 14]),
        ("green", [44, 160, 44]),
        ("red", [214, 39, 40]),
    ] {
        assert!(count(px, rgb) > 100, "{name} series missing");
    }
}

#[test]
fn step_plot_is_a_png_of_the_requested_size_with_all_series() {
    let (w, h, px) = plot("step", (900, 700));
    assert_eq!((w, h), (900, 700));
    // every panel's line colour is drawn (setpoint/position blue, command orange,
    // mass flow green, pressure red), and there is text and axes in black
    assert_four_series(&px);
    assert!(count(&px, [0, 0, 0]) > 1000, "axes and labels missing");
    assert!(
        count(&px, [255, 255, 255]) > px.len() / 2,
        "white background"
    );
}

#[test]
fn flow_plot_is_a_png_of_the_requested_size_with_the_three_models_and_the_characteristic() {
    let (w, h, px) = plot("flow", (1000, 500));
    assert_eq!((w, h), (1000, 500));
    // simple blue, series orange, iso6358 green, each in both panels
    for (name, rgb) in [
        ("simple", [31, 119, 180]),
        ("series", [255, 127, 14]),
        ("iso6358", [44, 160, 44]),
    ] {
        let (left, right): (Vec<_>, Vec<_>) = px
            .chunks(w as usize)
            .flat_map(|row| row.iter().enumerate())
            .filter(|(_, p)| **p == rgb)
            .partition(|(x, _)| *x < w as usize / 2);
        assert!(
            left.len() > 200 && right.len() > 200,
            "{name} curve missing"
        );
    }
    // the flow characteristic (red) below them, with Festo's points
    assert!(
        count(&px, [214, 39, 40]) > 200,
        "flow characteristic missing"
    );
    assert!(count(&px, [0, 0, 0]) > 1000, "axes and labels missing");
}

#[test]
fn bad_plot_arguments_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    for args in [
        &["plot", "step", "--width", "10"][..],
        &["plot", "step", "--input", "step:to=x"][..],
        &["plot", "step", "--set", "rate_hz=0"][..],
        &["plot", "flow", "--inlet-pressure", "2e5"][..],
        &["plot", "flow", "--outlet-pressure", "NaN"][..],
        &["plot", "flow", "--flow-model", "laminar"][..],
    ] {
        refused(args, &out);
    }
}

/// Runs `valve_sim ARGS --out OUT`, expects exit code 2 and no file; returns stderr.
fn refused(args: &[&str], out: &Path) -> String {
    let r = valve_sim()
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr).into_owned();
    assert_eq!(r.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(!out.exists(), "{args:?} wrote a file");
    stderr
}

/// The error is a sentence, not plotters' Debug form (`ImageError(IoError(Os { code: 2, .. }))`).
#[test]
fn plot_into_a_missing_directory_says_cannot_write_and_why_not_a_debug_dump() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("missing").join("x.png");
    for kind in ["step", "flow"] {
        let r = valve_sim()
            .args(["plot", kind, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(1), "{kind}: {stderr}");
        let expected = format!(
            "cannot write `{}`: No such file or directory",
            out.display()
        );
        assert!(stderr.contains(&expected), "{kind}: {stderr}");
        assert!(
            !stderr.contains("Os {") && !stderr.contains("Error("),
            "{kind}: {stderr}"
        );
    }
}

/// `plot cylinder`: the DSNU-25 step response (setpoint and chamber B blue, position green,
/// chamber A red, force orange) is drawn.
#[test]
fn cylinder_plot_is_a_png_with_position_pressures_and_force() {
    let (w, h, px) = plot("cylinder", (900, 700));
    assert_eq!((w, h), (900, 700));
    assert_four_series(&px);
}

/// `plot bode`: magnitude and phase curves (blue, four panels), the model's full-stroke limit
/// frequency (red) and the small-signal -3 dB (green) as vertical lines in every panel.
#[test]
fn bode_plot_is_a_png_with_the_curves_and_the_limit_frequency_marks() {
    let (w, h, px) = plot("bode", (1000, 800));
    assert_eq!((w, h), (1000, 800));
    for (name, rgb, min) in [
        ("blue curves", [31, 119, 180], 2000),
        ("red limit frequency", [214, 39, 40], 400),
        ("green small-signal -3 dB", [44, 160, 44], 400),
    ] {
        let n = count(&px, rgb);
        assert!(n > min, "{name}: {n} px");
    }
}

#[test]
fn bad_bode_arguments_exit_2_with_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    for (args, says) in [
        (&["--min-freq", "0"][..], "--min-freq 0 Hz"),
        (
            &["--min-freq", "100", "--max-freq", "10"][..],
            "0 < min < max",
        ),
        (&["--setpoint", "11"][..], "`setpoint` = 11"),
        (&["--chamber-pressure", "1"][..], "`pressure_a` = 1"),
    ] {
        let args = [&["plot", "bode"][..], args].concat();
        let stderr = refused(&args, &out);
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
}

/// `plot cylinder --set bore=...` once said ``unknown parameter `bore` ``: the cylinder's
/// parameters go through `--set` by the node's names, as `simulate --actuator cylinder`'s do.
#[test]
fn plot_cylinder_takes_the_cylinders_parameters_through_set() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("small.png");
    let r = valve_sim()
        .args([
            "plot",
            "cylinder",
            "--set",
            "bore=0.016",
            "--set",
            "stroke=0.05",
        ])
        .args(["--set", "supply_pressure=6e5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (_, _, px) = decode(&out);
    assert_four_series(&px);
    let stderr = refused(
        &["plot", "cylinder", "--set", "bore=5"],
        &out.with_extension("x"),
    );
    assert!(
        stderr.contains("`bore` = 5") && stderr.contains("allowed"),
        "{stderr}"
    );
}

/// The help once said 8 substeps where the refusal says 9: it gives the number the model needs.
#[test]
fn plot_cylinder_help_gives_the_substeps_the_cylinder_is_refused_below() {
    let dir = tempfile::tempdir().unwrap();
    let stderr = refused(
        &["plot", "cylinder", "--substeps", "2"],
        &dir.path().join("x.png"),
    );
    let needed = stderr
        .split("use substeps >= ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .unwrap_or_else(|| panic!("{stderr}"));
    let shorter = refused(
        &[
            "plot",
            "cylinder",
            "--substeps",
            &(needed.parse::<u32>().unwrap() - 1).to_string(),
        ],
        &dir.path().join("y.png"),
    );
    assert!(
        shorter.contains(&format!("use substeps >= {needed}")),
        "{shorter}"
    );
    let help = valve_sim()
        .args(["plot", "cylinder", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains(&format!("need {needed} at 1 kHz")), "{help}");
}

/// `plot muscle`: the DMSP-20's tension at the four default pressures (blue, orange, green,
/// red) over its contraction, and its volume; out-of-range options exit 2 naming them.
#[test]
fn muscle_plot_draws_the_tension_at_each_pressure_and_the_volume() {
    let (w, h, px) = plot("muscle", (900, 700));
    assert_eq!((w, h), (900, 700));
    assert_four_series(&px);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    for (args, says) in [
        (
            &["--pressure", "2e6"][..],
            "--pressure = 2000000 is out of range",
        ),
        (
            &["--muscle-length", "50"][..],
            "--muscle-length = 50 is out of range",
        ),
        (&["--muscle-preset", "dmsp_30"][..], "dmsp_30"),
    ] {
        let stderr = refused(&[&["plot", "muscle"][..], args].concat(), &out);
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
}

/// `plot csv`: a terminal's CSV (a cylinder and a muscle pair) draws every valve (lift blue,
/// flexor orange, extensor green) and both joints; a CSV that `simulate` did not write exits 2
/// naming the file and what is missing.
#[test]
fn csv_plot_draws_every_valve_of_a_terminal_and_its_joints() {
    let dir = tempfile::tempdir().unwrap();
    let (yaml, csv, png) = (
        dir.path().join("mixed.yaml"),
        dir.path().join("mixed.csv"),
        dir.path().join("mixed.png"),
    );
    std::fs::write(
        &yaml,
        "valves:\n\
         - {name: lift, input: 'step:to=8,at=0.01', params: {chambers: 2, substeps: 10}}\n\
         - {name: flexor, input: 'step:to=8,at=0.01', params: {chambers: 1}}\n\
         - {name: extensor, input: 'step:to=2,at=0.01', params: {chambers: 1}}\n\
         joints:\n\
         - {name: z, actuator: cylinder, valves: [lift]}\n\
         - {name: elbow, actuator: muscle_pair, valves: [flexor, extensor]}\n",
    )
    .unwrap();
    let r = valve_sim()
        .args(["simulate", "--no-record", "--duration", "0.2", "--terminal"])
        .arg(&yaml)
        .arg("--out")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let r = valve_sim()
        .args(["plot", "csv", "--width", "900", "--height", "900"])
        .arg(&csv)
        .arg("--out")
        .arg(&png)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (w, h, px) = decode(&png);
    assert_eq!((w, h), (900, 900));
    for (name, rgb) in [
        ("lift", [31, 119, 180]),
        ("flexor", [255, 127, 14]),
        ("extensor", [44, 160, 44]),
    ] {
        assert!(count(&px, rgb) > 300, "{name} missing");
    }
    let table = dir.path().join("table.csv");
    std::fs::write(&table, "t,voltage\n0,5\n").unwrap();
    let stderr = refused(
        &["plot", "csv", table.to_str().unwrap()],
        &png.with_extension("x"),
    );
    assert!(
        stderr.contains("table.csv` line 1: no column `time_s`"),
        "{stderr}"
    );
}

#[test]
fn position_step_plots_the_target_the_position_and_the_pressures_of_both_joints() {
    for joint in ["elbow", "cylinder"] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("plot.png");
        let r = valve_sim()
            .args([
                "plot",
                "position-step",
                "--joint",
                joint,
                "--duration",
                "0.6",
            ])
            .args(["--width", "900", "--height", "800", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            r.status.success(),
            "{joint}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        let (w, h, px) = decode(&out);
        assert_eq!((w, h), (900, 800), "{joint}");
        // target orange, position blue, pressure A red (and B / the extensor blue), the
        // valve's voltage green
        assert_four_series(&px);
    }
    // a target beyond the joint's stops is refused, naming it and the range
    let dir = tempfile::tempdir().unwrap();
    let r = valve_sim()
        .args([
            "plot",
            "position-step",
            "--joint",
            "cylinder",
            "--input",
            "step:to=0.2",
        ])
        .arg("--out")
        .arg(dir.path().join("plot.png"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("step:to=0.2") && err.contains("0 to 0.1 m"),
        "{err}"
    );
}
