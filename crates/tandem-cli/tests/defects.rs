//! Regression tests for issue 17's smaller defects, each named after what it guards.
use assert_cmd::Command;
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

/// Stderr of a refused command: exit 2, one line, no Rust debug text.
fn refused(args: &[&str]) -> String {
    let out = tandem().args(args).assert().code(2).get_output().clone();
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    assert!(!err.contains("Some(") && !err.contains("None"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

fn fastest_gains(k: &str, extra: &[&str]) -> (f64, f64) {
    let mut args = vec![
        "tune", "--k", k, "--h", "0.084", "--T", "0.056", "--method", "fastest", "--json",
    ];
    args.extend_from_slice(extra);
    let v = json(&args);
    let d = &v["designs"][0];
    (d["kp"].as_f64().unwrap(), d["ki"].as_f64().unwrap())
}

#[test]
fn fastest_designs_a_negative_gain_plant_by_symmetry() {
    let (kp, ki) = fastest_gains("1.0646", &[]);
    let (kpn, kin) = fastest_gains("-1.0646", &[]);
    assert!(kp > 0.0 && ki > 0.0);
    assert_eq!((kpn, kin), (-kp, -ki));
}

#[test]
fn an_infeasible_settling_band_blames_the_settling_band() {
    let e = refused(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "fastest",
        "--settling-band",
        "1e-9",
    ]);
    assert!(e.contains("--settling-band"), "{e}");
    assert!(!e.contains("--max-overshoot"), "{e}");
}

#[test]
fn a_max_ms_that_never_binds_gives_the_unconstrained_design() {
    // The cheaper Ms test of the search must not change a design the limit does not bind.
    assert_eq!(
        fastest_gains("1.0646", &["--max-ms", "1e300"]),
        fastest_gains("1.0646", &[])
    );
}

/// A rosbag2 directory (tandem-bag's writer) with `std_msgs/msg/Float64` on `/cmd` (a step
/// at 0.1 s) and `/speed` (a first-order response), one sample per 10 ms for 2 s; the speed
/// sample at index `bad_at` is `bad` instead.
fn float_bag(dir: &std::path::Path, bad_at: usize, bad: f64) -> std::path::PathBuf {
    let out = dir.join("run");
    let mut w = tandem_bag::BagWriter::create(&out, "jazzy", tandem_bag::MAX_RECORD_BYTES).unwrap();
    let hash = "RIHS01_0000000000000000000000000000000000000000000000000000000000000000";
    let cmd = w
        .add_topic("/cmd", "std_msgs/msg/Float64", "float64 data\n", hash)
        .unwrap();
    let speed = w
        .add_topic("/speed", "std_msgs/msg/Float64", "float64 data\n", hash)
        .unwrap();
    let cdr = |v: f64| {
        let mut b = vec![0u8, 1, 0, 0];
        b.extend_from_slice(&v.to_le_bytes());
        b
    };
    let t0: u64 = 1_700_000_000_000_000_000;
    for i in 0..200usize {
        let t = i as f64 * 0.01;
        let u = if t >= 0.1 { 1.0 } else { 0.0 };
        let y = if t >= 0.15 {
            2.0 * (1.0 - (-(t - 0.15) / 0.1).exp())
        } else {
            0.0
        };
        let ns = t0 + i as u64 * 10_000_000;
        w.write(cmd, ns, &cdr(u)).unwrap();
        w.write(speed, ns + 1_000, &cdr(if i == bad_at { bad } else { y }))
            .unwrap();
    }
    w.finish().unwrap();
    out
}

fn identify_refused(bag: &std::path::Path, args: &[&str]) -> String {
    let mut all = vec!["identify", bag.to_str().unwrap()];
    all.extend_from_slice(args);
    refused(&all)
}

#[test]
fn a_bag_refuses_one_topic_field_in_two_roles() {
    let dir = tempfile::tempdir().unwrap();
    let bag = float_bag(dir.path(), usize::MAX, 0.0);
    // The bag reads: the same series for both roles is the only fault.
    tandem()
        .args(["identify", bag.to_str().unwrap()])
        .args(["--input", "/cmd:data", "--output", "/speed:data", "--json"])
        .assert()
        .success();
    let e = identify_refused(&bag, &["--input", "/cmd:data", "--output", "/cmd:data"]);
    assert!(
        e.contains("/cmd:data") && e.contains("both the input and the output"),
        "{e}"
    );
}

#[test]
fn csv_column_options_on_a_bag_are_refused_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let bag = float_bag(dir.path(), usize::MAX, 0.0);
    for flag in ["--time-col", "--input-col", "--output-col"] {
        let e = identify_refused(
            &bag,
            &["--input", "/cmd:data", "--output", "/speed:data", flag, "x"],
        );
        assert!(e.contains(flag) && e.contains("ROS 2 bag"), "{flag}: {e}");
    }
}

#[test]
fn a_huge_value_in_a_bag_is_reported_in_bag_terms() {
    let dir = tempfile::tempdir().unwrap();
    let bag = float_bag(dir.path(), 57, 1e308);
    let e = identify_refused(&bag, &["--input", "/cmd:data", "--output", "/speed:data"]);
    assert!(e.contains("/speed") && e.contains("message 57"), "{e}");
    assert!(e.contains("1e308"), "{e}");
    assert!(!e.contains("line") && !e.contains("column"), "{e}");
    assert!(e.len() < 300, "{e}");
    // The bag reader's cap is the identification's.
    assert_eq!(
        tandem_bag::MAX_ABS_VALUE.to_bits(),
        tandem_ident::data::MAX_ABS_VALUE.to_bits()
    );
}

#[test]
fn serve_on_a_port_in_use_states_the_cause_once() {
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port().to_string();
    let out = tandem()
        .args(["serve", "--port", &port])
        .timeout(std::time::Duration::from_secs(30))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    let line = err
        .lines()
        .find(|l| l.starts_with("error:"))
        .unwrap_or_default();
    assert!(line.contains("cannot listen on 127.0.0.1:"), "{err}");
    // The system's reason, whatever its wording, appears once.
    let reason = line.rsplit(": ").next().unwrap();
    assert!(!reason.is_empty(), "{err}");
    assert_eq!(line.matches(reason).count(), 1, "{err}");
}

#[test]
fn region_refuses_a_gain_outside_its_documented_range() {
    let e = refused(&["region", "--k", "1e200", "--h", "0.084", "--T", "0.056"]);
    assert!(e.contains("k = 1e200"), "{e}");
    assert!(e.contains("1e-100 <= |k| <= 1e100"), "{e}");
    // Inside the range the levels are not empty.
    let v = json(&[
        "region",
        "--k",
        "1e100",
        "--h",
        "0.084",
        "--T",
        "0.056",
        "--methods",
        "none",
        "--json",
    ]);
    for l in v["levels"].as_array().unwrap() {
        assert!(l["region"]["area"].as_f64().unwrap() > 0.0, "{l}");
    }
}

#[test]
fn error_lines_print_huge_and_tiny_values_in_exponent_form() {
    let plant = ["--k", "1", "--h", "0.1", "--T", "0.1"];
    for (args, want) in [
        (vec!["tune", "--settling-band", "1e300"], "1e300"),
        (vec!["tune", "--duration", "1e300"], "1e300"),
        (vec!["tune", "--dt", "-1e300"], "-1e300"),
        (
            vec!["tune", "--method", "fastest", "--max-ms", "-1e300"],
            "-1e300",
        ),
        (
            vec!["tune", "--method", "fastest", "--max-overshoot", "-1e300"],
            "-1e300",
        ),
        (vec!["tune", "--control-period", "1e-300"], "1e-300"),
        (vec!["region", "--sigma", "-1e300"], "-1e300"),
        (
            vec!["step", "--kp", "1", "--ki", "1", "--csv-period", "-1e300"],
            "-1e300",
        ),
    ] {
        let mut all = args.clone();
        all.extend_from_slice(&plant);
        let e = refused(&all);
        assert!(e.contains(want), "{all:?}: {e}");
        assert!(!e.contains("0000000000"), "{all:?}: {e}");
        assert!(e.len() < 400, "{all:?}: {e}");
    }
}

#[cfg(unix)]
#[test]
fn ctrl_c_during_simulate_removes_the_staging_directory() {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let child = std::process::Command::new(assert_cmd::cargo::cargo_bin("tandem"))
        .arg("simulate")
        .arg("--out")
        .arg(&out)
        .args(["--set", "simulation.duration=20000"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let staged = || {
        std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(Result::ok)
            .any(|e| e.file_name().to_string_lossy().contains(".staging-"))
    };
    let t0 = Instant::now();
    while !staged() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no staging directory"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let ok = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: interrupted (Ctrl-C)"), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.file_name())
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// Stderr of `tandem simulate` with the default scenario and `sets`, refused.
fn simulate_refused(sets: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut args = vec!["simulate", "--out", out.to_str().unwrap()];
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    let e = refused(&args);
    assert!(!out.exists(), "{e}");
    e
}

#[test]
fn fleet_max_position_error_must_be_a_finite_positive_length() {
    for v in ["nan", "-0.1"] {
        let e = simulate_refused(&[&format!("evaluation.max_position_error={v}")]);
        assert!(e.contains("evaluation.max_position_error"), "{v}: {e}");
    }
}

#[test]
fn safety_values_are_checked_with_the_filter_off() {
    // The default scenario has no [safety] table: a file with one, the filter off.
    let dir = tempfile::tempdir().unwrap();
    let scn = dir.path().join("off.toml");
    let text = include_str!("../../tandem-scenario/src/default.toml");
    std::fs::write(
        &scn,
        format!("{text}\n[safety]\nenabled = false\ngamma = -1.0\n"),
    )
    .unwrap();
    let out = dir.path().join("run");
    let e = refused(&[
        "simulate",
        scn.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(e.contains("safety.gamma"), "{e}");
    assert!(!out.exists());
}

#[test]
fn robot_names_are_unique_short_and_printable() {
    let long = format!("robots.1.name=\"{}\"", "x".repeat(10_000));
    for (set, want) in [
        ("robots.1.name=\"r1\"", "unique"),
        ("robots.1.name=\"\"", "robots[1].name"),
        (long.as_str(), "robots[1].name"),
        ("robots.1.name=\"a\\nb\"", "control character"),
    ] {
        let e = simulate_refused(&[set]);
        assert!(e.contains(want), "{}: {e}", &set[..set.len().min(40)]);
        assert!(e.len() < 400, "{}", e.len());
    }
}

#[test]
fn from_files_refuse_duplicate_keys_and_accept_a_bom() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("step.csv");
    tandem()
        .args([
            "synth",
            "--plant",
            "seed-right",
            "--out",
            csv.to_str().unwrap(),
        ])
        .assert()
        .success();
    let out = tandem()
        .args(["identify", csv.to_str().unwrap(), "--json"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(out).unwrap();
    let tune = |name: &str, body: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, body).unwrap();
        tandem()
            .args(["tune", "--from", p.to_str().unwrap(), "--method", "sigma"])
            .output()
            .unwrap()
    };
    let bom = tune("bom.json", &format!("\u{feff}{text}"));
    assert!(
        bom.status.success(),
        "{}",
        String::from_utf8_lossy(&bom.stderr)
    );
    let twice = text.replacen('{', "{\n  \"schema\": \"tandem.identification/1\",", 1);
    assert_ne!(twice, text);
    let dup = tune("dup.json", &twice);
    assert_eq!(dup.status.code(), Some(2));
    let e = String::from_utf8(dup.stderr).unwrap();
    assert!(e.contains("schema") && e.contains("twice"), "{e}");
}

#[test]
fn scenario_errors_print_huge_values_in_exponent_form() {
    for (set, want) in [
        ("simulation.duration=1e300", "e303"),
        ("robots.0.pose=[1e300, 0.0, 0.0]", "1e300"),
    ] {
        let e = simulate_refused(&[set]);
        assert!(e.contains(want), "{set}: {e}");
        assert!(!e.contains("0000000000"), "{set}: {e}");
    }
}

#[test]
fn monte_carlo_draws_no_progress_bar_when_stderr_is_not_a_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = tandem()
        .args(["simulate", "--out", out.to_str().unwrap()])
        .args(["--monte-carlo", "3", "--uncertainty", "k=10%"])
        .output()
        .unwrap();
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(o.status.success(), "{err}");
    assert!(
        !err.contains("monte carlo") && !err.contains("runs"),
        "{err}"
    );
    assert!(out.join("monte_carlo.json").exists());
}

#[test]
fn a_method_error_names_its_method_once() {
    let e = refused(&[
        "tune", "--k", "1", "--h", "0.1", "--T", "-0.5", "--method", "lambda",
    ]);
    assert_eq!(e.matches("method 'lambda'").count(), 1, "{e}");
    assert!(e.contains("T = -0.5"), "{e}");
}
