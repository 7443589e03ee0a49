//! End to end across processes on loopback: two `sim-robot` processes and one `formation`
//! node run the paper's scenario for about 20 s; the errors converge and nothing collides,
//! while malformed odometry is injected (dropped, the run goes on). Then one robot is
//! killed (SIGKILL): every command to every robot must be zero within the odometry timeout,
//! the surviving robot must stop, and the verdict fails naming the lost robot. A 4-robot
//! mixed fleet with the safety filter runs with a remapped `diff_drive_controller`, a
//! `PoseStamped` world source, odometry in the world frame and Ackermann commands.

mod common;

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{ep, free_port, hostile_payloads, raw_session, Proc};
use tandem_ros::session::{RosNode, SessionOptions};
use tandem_ros::wire::msg::{Header, Odometry, PoseStamped, RosMessage, Time, Twist, TwistStamped};
use tandem_ros::wire::rmw::topic_keyexpr;
use zenoh::Wait;

#[test]
fn live_formation_converges_and_a_lost_robot_stops_the_fleet() {
    let port = free_port();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("live");
    let odom_timeout = 0.3;
    let formation = Proc::spawn(
        "formation",
        &[
            "formation",
            "--set",
            "simulation.control_period=0.01",
            "--set",
            "evaluation.settling_time=10",
            "--duration",
            "24",
            "--odom-timeout",
            "0.3",
            "--start-timeout",
            "20",
            "--listen",
            &ep(port),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let robot = |name: &'static str| {
        Proc::spawn(
            name,
            &[
                "sim-robot",
                "--name",
                name,
                "--connect",
                &ep(port),
                "--duration",
                "40",
            ],
        )
    };
    // A monitor on the same bus records every command and r1's odometry (from its first
    // message: the robots start after it).
    let opts = SessionOptions {
        connect: vec![ep(port)],
        listen: vec!["tcp/127.0.0.1:0".into()],
        ..Default::default()
    };
    let mut mon = RosNode::new(opts.open().unwrap(), &opts, "monitor").unwrap();
    type Log = Arc<Mutex<Vec<(Instant, f64, f64)>>>;
    let logs: [Log; 3] = Default::default();
    let mut subs = Vec::new();
    for (i, topic) in ["/r1/cmd_vel", "/r2/cmd_vel"].iter().enumerate() {
        let l = Arc::clone(&logs[i]);
        subs.push(
            mon.subscribe::<TwistStamped, _>(topic, move |r| {
                let m = r.expect("commands decode").message;
                assert_eq!(m.header.frame_id, "base_link");
                l.lock()
                    .unwrap()
                    .push((Instant::now(), m.twist.linear.x, m.twist.angular.z));
            })
            .unwrap(),
        );
    }
    let l = Arc::clone(&logs[2]);
    subs.push(
        mon.subscribe::<Odometry, _>("/r1/odom", move |r| {
            // The test's own malformed odometry arrives here too: skip it.
            let Ok(m) = r else { return };
            let m = m.message;
            l.lock().unwrap().push((
                Instant::now(),
                m.twist.twist.linear.x,
                m.twist.twist.angular.z,
            ));
        })
        .unwrap(),
    );

    let mut r1 = robot("r1");
    let mut r2 = robot("r2");

    // Let the formation run ~20 s of its 24 s (bounded wait for it to start).
    let t0 = Instant::now();
    while logs[0].lock().unwrap().iter().all(|c| c.1 == 0.0) {
        assert!(
            t0.elapsed() < Duration::from_secs(25),
            "the formation never commanded r1"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // Malformed odometry on r1's topic from an independent session, twice each of twenty
    // kinds (NaN and infinities among them): dropped, the run goes on.
    let hostile = raw_session(&ep(port));
    let hp =
        common::blocking_publisher(&hostile, topic_keyexpr::<Odometry>(0, "/r1/odom").unwrap());
    let odom0 = tandem_ros::robot_node::odometry_of(
        "r1",
        &tandem_ros::sim::SimRobot::from_scenario(
            &tandem_scenario::Scenario::builtin()
                .unwrap()
                .validate()
                .unwrap(),
            "r1",
            None,
        )
        .unwrap()
        .state(),
        tandem_ros::wire::msg::Time::default(),
    );
    let valid = odom0.to_cdr();
    std::thread::sleep(Duration::from_secs(3));
    for _ in 0..2 {
        for (_, b) in hostile_payloads(&valid) {
            hp.put(b).wait().unwrap();
            std::thread::sleep(Duration::from_millis(30));
        }
    }
    // And a well-formed odometry, stamped now, whose position is NaN.
    let mut nan = odom0.clone();
    nan.header.stamp = tandem_ros::robot_node::now_stamp();
    nan.pose.pose.position.x = f64::NAN;
    hp.put(nan.to_cdr()).wait().unwrap();
    std::thread::sleep(Duration::from_secs(15));
    // Commands were moving the robots.
    let moving = logs[0]
        .lock()
        .unwrap()
        .iter()
        .filter(|c| c.1.abs() > 1e-3)
        .count();
    assert!(moving > 500, "only {moving} non-zero commands to r1");

    r2.kill();
    let killed = Instant::now();
    std::thread::sleep(Duration::from_secs(3));
    let limit = Duration::from_secs_f64(odom_timeout + 0.15);
    for (i, l) in logs[..2].iter().enumerate() {
        let l = l.lock().unwrap();
        let after: Vec<_> = l.iter().filter(|c| c.0 > killed + limit).collect();
        assert!(
            after.len() > 50,
            "robot {}: {} commands after the kill",
            i + 1,
            after.len()
        );
        assert!(
            after.iter().all(|c| c.1 == 0.0 && c.2 == 0.0),
            "robot {}: a non-zero command more than {limit:?} after r2 was lost",
            i + 1
        );
    }
    // The surviving robot stopped (its wheels' PIs settle within about a second).
    {
        let l = logs[2].lock().unwrap();
        let late: Vec<_> = l
            .iter()
            .filter(|c| c.0 > killed + Duration::from_secs(2))
            .collect();
        assert!(!late.is_empty());
        assert!(
            late.iter().all(|c| c.1.abs() < 1e-3 && c.2.abs() < 1e-2),
            "{:?}",
            late.last()
        );
    }

    let (code, stdout, stderr) = formation.wait(Duration::from_secs(20));
    assert_eq!(code, Some(0), "stdout {stdout}\nstderr {stderr}");
    assert!(
        stderr.contains("odometry of r2") && stderr.contains("zero commands"),
        "{stderr}"
    );
    assert!(
        stderr.contains("formation: warning: dropped") && stderr.contains("/r1/odom"),
        "{stderr}"
    );
    // The lost robot fails the verdict, named with the time it was lost.
    assert!(stdout.contains("verdict: FAIL"), "{stdout}");
    assert!(
        stdout
            .lines()
            .any(|l| l.contains("[FAIL] no robot lost") && l.contains("r2 lost since t = ")),
        "{stdout}"
    );
    r1.kill();

    // The outputs of `simulate`, from measured poses.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["collision"], false, "{summary}");
    assert!(summary["min_distance_m"].as_f64().unwrap() > 0.26);
    for (k, lim) in [
        ("xc", 0.01),
        ("yc", 0.01),
        ("distance", 0.01),
        ("bearing", 0.02),
    ] {
        let e = &summary["errors"][k];
        let settled = e["max_abs_after_settling"].as_f64().unwrap();
        let rms = e["rms"].as_f64().unwrap();
        let rms_s = e["rms_after_settling"].as_f64().unwrap();
        assert!(
            settled < lim,
            "{k}: max |e| after settling {settled} (limit {lim})"
        );
        assert!(
            rms_s < rms,
            "{k}: the error did not decrease ({rms_s} vs {rms})"
        );
    }
    assert_eq!(summary["verdict"], "fail", "{summary}");
    let live: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("live.json")).unwrap()).unwrap();
    assert!(live["stale_periods"].as_u64().unwrap() > 100, "{live}");
    assert_eq!(live["lost_robots"][0]["robot"], "r2", "{live}");
    assert!(
        live["lost_robots"][0]["since_s"].as_f64().unwrap() > 15.0,
        "{live}"
    );
    // All forty malformed odometry samples and the NaN one dropped and counted against r1,
    // none against r2.
    assert_eq!(live["measurements_dropped"][0], 41, "{live}");
    assert_eq!(live["measurements_dropped"][1], 0, "{live}");
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert_eq!(header, tandem_run::timeseries_header(2).join(","));
    assert!(csv.lines().count() > 1500, "{} rows", csv.lines().count());
    assert!(out.join("report.html").exists());

    // The rosbag2 recording of the run: read by tandem-bag (what `tandem identify` reads)
    // and by the MCAP project's Python ROS 2 reader.
    let bag = out.join("rosbag");
    assert!(bag.join("metadata.yaml").exists() && bag.join("rosbag_0.mcap").exists());
    let spec = |s: &str| tandem_bag::SeriesSpec::parse(s).unwrap();
    let series = tandem_bag::read_series(
        &bag,
        &spec("/r1/cmd_vel:twist.linear.x"),
        &spec("/r1/odom:twist.twist.linear.x"),
        tandem_bag::TimeSource::Log,
        &tandem_bag::Limits::default(),
    )
    .unwrap();
    assert!(series.output_samples > 500, "{}", series.output_samples);
    assert_eq!(series.input_type, "geometry_msgs/msg/TwistStamped");
    assert!(series.input.iter().any(|v| v.abs() > 0.01));
    // Every command sent to r1 is in the bag (the bag also has the final stop).
    assert!(
        series.input_samples as u64 > live["commands_published"][0].as_u64().unwrap(),
        "{} vs {live}",
        series.input_samples
    );
    assert!(
        live["rosbag_messages"].as_u64().unwrap()
            > (series.input_samples + series.output_samples) as u64,
        "{live}"
    );
    assert_eq!(live["rosbag_dropped"], 0, "{live}");
    if let Some(py) = std::env::var_os("TANDEM_ROS_PYTHON") {
        let script =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_bag.py");
        let o = std::process::Command::new(py)
            .arg(script)
            .arg(&bag)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let t = &v["topics"];
        for topic in ["/r1/cmd_vel", "/r2/cmd_vel", "/r1/odom", "/r2/odom"] {
            assert!(t[topic]["count"].as_u64().unwrap() > 100, "{topic}: {v}");
        }
        assert_eq!(t["/r1/cmd_vel"]["type"], "geometry_msgs/msg/TwistStamped");
        assert_eq!(t["/r1/cmd_vel"]["first"][2], "base_link");
        // Odometry as a real robot's: the first one the node used, before any command moved
        // the robot, is at (0, 0) in the robot's own frame.
        for topic in ["/r1/odom", "/r2/odom"] {
            let first = &t[topic]["first"];
            assert!(
                first[0].as_f64().unwrap().abs() < 1e-9 && first[1].as_f64().unwrap().abs() < 1e-9,
                "{topic}: {first}"
            );
        }
        assert_eq!(v["metadata_has_storage_mcap"], true);
    } else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must set TANDEM_ROS_PYTHON"
        );
    }
}

#[test]
fn sigint_sends_zero_commands_and_still_writes_the_outputs() {
    a_signal_stops_the_fleet("-INT");
}

#[test]
fn sigterm_sends_zero_commands_and_still_writes_the_outputs() {
    a_signal_stops_the_fleet("-TERM");
}

/// `signal` (a `kill` option) to a running formation: zero commands to every robot (the last
/// command each robot heard), exit 0, the outputs written, the run marked interrupted.
fn a_signal_stops_the_fleet(signal: &str) {
    let port = free_port();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("int");
    // The unstamped variant: `--cmd-type twist` on both sides.
    let formation = Proc::spawn(
        "formation",
        &[
            "formation",
            "--cmd-type",
            "twist",
            "--set",
            "simulation.control_period=0.01",
            "--duration",
            "60",
            "--start-timeout",
            "20",
            "--listen",
            &ep(port),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let _r1 = Proc::spawn(
        "r1",
        &[
            "sim-robot",
            "--name",
            "r1",
            "--cmd-type",
            "twist",
            "--connect",
            &ep(port),
            "--duration",
            "40",
        ],
    );
    let _r2 = Proc::spawn(
        "r2",
        &[
            "sim-robot",
            "--name",
            "r2",
            "--cmd-type",
            "twist",
            "--connect",
            &ep(port),
            "--duration",
            "40",
        ],
    );
    let opts = SessionOptions {
        connect: vec![ep(port)],
        listen: vec!["tcp/127.0.0.1:0".into()],
        ..Default::default()
    };
    let mut mon = RosNode::new(opts.open().unwrap(), &opts, "monitor").unwrap();
    let log: Arc<Mutex<Vec<(usize, f64, f64)>>> = Arc::default();
    let mut subs = Vec::new();
    for (i, topic) in ["/r1/cmd_vel", "/r2/cmd_vel"].iter().enumerate() {
        let l = Arc::clone(&log);
        subs.push(
            mon.subscribe::<Twist, _>(topic, move |r| {
                let m = r.expect("commands decode").message;
                l.lock().unwrap().push((i, m.linear.x, m.angular.z));
            })
            .unwrap(),
        );
    }
    let t0 = Instant::now();
    while log.lock().unwrap().iter().filter(|c| c.1 != 0.0).count() < 100 {
        assert!(
            t0.elapsed() < Duration::from_secs(25),
            "the formation never ran"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let pid = formation.0.as_ref().unwrap().id().to_string();
    let st = std::process::Command::new("kill")
        .args([signal, &pid])
        .status()
        .unwrap();
    assert!(st.success());
    let (code, stdout, stderr) = formation.wait(Duration::from_secs(20));
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    std::thread::sleep(Duration::from_millis(300));
    let l = log.lock().unwrap();
    for i in 0..2 {
        let last = l.iter().rev().find(|c| c.0 == i).unwrap();
        assert_eq!(
            (last.1, last.2),
            (0.0, 0.0),
            "robot {}: last command {last:?}",
            i + 1
        );
    }
    let live: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("live.json")).unwrap()).unwrap();
    assert_eq!(live["interrupted"], true);
    assert!(out.join("summary.json").exists() && out.join("report.html").exists());
}

/// Four robots of three kinds under the slot law with the safety filter, each reached as a
/// real robot would be: the car on `AckermannDriveStamped`, d1 behind a stock
/// `diff_drive_controller` in namespace `/bot1` (remapped topics), d2 located by a world
/// `PoseStamped` (motion capture), the tricycle by odometry already in the `map` frame.
/// Every robot's odometry starts where a real robot's does unless it says otherwise.
#[test]
fn mixed_fleet_of_four_with_the_filter_and_every_interface() {
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/mixed3.toml"
    ))
    .unwrap();
    let mut text = base
        .replace("duration = 200.0", "duration = 20.0")
        .replace("control_period = 0.001", "control_period = 0.01")
        .replace("settling_time = 40.0", "settling_time = 12.0")
        .replace("max_position_error = 0.02", "max_position_error = 0.05")
        .replacen(
            "name = \"car\"",
            "name = \"car\"\nros = { cmd_type = \"ackermann_drive_stamped\" }",
            1,
        )
        .replacen(
            "name = \"d1\"",
            "name = \"d1\"\nros = { namespace = \"/bot1\", cmd_topic = \"diff_drive_controller/cmd_vel\", odom_topic = \"diff_drive_controller/odom\" }",
            1,
        )
        .replacen(
            "name = \"d2\"",
            "name = \"d2\"\nros = { pose_source = \"pose\" }",
            1,
        );
    text.push_str(
        r#"
[[robots]]
name = "t"
kind = "tricycle"
pose = [-1.6, 0.0, 0.0]
offset = [-1.6, 0.0]
wheelbase = 0.3
point_offset = 0.4
max_steering_angle = 0.6
max_steering_rate = 2.0
wheel_radius = 0.05
voltage_limit = 12.0
radius = 0.25
drive = { k = 2.0, h = 0.02, T = 0.1 }
steering = { k = 0.5, h = 0.01, T = 0.05 }
ros = { pose_source = "odom_in_world", world_frame = "map" }

[safety]
enabled = true
"#,
    );
    let dir = tempfile::tempdir().unwrap();
    let scn = dir.path().join("fleet4.toml");
    std::fs::write(&scn, &text).unwrap();
    let scn = scn.to_str().unwrap().to_string();
    let out = dir.path().join("fleet");
    let port = free_port();
    let formation = Proc::spawn(
        "formation",
        &[
            "formation",
            &scn,
            "--start-timeout",
            "30",
            "--listen",
            &ep(port),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let e = ep(port);
    let robot = |name: &'static str, extra: &[&str]| {
        let mut a = vec![
            "sim-robot",
            "--scenario",
            &scn,
            "--name",
            name,
            "--connect",
            &e,
            "--duration",
            "60",
        ];
        a.extend_from_slice(extra);
        Proc::spawn(name, &a)
    };
    let _car = robot("car", &[]);
    let _d1 = robot("d1", &[]);
    let _d2 = robot("d2", &["--publish-pose"]);
    let _t = robot("t", &["--odom-origin", "world"]);
    // Once the fleet runs: twenty kinds of malformed pose on d2's PoseStamped topic, a pose
    // in the wrong frame, and odometry of the tricycle in its own frame where the world
    // frame is expected. All dropped and counted; the fleet goes on.
    std::thread::sleep(Duration::from_secs(6));
    let hostile = raw_session(&ep(port));
    let pose_key = topic_keyexpr::<PoseStamped>(0, "/d2/pose").unwrap();
    let hp = common::blocking_publisher(&hostile, pose_key);
    let far = PoseStamped {
        header: Header {
            stamp: Time::default(),
            frame_id: "d2/odom".into(),
        },
        pose: tandem_ros::wire::msg::Pose::default(),
    };
    for (_, b) in hostile_payloads(&far.to_cdr()) {
        hp.put(b).wait().unwrap();
        std::thread::sleep(Duration::from_millis(30));
    }
    hp.put(far.to_cdr()).wait().unwrap();
    let tp = common::blocking_publisher(&hostile, topic_keyexpr::<Odometry>(0, "/t/odom").unwrap());
    let wrong = tandem_ros::robot_node::odometry_in(
        "t/odom",
        "t/base_link",
        &tandem_robot::kinematics::Pose {
            x: 0.0,
            y: 0.0,
            phi: 0.0,
        },
        &tandem_robot::actuator::ActuatorSample::default(),
        Time::default(),
    );
    tp.put(wrong.to_cdr()).wait().unwrap();
    let (code, stdout, stderr) = formation.wait(Duration::from_secs(90));
    assert_eq!(code, Some(0), "stdout {stdout}\nstderr {stderr}");
    for want in [
        "formation: car: publishes 0/car/cmd_vel/ackermann_msgs::msg::dds_::AckermannDriveStamped_/RIHS01_",
        "formation: d1: publishes 0/bot1/diff_drive_controller/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/RIHS01_",
        "subscribes 0/bot1/diff_drive_controller/odom/nav_msgs::msg::dds_::Odometry_/",
        "0/d2/pose/geometry_msgs::msg::dds_::PoseStamped_/",
    ] {
        assert!(stderr.contains(want), "missing '{want}':\n{stderr}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let live: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("live.json")).unwrap()).unwrap();
    assert_eq!(summary["collision"], false, "{summary}");
    assert_eq!(
        live["measurements_dropped"],
        serde_json::json!([0, 0, 21, 1]),
        "{live}"
    );
    assert!(
        stderr.contains("frame_id 'd2/odom' is not the world frame 'world' (pose_source = pose)")
            && stderr.contains(
                "frame_id 't/odom' is not the world frame 'map' (pose_source = odom_in_world)"
            ),
        "{stderr}"
    );
    assert!(live["stale_fraction"].as_f64().unwrap() <= 0.01, "{live}");
    // Every robot reached and held its slot: were the start poses or frames wrong, a robot
    // would track a point metres away.
    for r in summary["robots"].as_array().unwrap() {
        let e = r["max_abs_after_settling"].as_f64().unwrap();
        assert!(e < 0.05, "{}: {e} m\n{stdout}", r["name"]);
    }
    assert_eq!(summary["verdict"], "pass", "{stdout}");
    assert!(
        summary["safety_active_fraction"].as_f64().is_some(),
        "{summary}"
    );
}

/// A panic (here injected by the test hook `TANDEM_ROS_TEST_PANIC_AFTER`) still stops the
/// fleet: the panic hook sends zero commands to every robot, prints one line, exits 2.
#[test]
fn a_panic_sends_zero_commands_and_exits_2() {
    let port = free_port();
    let dir = tempfile::tempdir().unwrap();
    let formation = Proc::spawn_env(
        "formation",
        &[
            "formation",
            "--set",
            "simulation.control_period=0.01",
            "--duration",
            "60",
            "--start-timeout",
            "20",
            "--listen",
            &ep(port),
            "--out",
            dir.path().join("p").to_str().unwrap(),
        ],
        &[("TANDEM_ROS_TEST_PANIC_AFTER", "7")],
    );
    let opts = SessionOptions {
        connect: vec![ep(port)],
        listen: vec!["tcp/127.0.0.1:0".into()],
        ..Default::default()
    };
    let mut mon = RosNode::new(opts.open().unwrap(), &opts, "monitor").unwrap();
    let log: Arc<Mutex<Vec<(usize, f64, f64)>>> = Arc::default();
    let mut subs = Vec::new();
    for (i, topic) in ["/r1/cmd_vel", "/r2/cmd_vel"].iter().enumerate() {
        let l = Arc::clone(&log);
        subs.push(
            mon.subscribe::<TwistStamped, _>(topic, move |r| {
                if let Ok(m) = r {
                    let t = m.message.twist;
                    l.lock().unwrap().push((i, t.linear.x, t.angular.z));
                }
            })
            .unwrap(),
        );
    }
    let e = ep(port);
    let _r1 = Proc::spawn(
        "r1",
        &[
            "sim-robot",
            "--name",
            "r1",
            "--connect",
            &e,
            "--duration",
            "40",
        ],
    );
    let _r2 = Proc::spawn(
        "r2",
        &[
            "sim-robot",
            "--name",
            "r2",
            "--connect",
            &e,
            "--duration",
            "40",
        ],
    );
    let (code, stdout, stderr) = formation.wait(Duration::from_secs(40));
    assert_eq!(code, Some(2), "{stdout}\n{stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(errors.len(), 1, "{stderr}");
    assert!(
        errors[0].contains("internal error") && errors[0].contains("zero commands sent"),
        "{stderr}"
    );
    std::thread::sleep(Duration::from_millis(300));
    let l = log.lock().unwrap();
    assert!(
        l.iter().filter(|c| c.1 != 0.0).count() > 50,
        "the formation never ran"
    );
    for i in 0..2 {
        let last = l.iter().rev().find(|c| c.0 == i).unwrap();
        assert_eq!(
            (last.1, last.2),
            (0.0, 0.0),
            "robot {}: last command {last:?}",
            i + 1
        );
    }
}
