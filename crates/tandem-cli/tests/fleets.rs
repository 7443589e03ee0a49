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

/// The issue-16 scenes with the filter on: no collision, every robot within 0.05 m of its
/// slot by the end, no infeasible or unconverged QP period, no stall, a PASS; and with the
/// filter off the same scenes collide.
fn holds_and_collides_without_the_filter(name: &str) {
    let dir = tempfile::tempdir().unwrap();
    let on = run(name, &dir.path().join("on"), &[]);
    assert_eq!(on["collision"], false, "{name}");
    assert!(on["min_clearance_m"].as_f64().unwrap() > 0.0, "{name}");
    for r in on["robots"].as_array().unwrap() {
        assert!(r["final_error_m"].as_f64().unwrap() < 0.05, "{name}: {r}");
        assert_eq!(r["stalled"], false, "{name}: {r}");
    }
    let qp = &on["safety"]["qp"];
    assert_eq!(qp["infeasible"], 0, "{name}: {qp}");
    assert_eq!(qp["unconverged"], 0, "{name}: {qp}");
    assert!(qp["solved"].as_u64().unwrap() > 0, "{name}: {qp}");
    assert_eq!(on["law"], "slots");
    assert_eq!(on["verdict"], "pass", "{name}: {}", on["checks"]);
    let off = run(name, &dir.path().join("off"), &["safety.enabled=false"]);
    assert_eq!(off["collision"], true, "{name}");
    assert_eq!(off["verdict"], "fail", "{name}");
    assert!(off["safety"].is_null());
}

#[test]
fn head_on_line_swap_holds() {
    holds_and_collides_without_the_filter("swap_line.toml");
}

#[test]
fn six_robot_mirror_swap_holds() {
    holds_and_collides_without_the_filter("mirror_swap6.toml");
}

#[test]
fn twenty_robot_lattice_shuffle_holds() {
    holds_and_collides_without_the_filter("shuffle20.toml");
}

#[test]
fn cars_crossing_hold() {
    holds_and_collides_without_the_filter("cars_crossing.toml");
}

/// A car on a circle tighter than its steering allows: the run must FAIL, and the checks
/// say why (the tracking error stays large, the steering sits on its limit), while the
/// differential robot beside it tracks.
#[test]
fn a_car_on_a_circle_it_cannot_follow_fails_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let s = run("car_tight_circle.toml", &dir.path().join("run"), &[]);
    assert_eq!(s["verdict"], "fail");
    let failed: Vec<&str> = s["checks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["pass"] == false)
        .map(|c| c["code"].as_str().unwrap())
        .collect();
    assert_eq!(failed, ["tracking", "limits"], "{}", s["checks"]);
    let car = &s["robots"][0];
    assert_eq!(car["kind"], "ackermann");
    assert!(
        car["max_abs_after_settling"].as_f64().unwrap() > 0.2,
        "{car}"
    );
    assert!(car["limits_fraction"].as_f64().unwrap() > 0.5, "{car}");
    assert!(s["robots"][1]["max_abs_after_settling"].as_f64().unwrap() < 0.05);
    // The text names the failures.
    let text = tandem()
        .args([
            "simulate",
            scenario("car_tight_circle.toml").to_str().unwrap(),
        ])
        .args(["--out", dir.path().join("text").to_str().unwrap()])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(text).unwrap();
    assert!(
        text.contains("[FAIL] tracking") && text.contains("[FAIL] limits"),
        "{text}"
    );
}

/// Bad scenarios of the engine's new keys, refused with the key named and nothing written.
#[test]
fn bad_engine_scenarios_name_the_key_and_write_nothing() {
    let swap = std::fs::read_to_string(scenario("swap_line.toml")).unwrap();
    let cars = std::fs::read_to_string(scenario("cars_crossing.toml")).unwrap();
    let cases = [
        // Two slots closer than the two bodies' radii plus the margin.
        (
            swap.replacen("offset = [2.0, 0.0]", "offset = [-1.7, 0.0]", 1),
            "offset",
        ),
        // A tricycle without a wheelbase.
        (
            cars.replacen("kind = \"ackermann\"", "kind = \"tricycle\"", 1)
                .replacen("wheelbase = 0.3\n", "", 1),
            "`wheelbase`",
        ),
        // stall_time <= 0, a NaN margin, an unknown law, a key of another kind.
        (
            swap.replace(
                "settling_time = 30.0",
                "settling_time = 30.0\nstall_time = 0.0",
            ),
            "evaluation.stall_time",
        ),
        (
            swap.replace("margin = 0.05", "margin = nan"),
            "safety.margin",
        ),
        (swap.replace("law = \"slots\"", "law = \"swarm\""), "swarm"),
        (
            cars.replacen("wheelbase = 0.3", "wheelbase = 0.3\nhalf_track = 0.1", 1),
            "kind = \"ackermann\"",
        ),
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

/// The old filter's failures, as regressions: with 120 V motors (ten times the speed) the
/// 20-robot shuffle still holds and the filter's corrections stay within what the actuators
/// reach; car-like robots with ideal actuators keep the whole margin (the barrier is on
/// their points, and their commands stay inside the steering they can reach).
#[test]
fn regression_issue16_fast_robots_and_ideal_cars_keep_the_margin() {
    let dir = tempfile::tempdir().unwrap();
    let sets: Vec<String> = (0..20)
        .map(|i| format!("robots.{i}.voltage_limit=120"))
        .collect();
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    let fast = run("shuffle20.toml", &dir.path().join("fast"), &sets);
    assert_eq!(fast["collision"], false);
    assert_eq!(fast["verdict"], "pass", "{}", fast["checks"]);
    // Each robot's command stays in its reach (|u| <= r |k| V_max ~ 4.5 m/s): a correction
    // is at most 2 v_max per robot, 2 v_max sqrt(20) = 40 m/s for the fleet.
    let corr = fast["safety"]["max_correction_mps"].as_f64().unwrap();
    assert!(corr < 40.0, "{corr}");
    let cars = run(
        "cars_crossing.toml",
        &dir.path().join("cars"),
        &["simulation.inner_loop=ideal"],
    );
    assert!(
        cars["min_clearance_m"].as_f64().unwrap() >= 0.05 - 1e-3,
        "{}",
        cars["min_clearance_m"]
    );
    assert_eq!(cars["verdict"], "pass", "{}", cars["checks"]);
}
