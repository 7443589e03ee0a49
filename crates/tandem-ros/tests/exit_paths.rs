//! The formation node's way out on an error, across processes on loopback: a `formation`
//! node whose output files may not grow past 32 KiB (`RLIMIT_FSIZE`, with `SIGXFSZ`
//! ignored, so a write fails with `EFBIG` as on a full disk) fails about a second into the
//! run, while it commands two moving `sim-robot`s. It must exit 2 with one line that says
//! why, and the last command each robot receives must be zero (the robots would otherwise
//! keep the last speed until their own command timeout). The other ways out (a lost robot,
//! SIGINT and SIGTERM, a panic, the end of the run) are tested in `formation_live`.

mod common;

use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{ep, free_port, Proc};
use tandem_ros::session::{RosNode, SessionOptions};
use tandem_ros::wire::msg::TwistStamped;

/// Largest file the failing node may write \[bytes\]: its CSV writer's first 64 KiB flush
/// fails, after about 130 control periods.
const FILE_LIMIT: u64 = 32 * 1024;

#[test]
fn an_error_mid_run_sends_zero_commands_and_exits_2_with_one_line() {
    let port = free_port();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("live");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tandem-ros"));
    cmd.args([
        "formation",
        "--set",
        "simulation.control_period=0.01",
        "--duration",
        "30",
        "--start-timeout",
        "20",
        "--listen",
        &ep(port),
        "--out",
        out.to_str().unwrap(),
    ])
    .env_remove("ZENOH_SESSION_CONFIG_URI")
    .env_remove("ZENOH_ROUTER_CHECK_ATTEMPTS")
    .stdin(Stdio::null())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    // SAFETY: between fork and exec the closure only calls setrlimit and signal, both
    // async-signal-safe, on values on its own stack.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: FILE_LIMIT,
                rlim_max: FILE_LIMIT,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            Ok(())
        });
    }
    let formation = Proc(Some(cmd.spawn().expect("spawn formation")), "formation");

    // An independent monitor of every command to the two robots.
    let opts = SessionOptions {
        connect: vec![ep(port)],
        listen: vec!["tcp/127.0.0.1:0".into()],
        ..Default::default()
    };
    let mut mon = RosNode::new(opts.open().unwrap(), &opts, "monitor").unwrap();
    type Log = Arc<Mutex<Vec<(Instant, f64, f64)>>>;
    let logs: [Log; 2] = Default::default();
    let mut subs = Vec::new();
    for (i, topic) in ["/r1/cmd_vel", "/r2/cmd_vel"].iter().enumerate() {
        let l = Arc::clone(&logs[i]);
        subs.push(
            mon.subscribe::<TwistStamped, _>(topic, move |r| {
                if let Ok(m) = r {
                    let m = m.message;
                    l.lock()
                        .unwrap()
                        .push((Instant::now(), m.twist.linear.x, m.twist.angular.z));
                }
            })
            .unwrap(),
        );
    }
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
                "60",
            ],
        )
    };
    let _r1 = robot("r1");
    let _r2 = robot("r2");

    let (code, stdout, stderr) = formation.wait(Duration::from_secs(60));
    let exited = Instant::now();
    // Commands still in flight arrive within milliseconds.
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(code, Some(2), "stdout {stdout}\nstderr {stderr}");
    let last_line = stderr.lines().last().unwrap_or_default();
    assert!(
        last_line.starts_with("error: ") && last_line.contains("timeseries.csv"),
        "{stderr}"
    );
    assert!(
        !stderr.contains(".cargo/registry") && !stderr.contains("panicked"),
        "{stderr}"
    );
    for (i, l) in logs.iter().enumerate() {
        let l = l.lock().unwrap();
        let moving = l.iter().filter(|c| c.1.abs() > 1e-3).count();
        assert!(
            moving > 20,
            "robot {}: {moving} non-zero commands before the error",
            i + 1
        );
        let last = l.last().expect("commands");
        assert!(
            last.1 == 0.0 && last.2 == 0.0,
            "robot {}: the last command was ({}, {}), not zero",
            i + 1,
            last.1,
            last.2
        );
        assert!(last.0 <= exited + Duration::from_millis(500));
    }
    // The output directory was not left half-written.
    assert!(!out.exists());
}
