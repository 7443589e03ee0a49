//! Issue 9 item 5: `simulate --monte-carlo N --uncertainty ... --seed S`.
use assert_cmd::Command;
use serde_json::Value;

fn tandem() -> Command {
    Command::cargo_bin("tandem").unwrap()
}

fn study(threads: &str, out: &std::path::Path) -> Value {
    tandem()
        .env("RAYON_NUM_THREADS", threads)
        .args(["simulate", "--out", out.to_str().unwrap()])
        .args([
            "--set",
            "simulation.duration=20",
            "--set",
            "evaluation.settling_time=10",
        ])
        .args([
            "--monte-carlo",
            "6",
            "--uncertainty",
            "k=10%,h=20%,T=20%",
            "--seed",
            "5",
        ])
        .assert()
        .success();
    serde_json::from_str(&std::fs::read_to_string(out.join("monte_carlo.json")).unwrap()).unwrap()
}

#[test]
fn monte_carlo_contract_and_thread_independence() {
    let dir = tempfile::tempdir().unwrap();
    let a = study("1", &dir.path().join("a"));
    let b = study("2", &dir.path().join("b"));
    assert_eq!(a["per_run"], b["per_run"]);
    assert_eq!(a["runs"], 6);
    assert_eq!(a["per_run"].as_array().unwrap().len(), 6);
    for key in [
        "max_position_error_m",
        "max_distance_error_m",
        "min_distance_m",
    ] {
        for p in ["p50", "p95", "max"] {
            assert!(a[key][p].is_number(), "{key}.{p}");
        }
    }
    let run0 = &a["per_run"][0];
    for key in [
        "max_position_error_m",
        "min_distance_m",
        "collision",
        "passed",
    ] {
        assert!(!run0[key].is_null(), "{key}");
    }
    assert!(a["pass_rate"].as_f64().unwrap() <= 1.0);
    let out = dir.path().join("a");
    assert!(out.join("monte_carlo.svg").is_file());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("Monte Carlo over the wheel plants"));
    // p50 <= p95 <= max.
    let m = &a["max_position_error_m"];
    assert!(m["p50"].as_f64() <= m["p95"].as_f64() && m["p95"].as_f64() <= m["max"].as_f64());
}

#[test]
fn bad_monte_carlo_input_is_one_line_and_writes_nothing() {
    for (args, want) in [
        (
            vec!["--monte-carlo", "0", "--uncertainty", "k=10%"],
            "0 runs",
        ),
        (vec!["--monte-carlo", "5"], "--uncertainty"),
        (vec!["--monte-carlo", "5", "--uncertainty", "k=-5%"], "k"),
        (
            vec!["--monte-carlo", "5", "--uncertainty", "q=5%"],
            "unknown parameter",
        ),
        (
            vec!["--monte-carlo", "5", "--uncertainty", "k=abc"],
            "percentage",
        ),
        (
            vec!["--monte-carlo", "5", "--uncertainty", "k=0%,h=0%,T=0%"],
            "empty",
        ),
        (
            vec!["--monte-carlo", "999999999", "--uncertainty", "k=5%"],
            "out of range",
        ),
        (
            vec!["--monte-carlo", "5", "--uncertainty", "cov"],
            "needs --from",
        ),
        // Regression (issue 17): 100000 runs of the default pair (about 20 min) are refused
        // up front unless --force.
        (
            vec!["--monte-carlo", "100000", "--uncertainty", "k=5%"],
            "above the budget of 2e9",
        ),
        (
            vec![
                "--monte-carlo",
                "100000",
                "--uncertainty",
                "k=5%",
                "--force",
                "--set",
                "simulation.step=0",
            ],
            "simulation.step",
        ),
        (
            vec!["--monte-carlo", "5", "--uncertainty", "ci95"],
            "needs --from",
        ),
        (
            vec![
                "--monte-carlo",
                "5",
                "--uncertainty",
                "cov",
                "--from",
                "/nonexistent/ident.json",
            ],
            "ident.json",
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        let a = tandem()
            .args(["simulate", "--out", out.to_str().unwrap()])
            .args(&args)
            .assert()
            .code(2);
        let e = String::from_utf8(a.get_output().stderr.clone()).unwrap();
        assert!(e.contains(want) && e.lines().count() == 1, "{args:?}: {e}");
        assert!(!out.exists(), "{args:?}");
    }
}

/// `--uncertainty cov --from ident.json`: the plants are drawn from the identification's own
/// covariance; the relative standard deviations in monte_carlo.json are checked against the
/// identification's std_errors / plant, read from its JSON independently.
#[test]
fn monte_carlo_draws_from_an_identification() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("right.csv");
    tandem()
        .args(["synth", "--plant", "seed-right", "--noise", "0.02", "--out"])
        .arg(&csv)
        .assert()
        .success();
    let a = tandem()
        .args(["identify", "--json"])
        .arg(&csv)
        .assert()
        .success();
    let ident: Value = serde_json::from_slice(&a.get_output().stdout).unwrap();
    let json = dir.path().join("ident.json");
    std::fs::write(&json, serde_json::to_string(&ident).unwrap()).unwrap();
    let run = |spec: &str, out: &str| -> Value {
        let out = dir.path().join(out);
        tandem()
            .args(["simulate", "--out", out.to_str().unwrap()])
            .args([
                "--set",
                "simulation.duration=20",
                "--set",
                "evaluation.settling_time=10",
            ])
            .args(["--monte-carlo", "4", "--uncertainty", spec, "--from"])
            .arg(&json)
            .assert()
            .success();
        serde_json::from_str(&std::fs::read_to_string(out.join("monte_carlo.json")).unwrap())
            .unwrap()
    };
    let g = run("cov", "cov");
    assert_eq!(g["distribution"]["kind"], "gaussian");
    for key in ["k", "h", "T"] {
        let rel =
            ident["std_errors"][key].as_f64().unwrap() / ident["plant"][key].as_f64().unwrap();
        let got = g["uncertainty"][key].as_f64().unwrap();
        assert!((got / rel - 1.0).abs() < 1e-9, "{key}: {got} vs {rel}");
    }
    assert_eq!(g["per_run"].as_array().unwrap().len(), 4);
    let b = run("ci95", "ci95");
    assert_eq!(b["distribution"]["kind"], "uniform_box");
    let h = ident["plant"]["h"].as_f64().unwrap();
    let ci = &ident["ci95"]["h"];
    let want = (h - ci[0].as_f64().unwrap()).max(ci[1].as_f64().unwrap() - h) / h;
    assert!((b["uncertainty"]["h"].as_f64().unwrap() / want - 1.0).abs() < 1e-9);
}
