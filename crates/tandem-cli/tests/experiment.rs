//! `tandem identify DIR --experiment` and the multi-wheel `tandem tune --from` on an
//! experiment directory as `tandem-ros experiment` writes it: `rosbag/` (commands as
//! `std_msgs/msg/Float64MultiArray`, joint states as `sensor_msgs/msg/JointState`) and
//! `experiment.json`. The bag is written here with tandem-bag's writer and CDR bytes
//! encoded by hand in this file (not by tandem-ros's codec); the wheel speeds come from
//! tandem-plant's exact-delay simulator of two known plants (not the estimator's model),
//! with seeded Gaussian noise.

use std::path::Path;

use assert_cmd::Command;
use serde_json::Value;
use tandem_plant::noise::SplitMix64;
use tandem_plant::sim::DelayedFopdt;
use tandem_plant::Fopdt;

const SEP: &str =
    "================================================================================\n";
const CMD_TOPIC: &str = "/r1/forward_command_controller/commands";
const JS_TOPIC: &str = "/r1/joint_states";
/// The true plants: left, right (joint order); joint states list them right, left.
const TRUTH: [(f64, f64, f64); 2] = [(1.1257, 0.0954, 0.0333), (1.0646, 0.084, 0.056)];

/// Little-endian plain CDR, aligned from the byte after the header.
struct Cdr(Vec<u8>);
impl Cdr {
    fn new() -> Self {
        Self(vec![0, 1, 0, 0])
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for x in v {
            self.align(8);
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
}

fn commands(u: &[f64]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.u32(0); // layout.dim: none
    c.u32(0); // layout.data_offset
    c.f64s(u);
    c.0
}

fn joint_state(t_ns: u64, names: &[&str], pos: &[f64], vel: &[f64]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.u32((t_ns / 1_000_000_000) as u32);
    c.u32((t_ns % 1_000_000_000) as u32);
    c.string("r1/base_link");
    c.u32(names.len() as u32);
    for n in names {
        c.string(n);
    }
    c.f64s(pos);
    c.f64s(vel);
    c.f64s(&[]);
    c.0
}

/// The experiment record as tandem-ros writes it (one wheel at a time, a PRBS).
fn record(start_ns: u64, aborted: Option<&str>) -> Value {
    serde_json::json!({
        "schema": "tandem.experiment/1",
        "robot": "r1",
        "commands_topic": CMD_TOPIC,
        "joint_states_topic": JS_TOPIC,
        "joints": ["r1_left_wheel_joint", "r1_right_wheel_joint"],
        "joint_state_index": [1, 0],
        "plan": {
            "excitation": {
                "waveform": {"kind": "prbs", "bit_period": 0.05, "order": 6},
                "level": 0.0, "amplitude": 4.0, "duration": 3.15, "settle": 0.5
            },
            "joints": 2,
            "wheels": "one_at_a_time"
        },
        "max_command": 12.0, "voltage_limit": 12.0, "max_joint_speed": 30.0, "rate_hz": 100.0,
        "measurement": "velocity",
        "start_ns": start_ns,
        "commands_sent": 0, "joint_states_received": 0, "joint_states_dropped": 0,
        "recording_lost": 0,
        "aborted": aborted,
    })
}

/// A maximal-length sequence of order 6 (x^6 + x^5 + 1), ±1, independent of tandem-ident's.
fn mls6() -> Vec<f64> {
    let mut s: u32 = 0x3f;
    (0..63)
        .map(|_| {
            let out = s & 1;
            let fb = (s ^ (s >> 1)) & 1;
            s = (s >> 1) | (fb << 5);
            if out == 1 {
                1.0
            } else {
                -1.0
            }
        })
        .collect()
}

/// Write the experiment directory `dir`: 100 Hz commands and joint states, each wheel's
/// PRBS in its turn, the speeds simulated at 1 ms.
fn write_experiment(dir: &Path, seed: u64, with_topics: bool) {
    std::fs::create_dir(dir).unwrap();
    let start_ns: u64 = 1_800_000_000_000_000_000;
    let mut w = tandem_bag::BagWriter::create(&dir.join("rosbag"), "jazzy", 1 << 30).unwrap();
    let (cmd_name, js_name) = if with_topics {
        (CMD_TOPIC, JS_TOPIC)
    } else {
        (
            "/r2/forward_command_controller/commands",
            "/r2/joint_states",
        )
    };
    let cmd = w
        .add_topic(
            cmd_name,
            "std_msgs/msg/Float64MultiArray",
            &format!("MultiArrayLayout layout\nfloat64[] data\n{SEP}MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n{SEP}MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n"),
            "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
        )
        .unwrap();
    let js = w
        .add_topic(
            js_name,
            "sensor_msgs/msg/JointState",
            &format!("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n{SEP}MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n{SEP}MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"),
            "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
        )
        .unwrap();
    let mut plants: Vec<DelayedFopdt> = TRUTH
        .iter()
        .map(|&(k, h, t)| DelayedFopdt::new(&Fopdt::new(k, h, t).unwrap(), 1e-3, 0.0, 0.0).unwrap())
        .collect();
    let bits = mls6();
    let mut rng = SplitMix64::new(seed);
    // Per wheel: 0.5 s settle, 63 bits of 50 ms, 0.5 s settle = 4.15 s.
    let turn = 4.15;
    let n_ms = (2.0 * turn * 1000.0) as u64;
    let mut u = [0.0f64; 2];
    let mut pos = [0.0f64; 2];
    for k in 0..n_ms {
        let t = k as f64 * 1e-3;
        if k % 10 == 0 {
            // A joint state of the state now, and the command applied from now, both logged
            // now (the hold takes a command at or before a sample's time).
            let t_ns = start_ns + k * 1_000_000;
            let y: Vec<f64> = plants
                .iter()
                .map(|p| p.output() + 0.02 * rng.normal())
                .collect();
            w.write(
                js,
                t_ns,
                &joint_state(
                    t_ns,
                    &["r1_right_wheel_joint", "r1_left_wheel_joint"],
                    &[pos[1], pos[0]],
                    &[y[1], y[0]],
                ),
            )
            .unwrap();
            for (j, uj) in u.iter_mut().enumerate() {
                let tau = t - j as f64 * turn - 0.5;
                *uj = if (0.0..3.15).contains(&tau) {
                    4.0 * bits[((tau / 0.05) as usize).min(62)]
                } else {
                    0.0
                };
            }
            w.write(cmd, t_ns, &commands(&u)).unwrap();
        }
        for j in 0..2 {
            let y0 = plants[j].output();
            let y1 = plants[j].step(u[j]);
            pos[j] += 0.5e-3 * (y0 + y1);
        }
    }
    w.finish().unwrap();
    let text = serde_json::to_string_pretty(&record(start_ns, None)).unwrap();
    std::fs::write(dir.join("experiment.json"), text).unwrap();
}

fn tandem(args: &[&str]) -> assert_cmd::assert::Assert {
    Command::cargo_bin("tandem").unwrap().args(args).assert()
}

#[test]
fn identify_experiment_reports_every_wheel_and_tune_exports_them_all() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("exp");
    write_experiment(&dir, 3, true);
    let d = dir.to_str().unwrap();
    let out = tandem(&["identify", d, "--experiment", "--json"]).success();
    let v: Value = serde_json::from_slice(&out.get_output().stdout).unwrap();
    assert_eq!(v["schema"], "tandem.experiment-identification/1");
    assert_eq!(v["robot"], "r1");
    let wheels = v["wheels"].as_array().unwrap();
    assert_eq!(wheels.len(), 2);
    for (w, (joint, (k, h, t))) in wheels.iter().zip(
        ["r1_left_wheel_joint", "r1_right_wheel_joint"]
            .iter()
            .zip(TRUTH),
    ) {
        assert_eq!(w["joint"], *joint);
        let id = &w["identification"];
        assert_eq!(id["schema"], "tandem.identification/1");
        let p = &id["plant"];
        // Each estimate within 4 of its standard errors of the truth, and close to it.
        for (name, truth, rel) in [("k", k, 0.02), ("h", h, 0.03), ("T", t, 0.1)] {
            let est = p[name].as_f64().unwrap();
            let se = id["std_errors"][name].as_f64().unwrap();
            assert!(
                (est - truth).abs() <= 4.0 * se,
                "{joint}: {name} {est} ± {se} vs {truth}"
            );
            assert!(
                (est / truth - 1.0).abs() < rel,
                "{joint}: {name} {est} vs {truth}"
            );
        }
        assert!(id["ci95"]["k"].is_array(), "{id}");
        assert!(w["output"].as_str().unwrap().starts_with(JS_TOPIC));
    }
    // The joint states list the right wheel first: the left wheel reads velocity[1].
    assert_eq!(wheels[0]["output"], format!("{JS_TOPIC}:velocity[1]"));

    let ident = tmp.path().join("ident.json");
    std::fs::write(&ident, &out.get_output().stdout).unwrap();
    let i = ident.to_str().unwrap();
    let header = tandem(&[
        "tune",
        "--from",
        i,
        "--method",
        "fastest",
        "--uncertainty",
        "from-ident",
        "--control-period",
        "0.01",
        "--export",
        "c-header",
    ])
    .success();
    let h = String::from_utf8_lossy(&header.get_output().stdout).into_owned();
    for sym in [
        "TANDEM_PI_KP_R1_LEFT_WHEEL_JOINT",
        "TANDEM_PI_KI_R1_RIGHT_WHEEL_JOINT",
        "TANDEM_PI_TS_R1_RIGHT_WHEEL_JOINT",
    ] {
        assert!(h.contains(sym), "{sym} missing:\n{h}");
    }
    // Each wheel designed from its own plant: the two wheels' gains differ.
    let kp = |sym: &str| -> f64 {
        let line = h.lines().find(|l| l.contains(sym)).unwrap();
        let a = line.find('(').unwrap();
        let b = line.find(')').unwrap();
        line[a + 1..b].parse().unwrap()
    };
    assert!(
        (kp("TANDEM_PI_KP_R1_LEFT_WHEEL_JOINT ") - kp("TANDEM_PI_KP_R1_RIGHT_WHEEL_JOINT ")).abs()
            > 1e-3,
        "{h}"
    );
    let yaml = tandem(&[
        "tune",
        "--from",
        i,
        "--method",
        "fastest",
        "--uncertainty",
        "from-ident",
        "--control-period",
        "0.01",
        "--export",
        "ros2-control",
    ])
    .success();
    let y = String::from_utf8_lossy(&yaml.get_output().stdout).into_owned();
    assert!(
        y.contains("r1_left_wheel_joint") && y.contains("r1_right_wheel_joint"),
        "{y}"
    );
}

#[test]
fn experiment_refusals_are_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    // A bag without the experiment's topics: the error names the topic and what the bag has.
    let dir = tmp.path().join("other");
    write_experiment(&dir, 1, false);
    let o = tandem(&["identify", dir.to_str().unwrap(), "--experiment"]).code(2);
    let e = String::from_utf8_lossy(&o.get_output().stderr).into_owned();
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(
        e.contains(CMD_TOPIC) && e.contains("/r2/joint_states"),
        "{e}"
    );
    // Topic flags with --experiment.
    let o = tandem(&[
        "identify",
        dir.to_str().unwrap(),
        "--experiment",
        "--input",
        "/a:data",
    ])
    .code(2);
    let e = String::from_utf8_lossy(&o.get_output().stderr).into_owned();
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(e.contains("--experiment") && e.contains("--input"), "{e}");
    // A directory without experiment.json.
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let o = tandem(&["identify", empty.to_str().unwrap(), "--experiment"]).code(2);
    let e = String::from_utf8_lossy(&o.get_output().stderr).into_owned();
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(e.contains("experiment.json"), "{e}");
}

#[test]
fn a_from_fifo_is_read_once() {
    // tune tells one wheel's identification from an experiment's by reading the file once:
    // a FIFO (`--from <(tandem identify ...)`) holds its text only once.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("exp");
    write_experiment(&dir, 2, true);
    let out = tandem(&["identify", dir.to_str().unwrap(), "--experiment", "--json"]).success();
    let v: Value = serde_json::from_slice(&out.get_output().stdout).unwrap();
    // One wheel's identification, as `tandem identify BAG --json` writes it.
    let one = serde_json::to_string(&v["wheels"][0]["identification"]).unwrap();
    let fifo = tmp.path().join("ident.fifo");
    let ok = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!("skipped: mkfifo is not available");
        return;
    }
    let f = fifo.clone();
    let writer = std::thread::spawn(move || std::fs::write(f, one).unwrap());
    Command::cargo_bin("tandem")
        .unwrap()
        .args([
            "tune",
            "--from",
            fifo.to_str().unwrap(),
            "--method",
            "fastest",
            "--uncertainty",
            "from-ident",
            "--control-period",
            "0.01",
            "--export",
            "c-header",
        ])
        .timeout(std::time::Duration::from_secs(60))
        .assert()
        .success()
        .stdout(predicates::str::contains("#define TANDEM_PI_KP ("));
    writer.join().unwrap();
}
