//! End to end across processes on loopback: two `sim-robot` processes and one `formation`
//! node run the paper's scenario for about 20 s; the errors converge and nothing collides.
//! Then one robot is killed: every command to every robot must be zero within the odometry
//! timeout, and the surviving robot must stop.

mod common;

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{ep, free_port, Proc};
use tandem_ros::session::{RosNode, SessionOptions};
use tandem_ros::wire::msg::{Odometry, Twist};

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
    let mut r1 = robot("r1");
    let mut r2 = robot("r2");

    // A monitor on the same bus records every command and r1's odometry.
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
            mon.subscribe::<Twist, _>(topic, move |r| {
                let m = r.expect("commands decode").message;
                l.lock()
                    .unwrap()
                    .push((Instant::now(), m.linear.x, m.angular.z));
            })
            .unwrap(),
        );
    }
    let l = Arc::clone(&logs[2]);
    subs.push(
        mon.subscribe::<Odometry, _>("/r1/odom", move |r| {
            let m = r.expect("odometry decodes").message;
            l.lock().unwrap().push((
                Instant::now(),
                m.twist.twist.linear.x,
                m.twist.twist.angular.z,
            ));
        })
        .unwrap(),
    );

    // Let the formation run ~20 s of its 24 s (bounded wait for it to start).
    let t0 = Instant::now();
    while logs[0].lock().unwrap().iter().all(|c| c.1 == 0.0) {
        assert!(
            t0.elapsed() < Duration::from_secs(25),
            "the formation never commanded r1"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(20));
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
    let live: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("live.json")).unwrap()).unwrap();
    assert!(live["stale_periods"].as_u64().unwrap() > 100, "{live}");
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert_eq!(header, tandem_run::timeseries_header(2).join(","));
    assert!(csv.lines().count() > 1500, "{} rows", csv.lines().count());
    assert!(out.join("report.html").exists());
}

#[test]
fn sigint_sends_zero_commands_and_still_writes_the_outputs() {
    let port = free_port();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("int");
    let formation = Proc::spawn(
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
            out.to_str().unwrap(),
        ],
    );
    let _r1 = Proc::spawn(
        "r1",
        &[
            "sim-robot",
            "--name",
            "r1",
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
        .args(["-INT", &pid])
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
