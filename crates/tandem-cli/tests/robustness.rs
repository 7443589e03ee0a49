//! Issue 7 regressions at the edges of the CLI: closed pipes, one-line usage errors, capped
//! reads, atomic and exclusive output directories, and nothing written before validation.
use std::path::Path;
use std::process::{Command as Std, Stdio};
use std::time::{Duration, Instant};

use assert_cmd::cargo::CommandCargoExt;
use assert_cmd::Command;
use serde_json::Value;

fn tandem() -> Command {
    Command::cargo_bin("tandem").unwrap()
}

fn std_tandem() -> Std {
    Std::cargo_bin("tandem").unwrap()
}

fn stderr_of(a: &assert_cmd::assert::Assert) -> String {
    String::from_utf8(a.get_output().stderr.clone()).unwrap()
}

/// The entries of `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Last `t` of a `timeseries.csv`, and its row count.
fn csv_end(path: &Path) -> (f64, usize) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    (rows.last().unwrap()[0].parse().unwrap(), rows.len())
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn regression_issue7_closed_stdout_exits_0_quietly() {
    let mut child = std_tandem()
        .args(["region", "--plant", "seed-right", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn regression_issue7_usage_errors_are_one_line() {
    for args in [
        vec!["tune", "--foo"],
        vec!["tune", "--kp"],
        vec!["bogus"],
        vec!["simulate", "--set"],
    ] {
        let a = tandem().args(&args).assert().code(2);
        let e = stderr_of(&a);
        assert_eq!(e.lines().count(), 1, "{args:?}: {e}");
        assert!(e.starts_with("error: ") && e.contains("--help"), "{e}");
    }
    // Help is still whole, on stdout, with exit 0.
    let a = tandem().args(["simulate", "--help"]).assert().success();
    assert!(String::from_utf8_lossy(&a.get_output().stdout).contains("--set"));
}

#[test]
fn regression_issue7_simulate_dev_zero_is_refused_with_the_bound() {
    let a = tandem().args(["simulate", "/dev/zero"]).assert().code(2);
    let e = stderr_of(&a);
    assert!(e.contains("4194304 bytes") && e.lines().count() == 1, "{e}");
}

#[test]
fn regression_issue7_nothing_is_written_before_validation() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    for set in [
        "simulation.step=0",
        "formation.gains=[1,1,1,1,9]",
        "simulation.duration=20\n[extra]\nx=1",
        "output.sample_period=300",
    ] {
        let a = tandem()
            .args(["simulate", "--out", out.to_str().unwrap(), "--set", set])
            .assert()
            .code(2);
        assert_eq!(stderr_of(&a).lines().count(), 1, "{set}");
        assert!(
            entries(dir.path()).is_empty(),
            "{set}: {:?}",
            entries(dir.path())
        );
    }
}

#[test]
fn regression_issue7_foreign_directory_is_not_replaced() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("precious.txt"), "keep").unwrap();
    let a = tandem()
        .args(["simulate", "--out", dir.path().to_str().unwrap()])
        .assert()
        .code(2);
    assert!(stderr_of(&a).contains("did not write"), "{}", stderr_of(&a));
    assert_eq!(entries(dir.path()), ["precious.txt"]);
}

#[test]
fn regression_issue7_directory_named_report_html_is_replaced_whole() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let run = |d: &str| {
        tandem()
            .args(["simulate", "--out", out.to_str().unwrap()])
            .args(["--set", &format!("simulation.duration={d}")])
            .args(["--set", "evaluation.settling_time=1"])
            .assert()
            .success();
    };
    run("5");
    std::fs::remove_file(out.join("report.html")).unwrap();
    std::fs::create_dir(out.join("report.html")).unwrap();
    run("6");
    assert!(out.join("report.html").is_file());
    assert_eq!(summary(&out)["duration_s"], 6.0);
    assert_eq!(csv_end(&out.join("timeseries.csv")), (6.0, 601));
}

#[test]
fn regression_issue7_concurrent_runs_do_not_mix() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let spawn = |d: &str| {
        std_tandem()
            .args(["simulate", "--out", out.to_str().unwrap()])
            .args(["--set", &format!("simulation.duration={d}")])
            .args(["--set", "evaluation.settling_time=1"])
            .stdout(Stdio::null())
            .spawn()
            .unwrap()
    };
    let mut a = spawn("20");
    let mut b = spawn("21");
    assert!(a.wait().unwrap().success() && b.wait().unwrap().success());
    let d = summary(&out)["duration_s"].as_f64().unwrap();
    assert!(d == 20.0 || d == 21.0, "{d}");
    // The CSV is the same run's as the summary, complete.
    assert_eq!(
        csv_end(&out.join("timeseries.csv")),
        (d, (d * 100.0) as usize + 1)
    );
    assert_eq!(entries(dir.path()), ["run"]);
}

#[test]
fn regression_issue7_interrupted_run_leaves_the_previous_run_whole() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    tandem()
        .args(["simulate", "--out", out.to_str().unwrap()])
        .args(["--set", "simulation.duration=5"])
        .args(["--set", "evaluation.settling_time=1"])
        .assert()
        .success();
    let before = std::fs::read(out.join("timeseries.csv")).unwrap();
    // A long run writing a large CSV, interrupted while it writes.
    let mut child = std_tandem()
        .args(["simulate", "--out", out.to_str().unwrap()])
        .args(["--set", "simulation.duration=20000"])
        .args(["--set", "output.sample_period=0.004"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let staging = dir.path().join(format!(".run.staging-{}", child.id()));
    let start = Instant::now();
    while !staging.join("timeseries.csv").exists() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        staging.join("timeseries.csv").exists(),
        "the long run never started writing"
    );
    std::thread::sleep(Duration::from_millis(200));
    let status = Std::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let code = child.wait().unwrap();
    // Ctrl-C cancels the run (issue 17): exit 2, its staging directory removed at once.
    assert_eq!(code.code(), Some(2), "not ended by the interrupt: {code:?}");
    assert_eq!(entries(dir.path()), ["run"]);
    assert_eq!(std::fs::read(out.join("timeseries.csv")).unwrap(), before);
    assert_eq!(summary(&out)["duration_s"], 5.0);
    // The next run clears a staging directory left by a run that was killed outright.
    let stale = dir.path().join(".run.staging-4000000");
    std::fs::create_dir(&stale).unwrap();
    std::fs::write(stale.join("timeseries.csv"), "partial").unwrap();
    tandem()
        .args(["simulate", "--out", out.to_str().unwrap()])
        .args(["--set", "simulation.duration=5"])
        .args(["--set", "evaluation.settling_time=1"])
        .assert()
        .success();
    assert_eq!(entries(dir.path()), ["run"]);
}
