//! Bad input: one line naming the field and the accepted range, exit status 2.

mod common;

use std::time::Duration;

use common::{ep, free_port, run, Proc};
use zenoh::Wait;

fn one_line_exit_2(args: &[&str], needle: &str) {
    let (code, out, err) = run(args, Duration::from_secs(20));
    assert_eq!(code, Some(2), "{args:?}: stdout {out} stderr {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: {err}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains(needle),
        "{args:?}: {err}"
    );
    assert!(out.is_empty(), "{out}");
}

#[test]
fn bad_arguments_get_one_line_and_exit_2() {
    one_line_exit_2(
        &["sim-robot", "--name", "r9"],
        "unknown robot 'r9' (the scenario has r1, r2)",
    );
    one_line_exit_2(
        &["sim-robot", "--name", "r1", "--listen", "udp/127.0.0.1:1"],
        "--listen: 'udp/127.0.0.1:1'",
    );
    one_line_exit_2(
        &[
            "sim-robot",
            "--name",
            "r1",
            "--connect",
            "tcp/127.0.0.1:70000",
        ],
        "port must be 0..=65535",
    );
    one_line_exit_2(&["sim-robot", "--name", "r1", "--pose", "1,2"], "--pose");
    one_line_exit_2(
        &["sim-robot", "--name", "r1", "--odom-rate", "0"],
        "(0, 1000] Hz",
    );
    one_line_exit_2(
        &["sim-robot", "--name", "r1", "--cmd-timeout", "nan"],
        "--cmd-timeout",
    );
    one_line_exit_2(&["sim-robot", "--name", "r1", "--domain", "300"], "0..=232");
    one_line_exit_2(
        &["sim-robot", "--name", "r1", "--distro", "humble"],
        "jazzy, kilted, rolling",
    );
    one_line_exit_2(&["sim-robot", "--nme", "r1"], "--nme");
    one_line_exit_2(&["formation", "--odom-timeout", "-1"], "--odom-timeout");
    one_line_exit_2(&["formation", "--duration", "0"], "--duration");
    one_line_exit_2(
        &["sim-robot", "--name", "r1", "--duration", "-3"],
        "--duration",
    );
    one_line_exit_2(&["formation", "/nonexistent/s.toml"], "/nonexistent/s.toml");
    one_line_exit_2(
        &["formation", "--set", "simulation.step=-1"],
        "simulation.step",
    );
}

#[test]
fn a_command_that_does_not_decode_stops_the_robot_with_exit_2() {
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
            "30",
        ],
    );
    // An independent zenoh session (not tandem-ros's node code) puts 5 bytes of garbage on
    // the robot's command key.
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    c.insert_json5("listen/endpoints", "[]").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{}\"]", ep(port)))
        .unwrap();
    let s = zenoh::open(c).wait().unwrap();
    let key =
        tandem_ros::wire::rmw::topic_keyexpr::<tandem_ros::wire::msg::Twist>(0, "/r1/cmd_vel")
            .unwrap();
    let p = s.declare_publisher(key).wait().unwrap();
    let mut code = None;
    let mut robot = Some(robot);
    for _ in 0..100 {
        p.put(vec![0u8, 1, 0, 0, 1]).wait().unwrap();
        std::thread::sleep(Duration::from_millis(100));
        if let Some(Some(_)) = robot
            .as_mut()
            .and_then(|r| r.0.as_mut())
            .map(|c| c.try_wait().ok().flatten())
        {
            code = Some(robot.take().unwrap().wait(Duration::from_secs(5)));
            break;
        }
    }
    let (code, _out, err) = code.expect("the robot exits on a bad message");
    assert_eq!(code, Some(2), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("/r1/cmd_vel") && lines[0].contains("does not decode"),
        "{err}"
    );
}

/// Any scenario `simulate` runs is accepted: a fleet (here two differential robots and a car
/// under the slot law) is not refused. With no robot on the bus the node waits for their
/// odometry and says which one it misses; `sim-robot` simulates the car.
#[test]
fn fleets_and_car_like_robots_are_accepted() {
    let scn = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/mixed3.toml");
    let port = free_port();
    let (code, out, err) = run(
        &[
            "formation",
            scn,
            "--start-timeout",
            "1",
            "--listen",
            &ep(port),
            "--out",
            &std::env::temp_dir()
                .join(format!("tandem-ros-fleet-{port}"))
                .display()
                .to_string(),
        ],
        Duration::from_secs(20),
    );
    assert_eq!(code, Some(1), "stdout {out} stderr {err}");
    assert!(err.contains("no odometry from car on /car/odom"), "{err}");
    let port = free_port();
    let (code, out, err) = run(
        &[
            "sim-robot",
            "--scenario",
            scn,
            "--name",
            "car",
            "--duration",
            "0.5",
            "--listen",
            &ep(port),
        ],
        Duration::from_secs(20),
    );
    assert_eq!(code, Some(0), "stdout {out} stderr {err}");
    assert!(out.contains("sim-robot car:"), "{out}");
}
