//! Latency over loopback, across processes (`cargo bench -p tandem-ros --bench latency`, or
//! `cargo test -p tandem-ros --bench latency` for a quicker build):
//!
//! 1. **Command-to-odometry round trip:** a `sim-robot` with the ideal inner loop (wheel
//!    speeds equal their references at the next 1 ms step) publishing odometry every step;
//!    this process publishes a Twist with a new speed and times the first odometry that
//!    reports it: transport there, at most one 1 ms step, transport back.
//! 2. **Formation loop jitter:** two `sim-robot`s and a `formation` node at a 10 ms control
//!    period for 15 s; the lateness of each loop wake-up after its deadline, from the node's
//!    `live.json` (target: p99 below 1 ms). Twice: with `--rt-priority 0` (normal
//!    scheduling) and with the default `SCHED_FIFO` 50, which needs the privilege (root or
//!    `CAP_SYS_NICE`); `live.json` says which the loop got.
//!
//! Bounded: 200 round trips of at most 1 s each, and two 15 s formation runs.

use std::net::TcpListener;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use tandem_ros::session::{RosNode, SessionOptions};
use tandem_ros::wire::msg::{Odometry, Twist, Vector3};

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("free port")
}

fn spawn(args: &[&str]) -> Kill {
    Kill(
        Command::new(env!("CARGO_BIN_EXE_tandem-ros"))
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn tandem-ros"),
    )
}

fn quantiles(v: &mut [f64]) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[(((v.len() - 1) as f64) * p).round() as usize];
    (q(0.5), q(0.99), v[v.len() - 1])
}

fn round_trip() {
    let ep = format!("tcp/127.0.0.1:{}", port());
    let _robot = spawn(&[
        "sim-robot",
        "--name",
        "r1",
        "--set",
        "simulation.inner_loop=\"ideal\"",
        "--odom-rate",
        "1000",
        "--cmd-type",
        "twist",
        "--listen",
        &ep,
        "--duration",
        "60",
    ]);
    let opts = SessionOptions {
        connect: vec![ep],
        listen: vec!["tcp/127.0.0.1:0".into()],
        ..Default::default()
    };
    let mut node = RosNode::new(opts.open().expect("session"), &opts, "bench").expect("node");
    let cmd = node.publisher::<Twist>("/r1/cmd_vel").expect("publisher");
    let (tx, rx) = mpsc::channel::<(Instant, f64)>();
    let _sub = node
        .subscribe::<Odometry, _>("/r1/odom", move |r| {
            if let Ok(m) = r {
                let _ = tx.send((Instant::now(), m.message.twist.twist.linear.x));
            }
        })
        .expect("subscription");
    // Wait (bounded) for the robot.
    let t0 = Instant::now();
    while rx.recv_timeout(Duration::from_millis(100)).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "no odometry from sim-robot"
        );
    }
    let mut rtt = Vec::new();
    for k in 0..220 {
        let v = 0.1 + 0.001 * f64::from(k % 50);
        while rx.try_recv().is_ok() {}
        let sent = Instant::now();
        cmd.publish(&Twist {
            linear: Vector3 {
                x: v,
                y: 0.0,
                z: 0.0,
            },
            angular: Vector3::default(),
        })
        .expect("publish");
        let limit = sent + Duration::from_secs(1);
        while let Ok((at, got)) = rx.recv_timeout(limit.saturating_duration_since(Instant::now())) {
            if (got - v).abs() < 1e-12 {
                if k >= 20 {
                    rtt.push(at.duration_since(sent).as_secs_f64());
                }
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let n = rtt.len();
    let (p50, p99, max) = quantiles(&mut rtt);
    println!(
        "command-to-odometry round trip over loopback ({n} of 200, ideal wheels, odometry every 1 ms step): p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        p50 * 1e3,
        p99 * 1e3,
        max * 1e3
    );
}

fn jitter(rt_priority: &str) {
    let ep = format!("tcp/127.0.0.1:{}", port());
    let dir = std::env::temp_dir().join(format!("tandem-ros-bench-{}", std::process::id()));
    let out = dir.join("live");
    let formation = Command::new(env!("CARGO_BIN_EXE_tandem-ros"))
        .args([
            "formation",
            "--set",
            "simulation.control_period=0.01",
            "--duration",
            "15",
            "--rt-priority",
            rt_priority,
            "--listen",
            &ep,
            "--out",
            out.to_str().expect("utf-8 path"),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn formation");
    let mut formation = Kill(formation);
    let _r1 = spawn(&[
        "sim-robot",
        "--name",
        "r1",
        "--connect",
        &ep,
        "--duration",
        "60",
    ]);
    let _r2 = spawn(&[
        "sim-robot",
        "--name",
        "r2",
        "--connect",
        &ep,
        "--duration",
        "60",
    ]);
    let t0 = Instant::now();
    while formation.0.try_wait().expect("wait").is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "formation did not finish"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let live: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("live.json")).expect("live.json"))
            .expect("json");
    let j = &live["jitter"];
    let ms = |k: &str| j[k].as_f64().unwrap_or(f64::NAN) * 1e3;
    println!(
        "formation loop jitter at a 10 ms period ({} wake-ups, {}): p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms (target p99 < 1 ms: {})",
        j["samples"],
        live["scheduling"].as_str().unwrap_or("?"),
        ms("p50_s"),
        ms("p99_s"),
        ms("max_s"),
        if ms("p99_s") < 1.0 { "met" } else { "NOT met" }
    );
    let _ = std::fs::remove_dir_all(dir);
}

fn main() {
    round_trip();
    // Normal scheduling first, then the default SCHED_FIFO 50 (where the system grants it).
    jitter("0");
    jitter("50");
}
