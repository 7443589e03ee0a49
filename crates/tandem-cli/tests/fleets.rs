//! Issue 10 end to end: the fleet scenarios in `scenarios/`, their output contract, and the
//! bad fleet scenarios refused with the key named and nothing written.
use std::path::{Path, PathBuf};

use assert_cmd::Command;
use serde_json::Value;

fn tandem() -> Command {
    Command::cargo_bin("tandem").unwrap()
}

fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name)
}

fn run(name: &str, out: &Path, sets: &[&str]) -> Value {
    let mut cmd = tandem();
    cmd.arg("simulate")
        .arg(scenario(name))
        .args(["--out", out.to_str().unwrap()]);
    for s in sets {
        cmd.args(["--set", s]);
    }
    cmd.assert().success();
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn header(out: &Path) -> (Vec<String>, usize) {
    let mut r = csv::Reader::from_path(out.join("timeseries.csv")).unwrap();
    let h = r.headers().unwrap().iter().map(String::from).collect();
    (h, r.records().count())
}

#[test]
fn wedge_of_five_on_the_lemniscate() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let s = run("wedge5.toml", &out, &[]);
    assert_eq!(s["verdict"], "pass");
    assert_eq!(s["formation"], "shape");
    let robots = s["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 5);
    for r in robots {
        assert!(r["rms"].is_number());
        assert!(r["max_abs_after_settling"].as_f64().unwrap() < 0.02, "{r}");
    }
    for key in [
        "min_distance_m",
        "closest_pair",
        "collision",
        "safety_active_fraction",
        "checks",
    ] {
        assert!(!s[key].is_null(), "{key}");
    }
    assert_eq!(s["collision"], false);
    let (h, rows) = header(&out);
    assert_eq!(&h[..5], ["t", "xc", "yc", "xc_d", "yc_d"]);
    for i in 1..=5 {
        for c in ["x", "y", "phi", "v", "w", "saturated"] {
            assert!(h.contains(&format!("{c}_{i}")), "{c}_{i}");
        }
        assert!(h.contains(&format!("x_{i}_d")) && h.contains(&format!("y_{i}_d")));
    }
    assert_eq!(rows, 30_001);
}

#[test]
fn two_differential_and_one_car_on_the_sine() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let s = run("mixed3.toml", &out, &[]);
    assert_eq!(s["verdict"], "pass");
    assert_eq!(s["robots"][0]["kind"], "ackermann");
    assert_eq!(s["robots"][1]["kind"], "differential");
    let (h, _) = header(&out);
    for c in [
        "wd_ref_1",
        "delta_ref_1",
        "delta_1",
        "ud_1",
        "us_1",
        "wr_2",
        "ul_3",
    ] {
        assert!(h.contains(&c.to_string()), "{c}");
    }
    // The car's drive and steering PIs are designed and reported.
    let wheels: Vec<&str> = s["wheel_designs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["wheel"].as_str().unwrap())
        .collect();
    assert_eq!(&wheels[..2], ["drive", "steering"]);
}

#[test]
fn corner_swap_collides_without_the_filter_and_not_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let off = run(
        "corners4.toml",
        &dir.path().join("off"),
        &["safety.enabled=false"],
    );
    assert_eq!(off["collision"], true);
    assert_eq!(off["verdict"], "fail");
    let on = run("corners4.toml", &dir.path().join("on"), &[]);
    assert_eq!(on["collision"], false);
    assert_eq!(on["verdict"], "pass");
    assert!(on["safety_active_fraction"].as_f64().unwrap() > 0.0);
    assert!(on["min_clearance_m"].as_f64().unwrap() > 0.0);
    for r in on["robots"].as_array().unwrap() {
        assert!(r["max_abs_after_settling"].as_f64().unwrap() < 0.02, "{r}");
    }
}

#[test]
fn bad_fleet_scenarios_name_the_key_and_write_nothing() {
    let text = std::fs::read_to_string(scenario("wedge5.toml")).unwrap();
    let mixed = std::fs::read_to_string(scenario("mixed3.toml")).unwrap();
    let corners = std::fs::read_to_string(scenario("corners4.toml")).unwrap();
    let pair = String::from_utf8(
        tandem()
            .arg("scenario")
            .assert()
            .success()
            .get_output()
            .stdout
            .clone(),
    )
    .unwrap();
    let cases = [
        (
            text.replacen("offset = [-0.6, 0.6]", "offset = [0.0, 0.0]", 1),
            "robots[1] (l1).offset",
        ),
        (
            pair.replacen("radius = 0.13", "radius = 0.13\noffset = [1.0, 0.0]", 1),
            "offset",
        ),
        (
            mixed.replace("wheelbase = 0.3", "wheelbase = 0.0"),
            "wheelbase",
        ),
        (
            mixed.replace("max_steering_angle = 0.6", "max_steering_angle = 0.0"),
            "max_steering_angle",
        ),
        (
            corners.replace("margin = 0.05", "margin = -0.1"),
            "safety.margin",
        ),
        (
            corners.replacen("pose = [1.0, -1.0", "pose = [-0.9, -1.0", 1),
            "infeasible start",
        ),
        (text.replace("kind = \"shape\"", "kind = \"ring\""), "ring"),
    ];
    for (scn, want) in cases {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("bad.toml");
        std::fs::write(&file, &scn).unwrap();
        let out = dir.path().join("out");
        let a = tandem()
            .args([
                "simulate",
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .assert()
            .code(2);
        let e = String::from_utf8(a.get_output().stderr.clone()).unwrap();
        assert!(e.contains(want) && e.lines().count() == 1, "{want}: {e}");
        assert!(!out.exists());
    }
}
