//! `tandem identify` on ROS 2 bags written by an independent writer: Python `mcap` +
//! `mcap-ros2-support` (crates/tandem-bag/tests/python/write_bag.py, pinned in its
//! requirements.txt), with real ROS 2 schemas and a wheel speed computed in closed form from a
//! known FOPDT plant (k = 2.4 (rad/s)/V, h = 0.047 s, T = 0.12 s, y0 = 0.1 rad/s; Gaussian
//! noise of 0.004 rad/s, seeded). The interpreter comes from `TANDEM_BAG_PYTHON`, which
//! `.ci/run` sets; without it the tests say so and pass, except under CI (`CI` set).

use std::path::{Path, PathBuf};
use std::process::Command as Std;

use assert_cmd::Command;
use serde_json::Value;

fn python() -> Option<PathBuf> {
    match std::env::var_os("TANDEM_BAG_PYTHON") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must set TANDEM_BAG_PYTHON (see .ci/run)"
            );
            eprintln!("skipped: TANDEM_BAG_PYTHON is not set");
            None
        }
    }
}

fn write_bag(py: &Path, out: &Path, args: &[&str]) -> Value {
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tandem-bag/tests/python/write_bag.py");
    let o = Std::new(py)
        .arg(script)
        .arg("--out")
        .arg(out)
        .args(args)
        .output()
        .expect("run the Python writer");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn identify(bag: &Path, args: &[&str]) -> (Value, String) {
    let o = Command::cargo_bin("tandem")
        .unwrap()
        .arg("identify")
        .arg(bag)
        .args(args)
        .arg("--json")
        .assert()
        .success()
        .get_output()
        .clone();
    (
        serde_json::from_slice(&o.stdout).unwrap(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn fails(bag: &Path, args: &[&str]) -> String {
    let o = Command::cargo_bin("tandem")
        .unwrap()
        .arg("identify")
        .arg(bag)
        .args(args)
        .assert()
        .code(2)
        .get_output()
        .clone();
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(!e.contains("panicked"), "{e}");
    e
}

/// Each estimate within 4 of its own standard errors of the truth, and within `rel` (k, T)
/// or `abs_h` (h) of it: the first bound says the estimator's uncertainty is honest, the
/// second that it is small.
fn check(v: &Value, k: f64, h: f64, t: f64, rel: f64, abs_h: f64) {
    for (name, truth) in [("k", k), ("h", h), ("T", t)] {
        let est = v["plant"][name].as_f64().unwrap();
        let se = v["std_errors"][name].as_f64().unwrap();
        let err = (est - truth).abs();
        assert!(err <= 4.0 * se, "{name}: {est} vs {truth}, std error {se}");
        let bound = if name == "h" { abs_h } else { rel * truth };
        assert!(err <= bound, "{name}: {est} vs {truth}");
    }
}

#[test]
fn identify_recovers_the_plant_from_a_ros2_bag() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("run.mcap");
    let truth = write_bag(&py, &bag, &[]);
    let (k, h, t) = (
        truth["k"].as_f64().unwrap(),
        truth["h"].as_f64().unwrap(),
        truth["T"].as_f64().unwrap(),
    );
    let io = [
        "--input",
        "/motor_cmd:data",
        "--output",
        "/joint_states:velocity[1]",
    ];
    // header.stamp: the sampling times, so the plant itself.
    let mut args = io.to_vec();
    args.extend(["--time-source", "header"]);
    let (v, stderr) = identify(&bag, &args);
    check(&v, k, h, t, 0.005, 1e-3);
    assert!((v["offsets"]["y0"].as_f64().unwrap() - 0.1).abs() < 2e-3);
    assert_eq!(v["bag"]["time_source"], "header");
    assert_eq!(v["bag"]["dropped_before_input"], 5);
    assert!(
        stderr.contains(
            "warning: /motor_cmd (std_msgs/msg/Float64) has no header.stamp: its log time is used"
        ),
        "{stderr}"
    );
    assert!(stderr.contains("warning: 5 samples of /joint_states:velocity[1] came before the first sample of /motor_cmd:data and were dropped"), "{stderr}");
    assert_eq!(v["bag"]["input_lag_s"], 0.0);
    // Log time: each joint state is logged 25 ms after its stamp, while commands are logged
    // when sent, on the 10 ms grid of the stamps. In log time the loop's delay is h + 25 ms.
    // Held onto the log times, a command lands on the first joint state logged after it,
    // 5 ms late (stamped 20 ms before it): the fit sees h + 20 ms and the reader's lag adds
    // the 5 ms back.
    let (v, _) = identify(&bag, &io);
    check(&v, k, h + 0.025, t, 0.005, 1e-3);
    assert_eq!(v["bag"]["time_source"], "log");
    assert_eq!(v["bag"]["dropped_before_input"], 3);
    let lag = v["bag"]["input_lag_s"].as_f64().unwrap();
    assert!((lag - 0.005).abs() < 1e-6, "{lag}");
    // A nested field: the odometry's linear speed is the wheel speed times the radius
    // (0.05 m), stamped every 20 ms from 0. Commands change at 50 ms + 20 ms n, halfway
    // between two odometry stamps: held onto the output's times, each change is seen 10 ms
    // late (the zero-order hold), so the fit sees h - 10 ms and the lag of 10 ms gives h.
    let odom = [
        "--input",
        "/motor_cmd:data",
        "--output",
        "/odom:twist.twist.linear.x",
        "--time-source",
        "header",
    ];
    let (v, _) = identify(&bag, &odom);
    check(&v, 0.05 * k, h, t, 0.01, 2e-3);
    let lag = v["bag"]["input_lag_s"].as_f64().unwrap();
    assert!((lag - 0.010).abs() < 1e-6, "{lag}");
    let ci = &v["ci95"]["h"];
    let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
    let est = v["plant"]["h"].as_f64().unwrap();
    assert!(
        lo < est && est < hi,
        "interval [{lo}, {hi}] moved with h = {est}"
    );
    // The text output says where the 10 ms came from.
    let o = Command::cargo_bin("tandem")
        .unwrap()
        .arg("identify")
        .arg(&bag)
        .args(odom)
        .assert()
        .success()
        .get_output()
        .clone();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("h includes 10.000 ms the held input lagged the output by (input_lag_s)"),
        "{text}"
    );
}

#[test]
fn bad_bags_and_bad_series_get_one_line_and_exit_2() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("run.mcap");
    write_bag(&py, &bag, &["--seconds", "2"]);
    let io = |i: &str, o: &str| {
        vec![
            "--input".to_string(),
            i.to_string(),
            "--output".into(),
            o.into(),
        ]
    };
    let run = |a: Vec<String>| {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        fails(&bag, &a)
    };
    let e = run(io("/motor_cmd:data", "/wheel:velocity[1]"));
    assert!(e.ends_with("no topic /wheel; the bag has /joint_states (sensor_msgs/msg/JointState), /motor_cmd (std_msgs/msg/Float64), /odom (nav_msgs/msg/Odometry)\n"), "{e}");
    let e = run(io("/motor_cmd:value", "/joint_states:velocity[1]"));
    assert!(
        e.contains("/motor_cmd: no numeric field 'value' in std_msgs/msg/Float64"),
        "{e}"
    );
    assert!(e.contains("numeric fields: data"), "{e}");
    let e = run(io("/motor_cmd:data", "/joint_states:velocity[5]"));
    assert!(
        e.contains("none of the 200 messages on /joint_states has velocity[5]"),
        "{e}"
    );
    let e = run(io("motor_cmd", "/joint_states:velocity[1]"));
    assert!(e.contains("--input: bad series 'motor_cmd'"), "{e}");
    let e = fails(&bag, &[]);
    assert!(
        e.contains("is a ROS 2 bag: give --input /topic:field and --output /topic:field"),
        "{e}"
    );
    // Truncated: the recording was not closed.
    let bytes = std::fs::read(&bag).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let e = fails(
        &cut,
        &[
            "--input",
            "/motor_cmd:data",
            "--output",
            "/joint_states:velocity[1]",
        ],
    );
    assert!(
        e.contains("not a readable MCAP file (it ends inside a record: truncated"),
        "{e}"
    );
    // Corrupt: a flipped byte in each of several chunks.
    let mut b = bytes.clone();
    for pos in (bytes.len() / 10..bytes.len() / 2).step_by(1000) {
        b[pos] ^= 0xFF;
    }
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &b).unwrap();
    fails(
        &bad,
        &[
            "--input",
            "/motor_cmd:data",
            "--output",
            "/joint_states:velocity[1]",
        ],
    );
    // A CSV file is not a bag, and the bag flags say so.
    let csv = dir.path().join("d.csv");
    std::fs::write(&csv, "time,input,output\n0,0,0\n").unwrap();
    let e = fails(&csv, &["--input", "/motor_cmd:data"]);
    assert!(e.contains("select series in a ROS 2 bag (MCAP)"), "{e}");
}
