//! End-to-end tests of the `tandem` binary: contracts (JSON keys, CSV columns), files, errors.
use assert_cmd::Command;
use predicates::prelude::*;
use serde_json::Value;

fn tandem() -> Command {
    Command::cargo_bin("tandem").unwrap()
}

fn json(args: &[&str]) -> Value {
    let out = tandem()
        .args(args)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    serde_json::from_slice(&out).unwrap()
}

/// The closed-form PI-sigma design, computed here independently of the library.
fn sigma_closed_form(k: f64, h: f64, t: f64) -> (f64, f64, f64) {
    let s0 = (-(4.0 * t + h) + (8.0 * t * t + h * h).sqrt()) / (2.0 * h * t);
    let e = (h * s0).exp();
    let kp = -e * (h * t * s0 * s0 + (h + 2.0 * t) * s0 + 1.0) / k;
    let ki = -(e * (t * s0 * s0 + s0) + k * kp * s0) / k;
    (s0, kp, ki)
}

#[test]
fn tune_json_contract_and_values() {
    let v = json(&["tune", "--plant", "seed-right", "--json"]);
    assert_eq!(v["plant"]["k"], 1.0646);
    assert_eq!(v["plant"]["h"], 0.084);
    assert_eq!(v["plant"]["T"], 0.056);
    let designs = v["designs"].as_array().unwrap();
    let names: Vec<&str> = designs
        .iter()
        .map(|d| d["method"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["sigma", "lambda", "haalman", "simc", "amigo"]);
    for d in designs {
        for key in ["kp", "ki", "ti", "spectral_abscissa"] {
            assert!(d[key].is_number(), "{key} in {d}");
        }
        for key in ["overshoot_pct", "rise_time_s", "settling_time_s", "iae"] {
            assert!(d["step"][key].is_number(), "step.{key}");
        }
        for key in ["gain_margin", "phase_margin_deg", "ms", "delay_margin_s"] {
            assert!(d["margins"][key].is_number(), "margins.{key}");
        }
    }
    let (s0, kp, ki) = sigma_closed_form(1.0646, 0.084, 0.056);
    let sigma = &designs[0];
    assert!((sigma["kp"].as_f64().unwrap() - kp).abs() < 1e-12);
    assert!((sigma["ki"].as_f64().unwrap() - ki).abs() < 1e-10);
    assert!((sigma["spectral_abscissa"].as_f64().unwrap() - s0).abs() < 1e-8);
    // Lambda with λ = 3T, eq. (4).
    let l = &designs[1];
    assert!((l["kp"].as_f64().unwrap() - 0.056 / (1.0646 * (0.084 + 0.168))).abs() < 1e-12);
    assert!((v["checks"]["sigma_star_d_partition"].as_f64().unwrap() + s0).abs() < 1e-5 * s0.abs());
}

#[test]
fn tune_table_and_custom_plant() {
    tandem()
        .args([
            "tune",
            "--k",
            "2",
            "--h",
            "0.5",
            "--T",
            "1.5",
            "--method",
            "sigma,lambda",
        ])
        .assert()
        .success()
        .stdout(predicate::str::contains("sigma").and(predicate::str::contains("lambda")))
        .stdout(predicate::str::contains("D-partition check"));
    let v = json(&[
        "tune", "--k", "1", "--h", "0.1", "--T", "1", "--method", "lambda", "--lambda", "0.5",
        "--json",
    ]);
    assert!((v["designs"][0]["kp"].as_f64().unwrap() - 1.0 / 0.6).abs() < 1e-12);
}

#[test]
fn manual_gains_report_position_in_region() {
    let v = json(&[
        "tune",
        "--plant",
        "seed-left",
        "--method",
        "manual",
        "--kp",
        "0.1",
        "--ki",
        "2",
        "--json",
    ]);
    let d = &v["designs"][0];
    assert_eq!(d["stable"], true);
    assert_eq!(d["region"]["inside_stability_region"], true);
    assert!(d["region"]["distance_to_boundary"].as_f64().unwrap() > 0.0);
    let v = json(&[
        "tune",
        "--plant",
        "seed-left",
        "--method",
        "manual",
        "--kp",
        "3",
        "--ki",
        "40",
        "--json",
    ]);
    assert_eq!(v["designs"][0]["stable"], false);
    assert!(v["designs"][0]["step"].is_null());
}

#[test]
fn unstable_plant_skips_rules_for_stable_plants() {
    let v = json(&["tune", "--k", "1", "--h", "0.05", "--T", "-1", "--json"]);
    let names: Vec<&str> = v["designs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["method"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["sigma"]);
    assert_eq!(v["skipped"].as_array().unwrap().len(), 4);
    assert!(v["designs"][0]["spectral_abscissa"].as_f64().unwrap() < 0.0);
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let cases: &[(&[&str], &str)] = &[
        (&["tune", "--k", "1", "--h", "-0.1", "--T", "1"], "h"),
        (&["tune", "--k", "1", "--h", "0.1", "--T", "0"], "T"),
        (
            &["tune", "--k", "NaN", "--h", "0.1", "--T", "1"],
            "k must be a finite number",
        ),
        (&["tune", "--k", "0", "--h", "0.1", "--T", "1"], "non-zero"),
        (&["tune", "--plant", "nope"], "seed-right, seed-left"),
        (
            &["tune", "--plant", "seed-left", "--method", "pid"],
            "unknown method",
        ),
        (
            &[
                "tune", "--k", "1", "--h", "0", "--T", "1", "--method", "sigma",
            ],
            "dead time h > 0",
        ),
        (
            &[
                "tune", "--k", "1", "--h", "3", "--T", "-1", "--method", "sigma",
            ],
            "no PI-sigma design",
        ),
        (
            &[
                "tune", "--k", "1", "--h", "0.1", "--T", "-1", "--method", "lambda",
            ],
            "open-loop stable",
        ),
        (
            &["tune", "--plant", "seed-left", "--method", "manual"],
            "--kp",
        ),
        (
            &[
                "tune",
                "--plant",
                "seed-left",
                "--lambda",
                "-1",
                "--method",
                "lambda",
            ],
            "lambda",
        ),
        (&["tune", "--plant", "seed-left", "--dt", "0"], "--dt"),
        (&["tune"], "no plant given"),
        (
            &["region", "--plant", "seed-left", "--sigma", "1,-2"],
            ">= 0",
        ),
        (
            &["region", "--k", "1", "--h", "0", "--T", "1", "--sigma", "0"],
            "unbounded",
        ),
        (
            &["roots", "--plant", "seed-left", "--kp", "inf", "--ki", "1"],
            "kp",
        ),
        (
            &[
                "step",
                "--plant",
                "seed-left",
                "--csv-period",
                "-1",
                "--csv",
                "/dev/null",
            ],
            "csv-period",
        ),
    ];
    for (args, needle) in cases {
        let out = tandem().args(*args).assert().code(2).get_output().clone();
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?} printed a result");
    }
}

#[test]
fn roots_of_the_sigma_design_show_the_triple_root() {
    let (s0, kp, ki) = sigma_closed_form(1.1257, 0.0954, 0.0333);
    let v = json(&[
        "roots",
        "--plant",
        "seed-left",
        "--kp",
        &kp.to_string(),
        "--ki",
        &ki.to_string(),
        "--json",
    ]);
    let r0 = &v["spectrum"]["roots"][0];
    assert_eq!(r0["multiplicity"], 3);
    assert!((r0["re"].as_f64().unwrap() - s0).abs() < 1e-6);
    assert_eq!(v["spectrum"]["verification"]["kind"], "argument_principle");
    assert_eq!(v["stable"], true);
}

#[test]
fn region_and_step_write_files() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("r.svg");
    let v = json(&[
        "region",
        "--plant",
        "seed-right",
        "--json",
        "--svg",
        svg.to_str().unwrap(),
    ]);
    let levels = v["levels"].as_array().unwrap();
    assert_eq!(levels.len(), 5);
    assert!(levels
        .iter()
        .all(|l| l["region"]["polygon"].as_array().unwrap().len() > 100));
    // The sigma design lies inside every level below σ*.
    let sigma = v["designs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["method"] == "sigma")
        .unwrap();
    assert_eq!(sigma["inside_levels"].as_array().unwrap().len(), 5);
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<polyline"));

    let csv = dir.path().join("s.csv");
    let svg2 = dir.path().join("s.svg");
    tandem()
        .args([
            "step",
            "--plant",
            "seed-right",
            "--methods",
            "sigma,haalman",
            "--csv",
            csv.to_str().unwrap(),
            "--svg",
            svg2.to_str().unwrap(),
            "--duration",
            "1",
            "--dt",
            "1e-4",
        ])
        .assert()
        .success();
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,r,y_sigma,u_sigma,y_haalman,u_haalman,yd_sigma,ud_sigma,yd_haalman,ud_haalman"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 10_001);
    let last: Vec<f64> = rows
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!((last[0] - 1.0).abs() < 1e-9 && (last[2] - 1.0).abs() < 0.01);
    assert!(std::fs::read_to_string(&svg2)
        .unwrap()
        .contains("Unit reference step"));
}

#[test]
fn demo_writes_an_offline_report() {
    let dir = tempfile::tempdir().unwrap();
    tandem()
        .args(["demo", "--out", dir.path().to_str().unwrap()])
        .assert()
        .success()
        .stdout(predicate::str::contains("Fastest with no overshoot"));
    for f in [
        "report.html",
        "designs.json",
        "step_seed-right.svg",
        "region_seed-left.svg",
        "disturbance_seed-left.svg",
        "control_seed-right.svg",
        "responses_seed-right.csv",
        "formation/timeseries.csv",
        "formation/summary.json",
        "formation/paths.svg",
        "formation/errors.svg",
        "formation/animation.svg",
    ] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    // 10 control-core figures, 2 identification fits, 7 formation figures.
    assert!(html.contains("<table") && html.matches("<svg").count() == 19);
    assert!(html.contains("Formation (paper sections 2, 4, 5)") && html.contains("Verdict: PASS"));
    assert!(!html.contains("<script") && !html.contains("src=\"http"));
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("designs.json")).unwrap())
            .unwrap();
    assert_eq!(v["plants"].as_array().unwrap().len(), 2);
    assert_eq!(v["formation"]["collision"], Value::Bool(false));
    assert_eq!(v["formation_ideal_inner_loop"]["inner_loop"], "ideal");
}
