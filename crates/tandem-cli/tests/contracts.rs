//! Typed, versioned results (issue 17, item 2) end to end: every JSON report carries its
//! `"schema"` tag, `--from` reads an identification through its type, `ci95` means one
//! thing, and the regressions of the campaign that these types fix.
use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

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

fn refused(args: &[&str], needles: &[&str]) -> String {
    let out = tandem().args(args).assert().failure().get_output().clone();
    let err = String::from_utf8(out.stderr).unwrap();
    for n in needles {
        assert!(err.contains(n), "{args:?}: {n:?} not in {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// A saved identification of a synthetic seed-left step record, in `dir`.
fn identification(dir: &Path) -> PathBuf {
    let csv = dir.join("d.csv");
    let c = csv.to_str().unwrap();
    tandem()
        .args([
            "synth",
            "--plant",
            "seed-left",
            "--noise",
            "0.01",
            "--out",
            c,
        ])
        .assert()
        .success();
    let out = tandem()
        .args(["identify", c, "--json"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let path = dir.join("ident.json");
    std::fs::write(&path, out).unwrap();
    path
}

#[test]
fn every_json_report_carries_its_schema() {
    let dir = tempfile::tempdir().unwrap();
    let id = identification(dir.path());
    let text = std::fs::read_to_string(&id).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["schema"], "tandem.identification/1");
    // One formatter: keys sorted, a final newline.
    assert!(
        text.ends_with("}\n") && !text.ends_with("}\n\n"),
        "{text:?}"
    );
    for (args, tag) in [
        (
            &["tune", "--plant", "seed-right", "--json"][..],
            "tandem.tune/1",
        ),
        (
            &[
                "step",
                "--plant",
                "seed-right",
                "--methods",
                "sigma",
                "--json",
            ][..],
            "tandem.step/1",
        ),
        (
            &["region", "--plant", "seed-right", "--json"][..],
            "tandem.region/1",
        ),
        (
            &[
                "roots",
                "--plant",
                "seed-right",
                "--kp",
                "0.2",
                "--ki",
                "4",
                "--json",
            ][..],
            "tandem.roots/1",
        ),
    ] {
        assert_eq!(json(args)["schema"], tag, "{args:?}");
    }
    let out = dir.path().join("run");
    let o = out.to_str().unwrap();
    let v = json(&[
        "simulate",
        "--set",
        "simulation.duration=5",
        "--set",
        "evaluation.settling_time=2",
        "--monte-carlo",
        "3",
        "--uncertainty",
        "k=5%",
        "--out",
        o,
        "--json",
    ]);
    assert_eq!(v["schema"], "tandem.run/1");
    for (file, tag) in [
        ("summary.json", "tandem.run/1"),
        ("monte_carlo.json", "tandem.monte_carlo/1"),
    ] {
        let f: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(file)).unwrap()).unwrap();
        assert_eq!(f["schema"], tag, "{file}");
    }
}

#[test]
fn regression_sigma_ms_reports_its_own_name() {
    let v = json(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "sigma",
        "--max-ms",
        "1.6",
        "--json",
    ]);
    assert_eq!(v["designs"][0]["method"], "sigma_ms");
    assert!(v["designs"][0]["sigma_ms"]["ms"].as_f64().unwrap() <= 1.6 + 1e-9);
    let v = json(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "sigma",
        "--json",
    ]);
    assert_eq!(v["designs"][0]["method"], "sigma");
}

#[test]
fn regression_from_reads_through_the_type() {
    let dir = tempfile::tempdir().unwrap();
    let id = identification(dir.path());
    let text = std::fs::read_to_string(&id).unwrap();
    // A UTF-8 byte-order mark (as some editors write) is accepted.
    let bom = dir.path().join("bom.json");
    std::fs::write(&bom, format!("\u{feff}{text}")).unwrap();
    let v = json(&[
        "tune",
        "--from",
        bom.to_str().unwrap(),
        "--method",
        "sigma",
        "--json",
    ]);
    let plant: Value = serde_json::from_str::<Value>(&text).unwrap()["plant"].clone();
    assert_eq!(v["plant"]["k"], plant["k"]);
    // A key given twice is refused, naming it (serde_json alone keeps the last).
    let dup = dir.path().join("dup.json");
    std::fs::write(&dup, text.replacen("{", "{\n  \"fit_percent\": 1.0,", 1)).unwrap();
    refused(
        &["tune", "--from", dup.to_str().unwrap(), "--json"],
        &["\"fit_percent\" is given twice"],
    );
    // Another kind of report is refused by its schema tag.
    let tune = dir.path().join("tune.json");
    let t = tandem()
        .args(["tune", "--plant", "seed-right", "--json"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    std::fs::write(&tune, t).unwrap();
    refused(
        &["tune", "--from", tune.to_str().unwrap(), "--json"],
        &[
            "not an identification",
            "\"tandem.tune/1\" is not \"tandem.identification/1\"",
        ],
    );
    // An invalid plant inside is named by its field.
    let bad = dir.path().join("bad.json");
    let mut v: Value = serde_json::from_str(&text).unwrap();
    v["plant"]["T"] = Value::from(0.0);
    std::fs::write(&bad, v.to_string()).unwrap();
    refused(&["tune", "--from", bad.to_str().unwrap(), "--json"], &["T"]);
}

#[test]
fn regression_ci95_means_one_thing_in_tune_and_simulate() {
    let dir = tempfile::tempdir().unwrap();
    let id = identification(dir.path());
    let f = id.to_str().unwrap();
    let ident: Value = serde_json::from_str(&std::fs::read_to_string(&id).unwrap()).unwrap();
    // tune: around the identified plant the box is exactly the intervals (h clipped at 0).
    let v = json(&[
        "tune",
        "--from",
        f,
        "--method",
        "sigma",
        "--uncertainty",
        "ci95",
        "--json",
    ]);
    let b = &v["designs"][0]["robust"]["box"];
    for key in ["k", "h", "T"] {
        for end in 0..2 {
            let want = ident["ci95"][key][end].as_f64().unwrap().max(0.0);
            let got = b[key][end].as_f64().unwrap();
            assert!(
                (got - want).abs() <= 1e-12 * want.abs().max(1e-3),
                "{key}[{end}]: {got} vs {want}"
            );
        }
    }
    // simulate: the same ratios around each design plant; the report names the spread.
    let out = dir.path().join("mc");
    let m = json(&[
        "simulate",
        "--set",
        "simulation.duration=5",
        "--set",
        "evaluation.settling_time=2",
        "--monte-carlo",
        "3",
        "--uncertainty",
        "ci95",
        "--from",
        f,
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(m["verdict"].is_string());
    let mc: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("monte_carlo.json")).unwrap())
            .unwrap();
    assert_eq!(mc["distribution"]["kind"], "uniform_box");
    let ratio = mc["distribution"]["k"]["ratio"].as_array().unwrap();
    let k = ident["plant"]["k"].as_f64().unwrap();
    let lo = ident["ci95"]["k"][0].as_f64().unwrap();
    assert!((ratio[0].as_f64().unwrap() - lo / k).abs() < 1e-12);
}

#[test]
fn regression_uncertainty_needs_a_unit_and_accepts_ranges() {
    refused(
        &[
            "tune",
            "--plant",
            "seed-right",
            "--uncertainty",
            "k=10",
            "--json",
        ],
        &["--uncertainty", "needs a unit", "k=10%", "LO:HI"],
    );
    let v = json(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "sigma",
        "--uncertainty",
        "k=10%,h=0.07:0.1",
        "--json",
    ]);
    let b = &v["designs"][0]["robust"]["box"];
    assert_eq!(b["h"], serde_json::json!([0.07, 0.1]));
    assert!((b["k"][1].as_f64().unwrap() - 1.0646 * 1.1).abs() < 1e-12);
}

/// The process umask, from `/proc/self/status`.
fn umask() -> u32 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = s.lines().find(|l| l.starts_with("Umask:")).unwrap();
    u32::from_str_radix(line.split_whitespace().nth(1).unwrap(), 8).unwrap()
}

#[test]
fn regression_output_files_respect_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("step.svg");
    tandem()
        .args([
            "step",
            "--plant",
            "seed-right",
            "--methods",
            "sigma",
            "--svg",
            svg.to_str().unwrap(),
        ])
        .assert()
        .success();
    let mode = std::fs::metadata(&svg).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o666 & !umask(), "{mode:o}");
    let out = dir.path().join("run");
    tandem()
        .args([
            "simulate",
            "--set",
            "simulation.duration=2",
            "--set",
            "evaluation.settling_time=1",
            "--out",
            out.to_str().unwrap(),
        ])
        .assert()
        .success();
    let mode = std::fs::metadata(out.join("summary.json"))
        .unwrap()
        .permissions()
        .mode()
        & 0o777;
    assert_eq!(mode, 0o666 & !umask(), "{mode:o}");
}

/// `tune --export` writes the one design for its target: the gains are those of
/// `tune --json`, the file is written whole with `--export-out`, and the period mismatch and
/// a list of designs are refused or warned about in one line.
#[test]
fn tune_export_writes_the_json_design_for_its_target() {
    let base = [
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "fastest",
        "--control-period",
        "0.001",
    ];
    let json = tandem().args(base).arg("--json").output().unwrap();
    assert!(json.status.success());
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    let (kp, ki) = (
        v["designs"][0]["kp"].as_f64().unwrap(),
        v["designs"][0]["ki"].as_f64().unwrap(),
    );
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("pid.yaml");
    let out = tandem()
        .args(base)
        .args([
            "--export",
            "ros2-control",
            "--joint",
            "right_wheel",
            "--export-out",
        ])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&file).unwrap();
    let line = |key: &str| -> f64 {
        text.lines()
            .find_map(|l| l.trim().strip_prefix(&format!("{key}: ")))
            .unwrap()
            .parse()
            .unwrap()
    };
    assert_eq!((line("p"), line("i")), (kp, ki));
    let h = tandem()
        .args(base)
        .args(["--export", "c-header", "--export-period", "0.002"])
        .output()
        .unwrap();
    assert!(h.status.success());
    let stderr = String::from_utf8_lossy(&h.stderr);
    assert!(
        stderr.contains("warning: the target's loop period 0.002 s"),
        "{stderr}"
    );
    assert!(String::from_utf8_lossy(&h.stdout).contains("#define TANDEM_PI_TS (2e-3)"));
    for (args, needle) in [
        (
            &["--method", "all", "--export", "rust"][..],
            "exactly one design",
        ),
        (
            &["--method", "sigma", "--export", "rust"][..],
            "needs the loop period",
        ),
        (
            &[
                "--method",
                "sigma",
                "--export",
                "yaml",
                "--control-period",
                "0.001",
            ][..],
            "unknown target 'yaml'",
        ),
    ] {
        let out = tandem()
            .args(["tune", "--plant", "seed-right"])
            .args(args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(
            e.contains(needle) && e.lines().count() == 1,
            "{args:?}: {e}"
        );
    }
}
