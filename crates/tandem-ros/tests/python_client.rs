//! `sim-robot` checked by an independent client: Python `eclipse-zenoh` for the session and
//! `rosbags` for CDR and type hashes (tests/python/client.py, pinned in
//! tests/python/requirements.txt). The interpreter comes from `TANDEM_ROS_PYTHON`, which
//! `.ci/run` sets to a virtual environment it builds; without it the test says so and
//! passes, except under CI (`CI` set), where a missing client is a failure.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{ep, free_port, Proc};

#[test]
fn python_client_commands_the_robot_and_decodes_its_odometry() {
    let Some(python) = std::env::var_os("TANDEM_ROS_PYTHON") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set TANDEM_ROS_PYTHON (see .ci/run)"
        );
        eprintln!(
            "skipped: TANDEM_ROS_PYTHON is not set (a Python with tests/python/requirements.txt)"
        );
        return;
    };
    let port = free_port();
    let robot = Proc::spawn(
        "r1",
        &[
            "sim-robot",
            "--name",
            "r1",
            "--listen",
            &ep(port),
            "--duration",
            "60",
        ],
    );
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/client.py");
    let t0 = Instant::now();
    let out = Command::new(python)
        .arg(script)
        .args([
            "--connect",
            &ep(port),
            "--name",
            "r1",
            "--v",
            "0.2",
            "--w",
            "0.5",
            "--seconds",
            "4",
        ])
        .output()
        .expect("run the Python client");
    assert!(t0.elapsed() < Duration::from_secs(60));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let line = stdout.lines().last().unwrap_or("");
    let v: serde_json::Value = serde_json::from_str(line)
        .unwrap_or_else(|e| panic!("client output is not JSON ({e}): {stdout}\n{stderr}"));
    assert_eq!(v["ok"], true, "{v:#}\n{stderr}");
    assert!(out.status.success());
    drop(robot);
}
