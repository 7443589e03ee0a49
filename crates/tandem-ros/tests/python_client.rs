//! `sim-robot` checked by an independent client: Python `eclipse-zenoh` for the session,
//! `rosbags` for CDR and type hashes, and ports of rmw_zenoh_cpp's liveliness-token and
//! attachment parsers (tests/python/client.py, pinned in tests/python/requirements.txt), for
//! Jazzy (stamped and unstamped commands), Jazzy 0.2.3 (keyed attachments) and Humble (no
//! type hashes). The interpreter comes from `TANDEM_ROS_PYTHON`, which
//! `.ci/run` sets to a virtual environment it builds; without it the test says so and
//! passes, except under CI (`CI` set), where a missing client is a failure.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{ep, free_port, Proc};

/// Run `sim-robot` with `robot_args` and the client with `client_args`; the client's JSON.
fn client_against_robot(robot_args: &[&str], client_args: &[&str]) -> Option<serde_json::Value> {
    let Some(python) = std::env::var_os("TANDEM_ROS_PYTHON") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set TANDEM_ROS_PYTHON (see .ci/run)"
        );
        eprintln!(
            "skipped: TANDEM_ROS_PYTHON is not set (a Python with tests/python/requirements.txt)"
        );
        return None;
    };
    let port = free_port();
    let e = ep(port);
    let mut args = vec![
        "sim-robot",
        "--name",
        "r1",
        "--listen",
        &e,
        "--duration",
        "60",
    ];
    args.extend_from_slice(robot_args);
    let robot = Proc::spawn("r1", &args);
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
        .args(client_args)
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
    Some(v)
}

#[test]
fn python_client_commands_the_robot_and_decodes_its_odometry() {
    // Jazzy's defaults: TwistStamped commands, the values-only attachment.
    if let Some(v) = client_against_robot(&[], &[]) {
        assert!(
            v["checks"]["graph has subscription /r1/cmd_vel [geometry_msgs/msg/TwistStamped]"]
                == true,
            "{v:#}"
        );
    }
}

#[test]
fn python_client_speaks_unstamped_twist_when_asked() {
    if let Some(v) = client_against_robot(&["--cmd-type", "twist"], &["--cmd-type", "twist"]) {
        assert!(
            v["checks"]["graph has subscription /r1/cmd_vel [geometry_msgs/msg/Twist]"] == true,
            "{v:#}"
        );
    }
}

#[test]
fn keyed_attachments_round_trip_for_jazzy_0_2_3() {
    // The client sends keyed attachments and parses the robot's with rmw_zenoh_cpp 0.2.3's
    // parser, which throws on the values-only layout.
    if let Some(v) =
        client_against_robot(&["--distro", "jazzy-0.2.3"], &["--distro", "jazzy-0.2.3"])
    {
        assert!(
            v["checks"]["odometry attachments parse as rmw_zenoh_cpp (keyed layout)"] == true,
            "{v:#}"
        );
    }
}

#[test]
fn humble_keys_carry_no_type_hash() {
    // Humble: TypeHashNotSupported in data keys and tokens, unstamped Twist by default.
    if let Some(v) = client_against_robot(
        &["--distro", "humble"],
        &["--distro", "humble", "--cmd-type", "twist"],
    ) {
        let tokens = v["tokens"].as_array().unwrap();
        assert!(
            tokens.iter().any(|t| t
                .as_str()
                .unwrap()
                .contains("/%r1%odom/nav_msgs::msg::dds_::Odometry_/TypeHashNotSupported/")),
            "{v:#}"
        );
        assert!(
            !tokens
                .iter()
                .any(|t| t.as_str().unwrap().contains("RIHS01")),
            "{v:#}"
        );
    }
}
