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

/// Run, expect exit 2 and a single stderr line; return it.
fn refused(args: &[&str]) -> String {
    let out = tandem().args(args).assert().code(2).get_output().clone();
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    assert!(!err.contains("Some(") && !err.contains("None"), "{err}");
    err
}

fn stdout(args: &[&str]) -> String {
    String::from_utf8(
        tandem()
            .args(args)
            .assert()
            .success()
            .get_output()
            .stdout
            .clone(),
    )
    .unwrap()
}

#[test]
fn fastest_design_json_contract_and_values() {
    let v = json(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "fastest,sigma",
        "--json",
    ]);
    let d = &v["designs"][0];
    assert_eq!(d["method"], "fastest");
    for key in ["kp", "ki", "ti", "spectral_abscissa"] {
        assert!(d[key].is_number(), "{key}");
    }
    let s = &d["step"];
    for key in ["overshoot_pct", "rise_time_s", "settling_time_s", "iae"] {
        assert!(s[key].is_number(), "{key}");
    }
    for key in ["gain_margin", "phase_margin_deg", "ms", "delay_margin_s"] {
        assert!(d["margins"][key].is_number(), "{key}");
    }
    assert!(s["overshoot_pct"].as_f64().unwrap() <= 1e-3);
    let ts = s["settling_time_s"].as_f64().unwrap();
    let sigma_ts = v["designs"][1]["step"]["settling_time_s"].as_f64().unwrap();
    // Issue 9: about 0.28 s against PI-sigma's 0.526 s (1 % gain tolerance costs ~4 %).
    assert!(ts < 0.3 && sigma_ts > 0.52, "{ts} {sigma_ts}");
    assert!(d["fastest"]["evaluations"].as_u64().unwrap() > 1000);
    assert_eq!(d["numerics"]["controller"], "continuous");
}

#[test]
fn robust_json_and_table() {
    let v = json(&[
        "tune",
        "--plant",
        "seed-left",
        "--method",
        "haalman",
        "--uncertainty",
        "k=10%,h=20%,T=20%",
        "--json",
    ]);
    let r = &v["designs"][0]["robust"];
    let nominal = v["designs"][0]["step"]["overshoot_pct"].as_f64().unwrap();
    // The worst case over a box containing the nominal plant is at least the nominal value.
    assert!(r["worst_overshoot_pct"].as_f64().unwrap() >= nominal);
    assert!(r["worst_settling_time_s"].is_number());
    for key in ["k", "h", "T"] {
        assert!(r["worst_plant"][key].is_number(), "{key}");
        assert!(r["box"][key].is_array(), "{key}");
    }
    let t = stdout(&[
        "tune",
        "--plant",
        "seed-left",
        "--method",
        "haalman",
        "--uncertainty",
        "k=5%",
    ]);
    assert!(
        t.contains("worst overshoot [%]") && t.contains("worst settle [s]"),
        "{t}"
    );
}

#[test]
fn bad_uncertainty_and_constraints_are_refused_in_one_line() {
    for (spec, want) in [
        ("k=-10%", "out of range"),
        ("x=10%", "unknown parameter \"x\""),
        ("", "empty box"),
        ("k=100%", "out of range"),
        ("k=abc", "needs a unit"),
        ("k=abc%", "not a percentage"),
        ("k=1%,k=2%", "given twice"),
    ] {
        let e = refused(&["tune", "--plant", "seed-right", "--uncertainty", spec]);
        assert!(
            e.contains("--uncertainty") && e.contains(want),
            "{spec}: {e}"
        );
    }
    let e = refused(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "fastest",
        "--max-overshoot",
        "-1",
    ]);
    assert!(e.contains("--max-overshoot"), "{e}");
    let e = refused(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "fastest",
        "--gain-tolerance",
        "60",
    ]);
    assert!(e.contains("--gain-tolerance"), "{e}");
    // No stable PI has Ms <= 1.01: the constraint is named by its flag.
    let e = refused(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "fastest",
        "--max-ms",
        "1.01",
    ]);
    assert!(e.contains("--max-ms"), "{e}");
}

#[test]
fn sigma_with_max_ms_and_rounding_cost() {
    let v = json(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "sigma",
        "--max-ms",
        "1.3",
        "--round-digits",
        "3",
        "--json",
    ]);
    let d = &v["designs"][0];
    assert!(d["margins"]["ms"].as_f64().unwrap() <= 1.3 + 1e-6);
    let star = 13.681178;
    let decay = d["decay_rate"].as_f64().unwrap();
    assert!(decay < star && decay > 0.3 * star, "{decay}");
    assert!(d["rounding"]["decay_cost_pct"].is_number());
    assert_eq!(d["rounding"]["digits"], 3);
}

#[test]
fn converged_haalman_overshoot_is_scale_free() {
    // Haalman's loop depends on the plant only through time scaling (Kp k = 2T/(3h),
    // Ti = T), so its overshoot is the same on every plant: 17.526 % (issue 9).
    for plant in [
        &["--plant", "seed-right"][..],
        &["--k", "2", "--h", "0.01", "--T", "1"][..],
    ] {
        let mut args = vec!["tune", "--method", "haalman", "--json"];
        args.extend_from_slice(plant);
        let v = json(&args);
        let os = v["designs"][0]["step"]["overshoot_pct"].as_f64().unwrap();
        approx::assert_relative_eq!(os, 17.526, epsilon = 0.01);
    }
}

#[test]
fn digital_control_period_is_analysed() {
    let v = json(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "haalman",
        "--control-period",
        "0.001",
        "--json",
    ]);
    let d = &v["designs"][0];
    assert_eq!(d["numerics"]["controller"], "digital");
    let os = d["step"]["overshoot_pct"].as_f64().unwrap();
    // A 1 ms digital PI adds phase lag: more overshoot than the continuous 17.53 %.
    assert!(os > 17.6 && os < 20.0, "{os}");
}

#[test]
fn regression_issue7_dt_not_below_duration() {
    let e = refused(&[
        "tune",
        "--plant",
        "seed-right",
        "--duration",
        "1",
        "--dt",
        "1",
    ]);
    assert!(
        e.contains("--dt") && e.contains("shorter than --duration"),
        "{e}"
    );
}

#[test]
fn regression_issue7_long_duration_is_bounded() {
    let e = refused(&[
        "tune",
        "--plant",
        "seed-right",
        "--duration",
        "50000",
        "--dt",
        "0.001",
    ]);
    assert!(e.contains("--duration") && e.contains("at most"), "{e}");
    let e = refused(&[
        "step",
        "--plant",
        "seed-right",
        "--duration",
        "1000",
        "--dt",
        "1e-5",
        "--csv",
        "x.csv",
    ]);
    assert!(e.contains("recorded samples") && e.contains("bound"), "{e}");
}

#[test]
fn regression_issue7_huge_duration_blames_duration() {
    let e = refused(&["tune", "--plant", "seed-right", "--duration", "1e9"]);
    assert!(e.contains("--duration") && !e.contains("--dt"), "{e}");
}

#[test]
fn regression_issue7_region_points_capped() {
    let e = refused(&["region", "--plant", "seed-right", "--points", "100000000"]);
    assert!(e.contains("--points") && e.contains("100000"), "{e}");
}

#[test]
fn regression_issue7_roots_huge_gains_unverifiable() {
    let out = stdout(&[
        "roots",
        "--plant",
        "seed-right",
        "--kp",
        "1e300",
        "--ki",
        "1e300",
    ]);
    assert!(out.contains("UNVERIFIABLE"), "{out}");
    assert!(
        !out.contains("no root right of") && !out.contains("stable,"),
        "{out}"
    );
    assert!(!out.contains("Some(") && !out.contains("None"), "{out}");
    assert!(out.lines().all(|l| l.len() < 200), "{out}");
    let v = json(&[
        "roots",
        "--plant",
        "seed-right",
        "--kp",
        "1e300",
        "--ki",
        "1e300",
        "--json",
    ]);
    assert_eq!(v["stable"], false);
    assert_eq!(v["stability"]["kind"], "unverifiable");
}

#[test]
fn regression_issue7_roots_marginal_agrees_with_tune() {
    let plant = [
        "--k", "0.25", "--h", "0.3", "--T", "0.1", "--kp", "0.5", "--ki", "0",
    ];
    let mut args = vec!["roots"];
    args.extend_from_slice(&plant);
    let out = stdout(&args);
    assert!(
        out.contains("MARGINAL") && !out.contains("stable, decay"),
        "{out}"
    );
    let mut args = vec!["tune", "--method", "manual"];
    args.extend_from_slice(&plant);
    let out = stdout(&args);
    assert!(out.contains("OUTSIDE") && out.contains("MARGINAL"), "{out}");
    let mut args = vec!["tune", "--method", "manual", "--json"];
    args.extend_from_slice(&plant);
    let v = json(&args);
    assert_eq!(v["designs"][0]["stable"], false);
    assert!(v["designs"][0]["step"].is_null());
}

#[test]
fn regression_issue7_error_said_once() {
    // A reason shared by every method is said once, not once per method (the library's
    // `no_method_reasons` has its own unit test).
    let e = refused(&[
        "tune",
        "--plant",
        "seed-right",
        "--duration",
        "1e9",
        "--method",
        "all",
    ]);
    assert_eq!(e.matches("--duration").count(), 1, "{e}");
}

#[test]
fn regression_issue7_step_svg_not_written_before_failure() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("s.svg");
    let csv = dir.path().join("c.csv");
    // An unstable loop: the CSV cannot be written, so nothing may be.
    refused(&[
        "step",
        "--plant",
        "seed-right",
        "--methods",
        "manual",
        "--kp",
        "5",
        "--ki",
        "50",
        "--svg",
        svg.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(!svg.exists() && !csv.exists());
    // A directory in the way: refused, and no temporary file left behind.
    let blocked = dir.path().join("blocked.svg");
    std::fs::create_dir(&blocked).unwrap();
    refused(&[
        "step",
        "--plant",
        "seed-right",
        "--methods",
        "sigma",
        "--svg",
        blocked.to_str().unwrap(),
    ]);
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "{left:?}");
}

#[test]
fn regression_issue7_from_device_is_bounded() {
    // A device or FIFO as --from: read with a size cap, refused in one line.
    if std::path::Path::new("/dev/zero").exists() {
        let e = refused(&["tune", "--from", "/dev/zero"]);
        assert!(e.contains("--from") && e.contains("MiB"), "{e}");
    }
}

#[test]
fn regression_issue7_region_error_has_no_debug_text() {
    let e = refused(&[
        "region",
        "--plant",
        "seed-right",
        "--sigma",
        "100",
        "--svg",
        "/tmp/never.svg",
    ]);
    assert!(e.contains("[100] 1/s") && !e.contains("100.0]"), "{e}");
}
