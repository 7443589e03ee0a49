//! End-to-end: synth → identify → tune --from, and every bad-input case of the issue.
use assert_cmd::Command;
use serde_json::Value;
use std::path::Path;

fn tandem() -> Command {
    Command::cargo_bin("tandem").unwrap()
}

fn synth(path: &Path, extra: &[&str]) {
    let mut args = vec![
        "synth",
        "--plant",
        "seed-left",
        "--out",
        path.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    tandem().args(&args).assert().success();
}

#[test]
fn synth_identify_tune_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("d.csv");
    synth(
        &csv,
        &[
            "--noise", "0.011", "--u0", "1.5", "--y0", "0.2", "--seed", "7",
        ],
    );
    let svg = dir.path().join("fit.svg");
    let out = tandem()
        .args([
            "identify",
            csv.to_str().unwrap(),
            "--json",
            "--svg",
            svg.to_str().unwrap(),
            "--tune",
            "sigma",
        ])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let v: Value = serde_json::from_slice(&out).unwrap();
    let (k, h, t) = (
        v["plant"]["k"].as_f64().unwrap(),
        v["plant"]["h"].as_f64().unwrap(),
        v["plant"]["T"].as_f64().unwrap(),
    );
    approx::assert_relative_eq!(k, 1.1257, max_relative = 0.02);
    approx::assert_relative_eq!(t, 0.0333, max_relative = 0.02);
    approx::assert_abs_diff_eq!(h, 0.0954, epsilon = 2e-3);
    assert!(v["fit_percent"].as_f64().unwrap() > 90.0);
    approx::assert_relative_eq!(
        v["offsets"]["u0"].as_f64().unwrap(),
        1.5,
        max_relative = 1e-12
    );
    for key in [
        "rmse",
        "std_errors",
        "ci95",
        "residuals",
        "pso",
        "refinement",
        "time_s",
    ] {
        assert!(!v[key].is_null(), "{key}");
    }
    assert_eq!(v["designs"][0]["method"], "sigma");
    assert!(std::fs::read_to_string(&svg).unwrap().contains("residuals"));
    // Same seed ⇒ same result.
    let again: Value = serde_json::from_slice(
        &tandem()
            .args(["identify", csv.to_str().unwrap(), "--json"])
            .assert()
            .success()
            .get_output()
            .stdout,
    )
    .unwrap();
    assert_eq!(again["plant"], v["plant"]);
    // tune --from reads the saved identification.
    let ident = dir.path().join("ident.json");
    std::fs::write(&ident, &out).unwrap();
    let tuned: Value = serde_json::from_slice(
        &tandem()
            .args([
                "tune",
                "--from",
                ident.to_str().unwrap(),
                "--method",
                "sigma",
                "--json",
            ])
            .assert()
            .success()
            .get_output()
            .stdout,
    )
    .unwrap();
    assert_eq!(tuned["plant"]["k"], v["plant"]["k"]);
    assert_eq!(tuned["designs"][0]["kp"], v["designs"][0]["kp"]);
}

#[test]
fn custom_columns_and_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("d.csv");
    synth(
        &csv,
        &["--signal", "prbs", "--duration", "2", "--jitter", "0.2"],
    );
    let text =
        std::fs::read_to_string(&csv)
            .unwrap()
            .replacen("time,input,output", "ts,volts,omega", 1);
    std::fs::write(&csv, text).unwrap();
    let out = tandem()
        .args([
            "identify",
            csv.to_str().unwrap(),
            "--time-col",
            "ts",
            "--input-col",
            "volts",
            "--output-col",
            "omega",
            "--bounds",
            "k=0.5:2,h=0:0.3,T=0.001:1",
            "--json",
        ])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let v: Value = serde_json::from_slice(&out).unwrap();
    assert_eq!(v["uniform_sampling"], false);
    approx::assert_abs_diff_eq!(v["plant"]["h"].as_f64().unwrap(), 0.0954, epsilon = 1e-4);
    assert_eq!(v["pso"]["bounds"]["h"][1], 0.3);
}

#[test]
fn bad_data_and_options_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str, text: &str| {
        let f = dir.path().join(name);
        std::fs::write(&f, text).unwrap();
        f.to_str().unwrap().to_string()
    };
    let good = dir.path().join("good.csv");
    synth(&good, &[]);
    let good = good.to_str().unwrap().to_string();
    let mut rows = String::from("time,input,output\n");
    for i in 0..20 {
        rows.push_str(&format!(
            "{},{},{}\n",
            i as f64 / 100.0,
            if i > 4 { 1 } else { 0 },
            i
        ));
    }
    let nan = p("nan.csv", &rows.replacen("0.07,1,7", "0.07,1,nan", 1));
    let back = p("back.csv", &rows.replacen("0.09,1,9", "0.02,1,9", 1));
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["identify".into(), "/nonexistent.csv".into()],
            "cannot read",
        ),
        (vec!["identify".into(), p("empty.csv", "")], "empty file"),
        (
            vec!["identify".into(), p("header.csv", "time,input,output\n")],
            "header only",
        ),
        (
            vec!["identify".into(), p("cols.csv", "t,u,y\n0,0,0\n")],
            "columns found: t, u, y",
        ),
        (vec!["identify".into(), nan], "line 9"),
        (vec!["identify".into(), back], "line 11"),
        (
            vec![
                "identify".into(),
                p("few.csv", "time,input,output\n0,0,0\n1,1,1\n"),
            ],
            "at least 10",
        ),
        (
            vec![
                "identify".into(),
                p("flat.csv", &rows.replace(",1,", ",0,")),
            ],
            "never changes",
        ),
        (
            vec![
                "identify".into(),
                good.clone(),
                "--bounds".into(),
                "k=2:1".into(),
            ],
            "LO must be < HI",
        ),
        (
            vec![
                "identify".into(),
                good.clone(),
                "--bounds".into(),
                "h=-1:1".into(),
            ],
            "h >= 0",
        ),
        (
            vec![
                "identify".into(),
                good.clone(),
                "--bounds".into(),
                "T=0:1".into(),
            ],
            "T > 0",
        ),
        (
            vec![
                "identify".into(),
                good.clone(),
                "--bounds".into(),
                "x=0:1".into(),
            ],
            "unknown parameter",
        ),
        (
            vec![
                "identify".into(),
                good.clone(),
                "--swarm".into(),
                "1".into(),
            ],
            "at least 2 particles",
        ),
        (
            vec![
                "synth".into(),
                "--plant".into(),
                "seed-left".into(),
                "--noise".into(),
                "-1".into(),
                "--out".into(),
                "/tmp/x.csv".into(),
            ],
            "--noise",
        ),
        (
            vec![
                "synth".into(),
                "--plant".into(),
                "seed-left".into(),
                "--signal".into(),
                "sine".into(),
                "--out".into(),
                "/tmp/x.csv".into(),
            ],
            "unknown signal",
        ),
        (
            vec![
                "tune".into(),
                "--from".into(),
                p("bad.json", "{\"plant\": {\"k\": 1}}"),
            ],
            "plant: missing field `h`",
        ),
    ];
    for (args, needle) in cases {
        let out = tandem().args(&args).assert().code(2).get_output().clone();
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    }
}

/// Run, expect exit 2 and one short line on stderr containing every needle.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let out = tandem().args(args).assert().code(2).get_output().clone();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    assert!(err.len() < 600, "{args:?}: {} bytes", err.len());
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: '{n}' not in {err}");
    }
    err
}

fn csv_rows(n: usize, out: impl Fn(usize) -> String) -> String {
    let mut s = String::from("time,input,output\n");
    for i in 0..n {
        s.push_str(&format!(
            "{},{},{}\n",
            i as f64 / 100.0,
            if i > 4 { 1 } else { 0 },
            out(i)
        ));
    }
    s
}

#[test]
fn regression_issue7_identify_dev_zero_refused() {
    refused(&["identify", "/dev/zero"], &["line 1", "65536 bytes"]);
}

#[test]
fn regression_issue7_identify_dev_urandom_refused() {
    refused(&["identify", "/dev/urandom"], &["/dev/urandom"]);
}

#[test]
fn regression_issue7_tune_from_dev_zero_refused() {
    refused(
        &["tune", "--from", "/dev/zero", "--method", "sigma"],
        &["16777216 bytes", "--from"],
    );
}

#[test]
fn regression_issue7_swarm_too_large_refused() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("d.csv");
    synth(&csv, &[]);
    let f = csv.to_str().unwrap();
    refused(&["identify", f, "--swarm", "1000000"], &["--swarm", "4096"]);
    refused(
        &["identify", f, "--iterations", "100000000"],
        &["--iterations", "100000"],
    );
    refused(
        &["identify", f, "--swarm", "4096", "--iterations", "100000"],
        &["--swarm/--iterations", "2e10"],
    );
}

#[test]
fn regression_issue7_duplicate_header_refused() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("dup.csv");
    let text = csv_rows(20, |i| format!("{i},{i}")).replacen(
        "time,input,output",
        "time,input,output,output",
        1,
    );
    std::fs::write(&f, text).unwrap();
    refused(
        &["identify", f.to_str().unwrap()],
        &["'output' twice", "columns 3 and 4"],
    );
}

#[test]
fn regression_issue7_repeated_bounds_refused() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("d.csv");
    synth(&csv, &[]);
    refused(
        &[
            "identify",
            csv.to_str().unwrap(),
            "--bounds",
            "k=0.5:2,h=0:1,k=1:3",
        ],
        &["--bounds", "'k' is bounded twice"],
    );
}

#[test]
fn regression_issue7_synth_prbs_period_zero_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.csv");
    refused(
        &[
            "synth",
            "--plant",
            "seed-left",
            "--signal",
            "prbs",
            "--prbs-period",
            "0",
            "--out",
            out.to_str().unwrap(),
        ],
        &["--prbs-period 0", "sample period"],
    );
    assert!(!out.exists());
}

#[test]
fn regression_issue7_long_line_error_is_short() {
    // A 2 MB one-line CSV (the issue's was 200 MB; the message does not grow with the line).
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("long.csv");
    std::fs::write(&f, "\"".to_string() + &"x,".repeat(1_000_000)).unwrap();
    refused(&["identify", f.to_str().unwrap()], &["65536 bytes"]);
    // A long header (within the record cap) is quoted truncated.
    let g = dir.path().join("header.csv");
    std::fs::write(&g, format!("{}\n1\n", "y".repeat(50_000))).unwrap();
    refused(
        &["identify", g.to_str().unwrap()],
        &["no column 'time'", "(50000 bytes in all)"],
    );
}

#[test]
fn regression_issue8_same_column_twice_refused() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("d.csv");
    synth(&csv, &[]);
    refused(
        &[
            "identify",
            csv.to_str().unwrap(),
            "--input-col",
            "output",
            "--output-col",
            "output",
        ],
        &["'output'", "input", "output", "must differ"],
    );
}

#[test]
fn regression_issue8_constant_output_refused() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("flat.csv");
    std::fs::write(&f, csv_rows(50, |_| "2.5".into())).unwrap();
    refused(
        &["identify", f.to_str().unwrap()],
        &["output never changes"],
    );
}

#[test]
fn regression_issue8_huge_outlier_refused() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("outlier.csv");
    std::fs::write(
        &f,
        csv_rows(50, |i| {
            if i == 30 {
                "1e308".into()
            } else {
                i.to_string()
            }
        }),
    )
    .unwrap();
    refused(&["identify", f.to_str().unwrap()], &["line 32", "1e100"]);
}

#[test]
fn estimate_on_bound_warns_in_json_and_on_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("d.csv");
    synth(&csv, &["--noise", "0.01"]);
    let out = tandem()
        .args([
            "identify",
            csv.to_str().unwrap(),
            "--bounds",
            "T=0.001:0.01",
            "--json",
        ])
        .assert()
        .success()
        .get_output()
        .clone();
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let codes: Vec<&str> = v["warning_codes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert!(codes.contains(&"on_bound"), "{codes:?}");
    approx::assert_relative_eq!(v["plant"]["T"].as_f64().unwrap(), 0.01, max_relative = 1e-6);
    let stderr = String::from_utf8(out.stderr).unwrap();
    let first = v["warnings"][0].as_str().unwrap();
    assert!(stderr.contains(&format!("warning: {first}")), "{stderr}");
    assert!(first.contains("upper search bound"), "{first}");
    assert_eq!(v["pso"]["converged"], true);
}

#[test]
fn units_label_table_json_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("d.csv");
    synth(&csv, &["--noise", "0.01"]);
    let svg = dir.path().join("fit.svg");
    let units = [
        "--time-unit",
        "min",
        "--input-unit",
        "%",
        "--output-unit",
        "degC",
    ];
    let mut args = vec![
        "identify",
        csv.to_str().unwrap(),
        "--svg",
        svg.to_str().unwrap(),
    ];
    args.extend(units);
    let out = tandem().args(&args).assert().success().get_output().clone();
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("degC/%") && text.contains(" min") && text.contains("u0 = 0 %"),
        "{text}"
    );
    assert!(!text.contains("rad/s"), "{text}");
    let plot = std::fs::read_to_string(&svg).unwrap();
    for label in ["time t [min]", "output y [degC]", "input u [%]"] {
        assert!(plot.contains(label), "{label}");
    }
    args.push("--json");
    let v: Value =
        serde_json::from_slice(&tandem().args(&args).assert().success().get_output().stdout)
            .unwrap();
    assert_eq!(v["units"]["k"], "degC/%");
    assert_eq!(v["units"]["T"], "min");
    assert_eq!(v["units"]["y0"], "degC");
    refused(
        &["identify", csv.to_str().unwrap(), "--time-unit", ""],
        &["--time-unit"],
    );
}
