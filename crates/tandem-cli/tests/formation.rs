//! End-to-end: `tandem scenario` → `tandem simulate`, the output contract, and bad scenarios.
use assert_cmd::Command;
use serde_json::Value;
use std::path::Path;

fn tandem() -> Command {
    Command::cargo_bin("tandem").unwrap()
}

fn default_text() -> String {
    let out = tandem().arg("scenario").assert().success();
    String::from_utf8(out.get_output().stdout.clone()).unwrap()
}

/// The default scenario shortened to `duration` seconds (tests stay fast).
fn short(duration: f64) -> String {
    default_text().replace("duration = 200.0", &format!("duration = {duration:.1}"))
}

fn simulate(scn: &Path, out: &Path) -> assert_cmd::assert::Assert {
    tandem()
        .args([
            "simulate",
            scn.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .assert()
}

#[test]
fn scenario_round_trip_and_output_contract() {
    let dir = tempfile::tempdir().unwrap();
    let scn = dir.path().join("s.toml");
    tandem()
        .args(["scenario", "--out", scn.to_str().unwrap()])
        .assert()
        .success();
    let text = std::fs::read_to_string(&scn).unwrap();
    for key in [
        "[simulation]",
        "duration",
        "control_period",
        "inner_loop",
        "[output]",
        "sample_period",
        "[trajectory]",
        "kind = \"sine\"",
        "[formation]",
        "gains",
        "[[robots]]",
        "point_offset",
        "right_wheel = { k = 1.0646, h = 0.084, T = 0.056 }",
    ] {
        assert!(text.contains(key), "default scenario lacks {key}");
    }
    std::fs::write(&scn, short(20.0)).unwrap();
    let out = dir.path().join("run");
    let a = simulate(&scn, &out).success();
    let stdout = String::from_utf8(a.get_output().stdout.clone()).unwrap();
    assert!(stdout.contains("verdict: PASS"), "{stdout}");

    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut need = vec![
        "t",
        "xc",
        "yc",
        "distance",
        "bearing",
        "xc_d",
        "yc_d",
        "distance_d",
        "bearing_d",
    ];
    let per: Vec<String> = [
        "x", "y", "phi", "v", "w", "wr_ref", "wl_ref", "wr", "wl", "ur", "ul",
    ]
    .iter()
    .flat_map(|c| [format!("{c}_1"), format!("{c}_2")])
    .collect();
    need.extend(per.iter().map(String::as_str));
    for c in &need {
        assert!(header.contains(c), "timeseries.csv lacks column {c}");
    }
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 2001, "20 s at 10 ms rows");
    for r in &rows {
        for v in r.split(',') {
            let x: f64 = v.parse().unwrap();
            assert!(x.is_finite());
        }
    }

    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["min_distance_m"].as_f64().unwrap() > 0.26);
    assert_eq!(s["collision"], Value::Bool(false));
    for var in ["xc", "yc", "distance", "bearing"] {
        for k in [
            "rms",
            "max_abs",
            "rms_after_settling",
            "max_abs_after_settling",
        ] {
            assert!(
                s["errors"][var][k].as_f64().unwrap().is_finite(),
                "{var}.{k}"
            );
        }
    }
    assert!(s["saturation_fraction"].as_f64().unwrap() >= 0.0);
    assert_eq!(s["verdict"], "pass");
    assert_eq!(s["passed"], Value::Bool(true));
    for f in [
        "paths.svg",
        "errors.svg",
        "wheels.svg",
        "wheels_start.svg",
        "voltages.svg",
        "distance.svg",
        "animation.svg",
    ] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(svg.starts_with("<svg") && !svg.contains("NaN"), "{f}");
    }
    assert!(std::fs::read_to_string(out.join("animation.svg"))
        .unwrap()
        .contains("animateTransform"));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("Verdict: PASS") && html.matches("<svg").count() == 7);
    assert!(!html.contains("<script") && !html.contains("src=\"http"));

    // --json prints the same summary.
    let a = tandem()
        .args(["simulate", scn.to_str().unwrap(), "--json", "--out"])
        .arg(dir.path().join("run2"))
        .assert()
        .success();
    let j: Value = serde_json::from_slice(&a.get_output().stdout).unwrap();
    assert_eq!(j["min_distance_m"], s["min_distance_m"]);
}

#[test]
fn ideal_inner_loop_and_failing_thresholds() {
    let dir = tempfile::tempdir().unwrap();
    let scn = dir.path().join("s.toml");
    // Ideal wheels, then a threshold the run cannot meet: verdict fail (exit 0: a result).
    std::fs::write(
        &scn,
        short(10.0)
            .replace("inner_loop = \"pi\"", "inner_loop = \"ideal\"")
            .replace("max_distance_error = 0.01", "max_distance_error = 1e-12")
            .replace("settling_time = 10.0", "settling_time = 1.0"),
    )
    .unwrap();
    let out = dir.path().join("o");
    let a = simulate(&scn, &out).success();
    let stdout = String::from_utf8(a.get_output().stdout.clone()).unwrap();
    assert!(
        stdout.contains("verdict: FAIL") && stdout.contains("[FAIL] max |e_D|"),
        "{stdout}"
    );
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["verdict"], "fail");
    assert_eq!(s["inner_loop"], "ideal");
}

#[test]
fn bad_scenarios_fail_cleanly_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let base = short(20.0);
    let cases: Vec<(String, &str)> = vec![
        ("[simulation\nduration = 1".into(), "line 1"),
        (
            base.replace("seed = 1 ", "seed = 1\nfrobnicate = 2 "),
            "unknown field `frobnicate`",
        ),
        (
            base.replacen("point_offset = 0.1", "point_offset = 0.0", 1),
            "point_offset",
        ),
        (
            base.replace(
                "gains = [1.0, 1.0, 1.0, 1.0]",
                "gains = [1.0, 1.0, 0.0, 1.0]",
            ),
            "Theorem 1",
        ),
        (
            base.replace("pose = [0.05, 0.3, 0.0]", "pose = [-0.1, -0.35, 1.0]"),
            "same point",
        ),
        (
            base.replace("step = 0.001 ", "step = 0.0 "),
            "simulation.step",
        ),
        (
            base.replace("duration = 20.0", "duration = -5.0"),
            "simulation.duration",
        ),
        (
            base.replace("duration = 20.0", "duration = inf"),
            "simulation.duration",
        ),
        (
            base.replacen("wheel_radius = 0.035", "wheel_radius = -0.035", 1),
            "wheel_radius",
        ),
        (base.replacen("radius = 0.13", "radius = 0.0", 1), "radius"),
        (
            base.replace("sample_period = 0.01", "sample_period = 0.0"),
            "sample_period",
        ),
        (
            base.replace("inner_loop = \"pi\"", "inner_loop = \"fast\""),
            "inner_loop",
        ),
        (
            base.replace("kind = \"sine\"", "kind = \"spiral\""),
            "spiral",
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let scn = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&scn, text).unwrap();
        let out = dir.path().join(format!("out{i}"));
        let a = simulate(&scn, &out).code(2);
        let err = String::from_utf8(a.get_output().stderr.clone()).unwrap();
        assert!(err.contains(want), "case {i}: want '{want}' in: {err}");
        assert!(!err.contains("panicked"), "case {i}: {err}");
        assert!(!out.exists(), "case {i}: output written for a bad scenario");
    }
    // --set on the built-in scenario: a typo is refused, a valid override runs.
    let a = tandem()
        .args(["simulate", "--set", "simulation.durration=3", "--out"])
        .arg(dir.path().join("set_bad"))
        .assert()
        .code(2);
    assert!(String::from_utf8_lossy(&a.get_output().stderr).contains("durration"));
    let a = tandem()
        .args([
            "simulate",
            "--set",
            "simulation.duration=12",
            "--set",
            "simulation.inner_loop=ideal",
            "--json",
            "--out",
        ])
        .arg(dir.path().join("set_ok"))
        .assert()
        .success();
    let j: Value = serde_json::from_slice(&a.get_output().stdout).unwrap();
    assert_eq!(j["duration_s"], 12.0);
    assert_eq!(j["inner_loop"], "ideal");
    let a = tandem()
        .args(["simulate", "/nonexistent/s.toml"])
        .assert()
        .code(2);
    assert!(String::from_utf8_lossy(&a.get_output().stderr).contains("cannot read"));
}

/// The scenario exactly as issue 4 spells it (only the keys of its example) runs and passes.
#[test]
fn the_issue_example_scenario_runs() {
    let dir = tempfile::tempdir().unwrap();
    let scn = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/issue4_example.toml");
    let text = std::fs::read_to_string(&scn)
        .unwrap()
        .replace("duration = 200.0", "duration = 30.0");
    let short = dir.path().join("issue.toml");
    std::fs::write(&short, text).unwrap();
    let a = simulate(&short, &dir.path().join("o")).success();
    let out = String::from_utf8(a.get_output().stdout.clone()).unwrap();
    assert!(
        out.contains("verdict: PASS") && out.contains("no collision"),
        "{out}"
    );
}
