//! Bad input: one line naming the field and the accepted range, exit status 2.

mod common;

use std::time::Duration;

use std::sync::{Arc, Mutex};
use std::time::Instant;

use common::{ep, free_port, hostile_payloads, raw_session, run, run_env, Proc};
use tandem_ros::wire::msg::{Header, Odometry, RosMessage, Time, Twist, TwistStamped, Vector3};
use tandem_ros::wire::rmw::topic_keyexpr;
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
        &["sim-robot", "--name", "r1", "--distro", "iron"],
        "humble, jazzy-0.2.3, jazzy, kilted, rolling",
    );
    one_line_exit_2(
        &["sim-robot", "--name", "r1", "--cmd-type", "twisty"],
        "--cmd-type: 'twisty'",
    );
    one_line_exit_2(
        &["sim-robot", "--name", "r1", "--odom-origin", "moon"],
        "--odom-origin: 'moon': accepted start or world",
    );
    one_line_exit_2(
        &["sim-robot", "--name", "r1", "--cmd-topic", "cmd vel"],
        "cmd vel",
    );
    one_line_exit_2(
        &["formation", "--ros", "r9.cmd_topic=x"],
        "unknown robot 'r9'",
    );
    one_line_exit_2(
        &["formation", "--ros", "r1.cmd_topc=x"],
        "unknown key 'cmd_topc'",
    );
    one_line_exit_2(
        &["formation", "--ros", "r1.cmd_type=ackermann_drive_stamped"],
        "needs an ackermann or tricycle robot",
    );
    // A configuration that never ends is read under a cap, not to the end.
    one_line_exit_2(
        &["sim-robot", "--name", "r1", "--zenoh-config", "/dev/zero"],
        "larger than 1048576 bytes",
    );
    one_line_exit_2(
        &[
            "sim-robot",
            "--name",
            "r1",
            "--zenoh-config",
            "/nonexistent.json5",
        ],
        "--zenoh-config: /nonexistent.json5: cannot read",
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

fn twist_stamped(v: f64, w: f64) -> TwistStamped {
    TwistStamped {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "base_link".into(),
        },
        twist: Twist {
            linear: Vector3 {
                x: v,
                y: 0.0,
                z: 0.0,
            },
            angular: Vector3 {
                x: 0.0,
                y: 0.0,
                z: w,
            },
        },
    }
}

/// Twenty kinds of malformed command, and commands outside the physical range: each is
/// dropped and counted, the robot keeps publishing finite odometry, warns at most once a
/// second, and still follows the next valid command.
#[test]
fn malformed_commands_are_dropped_and_the_robot_keeps_running() {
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
            "14",
        ],
    );
    let s = raw_session(&ep(port));
    let cmd_key = topic_keyexpr::<TwistStamped>(0, "/r1/cmd_vel").unwrap();
    let odom_key = topic_keyexpr::<Odometry>(0, "/r1/odom").unwrap();
    type Log = Arc<Mutex<Vec<(Instant, Result<Odometry, String>)>>>;
    let log: Log = Arc::default();
    let l = Arc::clone(&log);
    let _sub = s
        .declare_subscriber(odom_key)
        .callback(move |sample| {
            let r = Odometry::from_cdr(&sample.payload().to_bytes()).map_err(|e| e.to_string());
            l.lock().unwrap().push((Instant::now(), r));
        })
        .wait()
        .unwrap();
    let p = common::blocking_publisher(&s, cmd_key);
    let t0 = Instant::now();
    while log.lock().unwrap().is_empty() {
        assert!(t0.elapsed() < Duration::from_secs(10), "no odometry");
        std::thread::sleep(Duration::from_millis(50));
    }
    let valid = twist_stamped(0.1, 0.0).to_cdr();
    let hostile = hostile_payloads(&valid);
    let start_hostile = Instant::now();
    for _ in 0..2 {
        for (_, b) in &hostile {
            p.put(b.clone()).wait().unwrap();
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    // Outside the physical range (10x what the wheels reach): dropped, not clamped.
    for (v, w) in [(1e308, 0.0), (0.0, -1e308), (100.0, 0.0)] {
        p.put(twist_stamped(v, w).to_cdr()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let end_hostile = Instant::now();
    // Odometry kept flowing while the hostile payloads came (50 Hz: one at least every
    // 100 ms), and it stays at rest: nothing hostile moved the robot.
    {
        let l = log.lock().unwrap();
        let during: Vec<_> = l
            .iter()
            .filter(|(t, _)| *t >= start_hostile && *t <= end_hostile)
            .collect();
        let span = end_hostile.duration_since(start_hostile).as_secs_f64();
        assert!(
            during.len() as f64 >= span * 30.0,
            "{} odometry in {span} s",
            during.len()
        );
        for (_, o) in &during {
            let o = o.as_ref().expect("odometry decodes");
            assert!(o.twist.twist.linear.x.abs() < 1e-9, "{o:?}");
        }
    }
    // A valid command afterwards (and one beyond the reach, clamped): followed.
    let t1 = Instant::now();
    while t1.elapsed() < Duration::from_secs(3) {
        p.put(twist_stamped(0.2, 0.0).to_cdr()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    let t2 = Instant::now();
    while t2.elapsed() < Duration::from_secs(2) {
        p.put(twist_stamped(3.0, 0.0).to_cdr()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    let t3 = Instant::now();
    let (code, out, err) = robot.wait(Duration::from_secs(20));
    assert_eq!(code, Some(0), "{out}\n{err}");
    let l = log.lock().unwrap();
    let moving = l
        .iter()
        .filter(|(t, _)| *t > t1 + Duration::from_secs(2) && *t < t2)
        .filter_map(|(_, o)| o.as_ref().ok())
        .collect::<Vec<_>>();
    assert!(!moving.is_empty());
    assert!(
        moving
            .iter()
            .all(|o| (o.twist.twist.linear.x - 0.2).abs() < 0.01),
        "{:?}",
        moving.last()
    );
    // 3 m/s is beyond the wheels (straight ahead, r |k_R| V_max = 0.447 m/s) but within
    // the physical range (10x the reach): clamped, the robot at its top speed.
    let top = l
        .iter()
        .rev()
        .filter(|(t, _)| *t > t2 + Duration::from_millis(1500) && *t < t3)
        .find_map(|(_, o)| o.as_ref().ok())
        .unwrap();
    assert!(
        (top.twist.twist.linear.x - 0.035 * 12.0 * 1.0646).abs() < 0.01,
        "{top:?}"
    );
    assert!(l.iter().all(|(_, o)| o.as_ref().is_ok_and(|o| {
        let p = &o.pose.pose.position;
        p.x.is_finite() && p.y.is_finite()
    })));
    // Every malformed and out-of-range command was dropped and counted.
    let dropped = 2 * hostile.len() + 3;
    assert!(
        out.contains(&format!("({dropped} dropped")) && out.contains("clamped"),
        "{out}\n{err}"
    );
    // Warnings at most once a second (the hostile burst lasted about a second).
    let warnings = err
        .lines()
        .filter(|l| l.contains("warning: dropped"))
        .count();
    assert!((1..=4).contains(&warnings), "{warnings} warnings:\n{err}");
    assert!(err.lines().all(|l| !l.starts_with("error")), "{err}");
}

/// Twenty kinds of malformed command on the other two command types (unstamped `Twist`, a
/// car's `AckermannDriveStamped`): each is dropped and counted, the robot keeps publishing
/// odometry at rest, and then follows a valid command.
#[test]
fn malformed_twist_and_ackermann_commands_are_dropped_too() {
    use tandem_ros::wire::msg::{AckermannDrive, AckermannDriveStamped};
    let scn = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/mixed3.toml");
    // linear.x just above 0.1 m/s, its low bytes 7f f0 (a NaN byte-swapped).
    let odd = f64::from_bits(0x3fb9_9999_9999_f07f);
    let plain = |v: f64| Twist {
        linear: Vector3 {
            x: v,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3::default(),
    };
    let drive = |speed: f64| AckermannDriveStamped {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "base_link".into(),
        },
        drive: AckermannDrive {
            speed,
            ..AckermannDrive::default()
        },
    };
    for (what, args, key, hostile, go) in [
        (
            "twist",
            vec!["--name", "r1", "--cmd-type", "twist"],
            topic_keyexpr::<Twist>(0, "/r1/cmd_vel").unwrap(),
            common::hostile_payloads_without_strings(&plain(odd).to_cdr()),
            plain(0.2).to_cdr(),
        ),
        (
            "ackermann",
            vec![
                "--scenario",
                scn,
                "--name",
                "car",
                "--cmd-type",
                "ackermann_drive_stamped",
            ],
            topic_keyexpr::<AckermannDriveStamped>(0, "/car/cmd_vel").unwrap(),
            hostile_payloads(&drive(0.1).to_cdr()),
            drive(0.2).to_cdr(),
        ),
    ] {
        let name = if what == "twist" { "r1" } else { "car" };
        let port = free_port();
        let e = ep(port);
        let mut a = vec!["sim-robot", "--listen", &e, "--duration", "9"];
        a.extend_from_slice(&args);
        let robot = Proc::spawn("robot", &a);
        let s = raw_session(&ep(port));
        type Log = Arc<Mutex<Vec<(Instant, Result<Odometry, String>)>>>;
        let log: Log = Arc::default();
        let l = Arc::clone(&log);
        let _sub = s
            .declare_subscriber(topic_keyexpr::<Odometry>(0, &format!("/{name}/odom")).unwrap())
            .callback(move |sample| {
                let r = Odometry::from_cdr(&sample.payload().to_bytes()).map_err(|e| e.to_string());
                l.lock().unwrap().push((Instant::now(), r));
            })
            .wait()
            .unwrap();
        let p = common::blocking_publisher(&s, key);
        let t0 = Instant::now();
        while log.lock().unwrap().is_empty() {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "{what}: no odometry"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        let h0 = Instant::now();
        for _ in 0..2 {
            for (_, b) in &hostile {
                p.put(b.clone()).wait().unwrap();
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        let h1 = Instant::now();
        {
            let l = log.lock().unwrap();
            let during: Vec<_> = l.iter().filter(|(t, _)| *t >= h0 && *t <= h1).collect();
            let span = h1.duration_since(h0).as_secs_f64();
            assert!(
                during.len() as f64 >= span * 30.0,
                "{what}: {} odometry in {span} s",
                during.len()
            );
            for (_, o) in &during {
                let o = o.as_ref().expect("odometry decodes");
                assert!(o.twist.twist.linear.x.abs() < 1e-9, "{what}: {o:?}");
            }
        }
        let g0 = Instant::now();
        while g0.elapsed() < Duration::from_secs(3) {
            p.put(go.clone()).wait().unwrap();
            std::thread::sleep(Duration::from_millis(50));
        }
        let g1 = Instant::now();
        let (code, out, err) = robot.wait(Duration::from_secs(20));
        assert_eq!(code, Some(0), "{what}: {out}\n{err}");
        let l = log.lock().unwrap();
        let moving: Vec<_> = l
            .iter()
            .filter(|(t, _)| *t > g0 + Duration::from_secs(2) && *t < g1)
            .filter_map(|(_, o)| o.as_ref().ok())
            .collect();
        assert!(!moving.is_empty(), "{what}");
        assert!(
            moving
                .iter()
                .all(|o| (o.twist.twist.linear.x - 0.2).abs() < 0.01),
            "{what}: {:?}",
            moving.last()
        );
        assert!(
            out.contains(&format!("({} dropped", 2 * hostile.len())),
            "{what}: {out}\n{err}"
        );
        assert!(err.lines().all(|l| !l.starts_with("error")), "{err}");
    }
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
    assert_eq!(code, Some(2), "stdout {out} stderr {err}");
    assert!(
        err.contains("no odometry from car on /car/odom (nav_msgs/msg/Odometry) within 1.0 s"),
        "{err}"
    );
    assert_eq!(
        err.lines().filter(|l| l.starts_with("error")).count(),
        1,
        "{err}"
    );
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

/// The start timeout names what was expected and what the graph shows with similar names,
/// so a remapped odometry or a Twist/TwistStamped mismatch explains itself.
#[test]
fn start_timeout_names_expected_and_seen_topics_and_types() {
    let port = free_port();
    let formation = Proc::spawn(
        "formation",
        &[
            "formation",
            "--start-timeout",
            "4",
            "--listen",
            &ep(port),
            "--out",
            &std::env::temp_dir()
                .join(format!("tandem-ros-diag-{port}"))
                .display()
                .to_string(),
        ],
    );
    let _r1 = Proc::spawn(
        "r1",
        &[
            "sim-robot",
            "--name",
            "r1",
            "--odom-topic",
            "wheel_odom",
            "--cmd-type",
            "twist",
            "--connect",
            &ep(port),
            "--duration",
            "20",
        ],
    );
    let (code, out, err) = formation.wait(Duration::from_secs(30));
    assert_eq!(code, Some(2), "{out}\n{err}");
    let line = err.lines().find(|l| l.starts_with("error")).unwrap_or("");
    for want in [
        "no odometry from r1 on /r1/odom (nav_msgs/msg/Odometry)",
        "commands go to /r1/cmd_vel [geometry_msgs/msg/TwistStamped]",
        "publisher /r1/wheel_odom [nav_msgs/msg/Odometry] by node sim_r1",
        "subscription /r1/cmd_vel [geometry_msgs/msg/Twist] by node sim_r1",
    ] {
        assert!(line.contains(want), "missing '{want}' in: {err}");
    }
    // The startup lines name each robot's keys.
    assert!(
        err.contains(
            "formation: r1: publishes 0/r1/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/RIHS01_"
        ) && err.contains("subscribes 0/r1/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_"),
        "{err}"
    );
}

/// A client with no router gives up after ZENOH_ROUTER_CHECK_ATTEMPTS attempts with one
/// line and exit 2.
#[test]
fn no_router_fails_after_the_configured_attempts() {
    let port = free_port();
    let (code, out, err) = run_env(
        &["sim-robot", "--name", "r1", "--connect", &ep(port)],
        &[("ZENOH_ROUTER_CHECK_ATTEMPTS", "3")],
        Duration::from_secs(30),
    );
    assert_eq!(code, Some(2), "{out}\n{err}");
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(
        errors[0].contains("after 3 attempt(s)") && errors[0].contains("rmw_zenohd"),
        "{err}"
    );
    assert!(
        !errors[0].contains(".rs:") && !errors[0].contains(".cargo"),
        "{err}"
    );
    let (code, _, err) = run_env(
        &["sim-robot", "--name", "r1"],
        &[("ZENOH_ROUTER_CHECK_ATTEMPTS", "many")],
        Duration::from_secs(30),
    );
    assert_eq!(code, Some(2));
    assert!(err.contains("ZENOH_ROUTER_CHECK_ATTEMPTS: 'many'"), "{err}");
}
