//! The identification experiment across processes on loopback, in peer mode: a
//! `sim-robot --ros2-control` process and a `tandem-ros experiment` process. The bag it
//! writes is read back by tandem-bag's reader, each wheel identified by tandem-ident; and
//! every refusal of the experiment is one line and a non-zero exit.

mod common;

use std::time::Duration;

use common::{ep, free_port, run, Proc};
use tandem_bag::{Limits, SeriesSpec, TimeSource};
use tandem_ident::experiment::{ExperimentRecord, ExperimentSchema, Measure};
use tandem_ident::{identify, Dataset, IdentOptions};

/// One live test at a time in this binary: each runs real-time loops in two or three
/// processes (a robot, an experiment or autotune, a client), and two of them sharing the two
/// cores of a CI machine disturb each other's loops (measured: every verification of three
/// disturbed when the two autotune tests overlapped).
static LIVE: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn live() -> std::sync::MutexGuard<'static, ()> {
    LIVE.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn sim_robot(port: u16, extra: &[&str]) -> Proc {
    let e = ep(port);
    let mut args = vec![
        "sim-robot",
        "--name",
        "r1",
        "--ros2-control",
        "--peer",
        "--listen",
        &e,
        "--duration",
        "60",
    ];
    args.extend_from_slice(extra);
    Proc::spawn("sim-robot", &args)
}

fn read_record(dir: &std::path::Path) -> ExperimentRecord {
    let text = std::fs::read_to_string(dir.join("experiment.json")).unwrap();
    tandem_json::from_report::<ExperimentRecord, ExperimentSchema>(&text).unwrap()
}

#[test]
fn experiment_records_a_bag_that_identifies_both_wheels() {
    let _live = live();
    let port = free_port();
    let mut robot = sim_robot(port, &["--velocity-noise", "0.02"]);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let e = ep(port);
    let (code, stdout, stderr) = run(
        &[
            "experiment",
            "--robot",
            "r1",
            "--signal",
            "prbs",
            "--level",
            "1",
            "--amplitude",
            "4",
            "--duration",
            "4",
            "--settle",
            "0.5",
            "--peer",
            "--connect",
            &e,
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    robot.kill();
    assert_eq!(code, Some(0), "stdout: {stdout}\nstderr: {stderr}");
    let rec = read_record(&out);
    assert_eq!(rec.aborted, None);
    assert_eq!(
        rec.joints,
        vec!["r1_left_wheel_joint", "r1_right_wheel_joint"]
    );
    assert_eq!(rec.measurement, Measure::Velocity);
    assert_eq!(
        rec.commands_topic,
        "/r1/forward_command_controller/commands"
    );
    // 9 s of plan at 100 Hz (two wheels of 0.5 + 4 + 0.5 s), then hold and zeros.
    assert!(rec.commands_sent > 850, "{rec:?}");
    assert!(rec.joint_states_received > 800, "{rec:?}");
    let bag = out.join("rosbag");
    assert!(bag.join("metadata.yaml").is_file());
    let truth = [(1.1257, 0.0954, 0.0333), (1.0646, 0.084, 0.056)];
    for (j, &(k, h, tc)) in truth.iter().enumerate() {
        let input = SeriesSpec::parse(&format!("{}:data[{j}]", rec.commands_topic)).unwrap();
        let output = SeriesSpec::parse(&format!(
            "{}:velocity[{}]",
            rec.joint_states_topic, rec.joint_state_index[j]
        ))
        .unwrap();
        let s = tandem_bag::read_series(&bag, &input, &output, TimeSource::Log, &Limits::default())
            .unwrap();
        // The commands go out on the experiment's clock, the joint states on the robot's:
        // the hold shows each command at the next joint state, within one 10 ms period.
        assert!((0.0..0.0101).contains(&s.input_lag_s), "{}", s.input_lag_s);
        // Every command within the cap; the last one recorded is zero.
        assert!(s.input.iter().all(|u| u.abs() <= 5.0 + 1e-12));
        let (t, u, y) = rec
            .wheel_record(j, s.first_ns, &s.time, &s.input, &s.output)
            .unwrap();
        let data = Dataset::new(t, u, y, "live").unwrap();
        let id = identify(&data, &IdentOptions::default(), |_, _| {}).unwrap();
        eprintln!(
            "wheel {j}: {:?}, ci95 {:?}, lag {}",
            id.plant, id.ci95, s.input_lag_s
        );
        // As `identify --experiment` does: the hold's lag added back to h.
        let id_h = id.plant.h() + s.input_lag_s;
        // The live path adds the transport's and the scheduler's delays (a few ms on a
        // loaded machine) to the plant's: h from 2 ms short to 8 ms long (measured idle:
        // +0.3 to +1.2 ms), k within 5 %, T within 25 %.
        assert!(
            (id.plant.k() / k - 1.0).abs() < 0.05,
            "wheel {j}: {:?}",
            id.plant
        );
        assert!(
            (-0.002..0.008).contains(&(id_h - h)),
            "wheel {j}: {:?}",
            id.plant
        );
        assert!(
            (id.plant.t() / tc - 1.0).abs() < 0.25,
            "wheel {j}: {:?}",
            id.plant
        );
    }
}

#[test]
fn a_controller_of_another_name_carries_its_commands_and_the_record_says_so() {
    let _live = live();
    // A forward command controller loaded as `wheel_voltages`: the robot takes it from its
    // scenario's [robots.ros] (a table added under r1), the experiment from its flag.
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("scenario.toml");
    let text = tandem_scenario::DEFAULT_TOML.replacen(
        "[[robots]]\nname = \"r2\"",
        "[robots.ros]\ncontroller = \"wheel_voltages\"\n\n[[robots]]\nname = \"r2\"",
        1,
    );
    assert!(text.contains("wheel_voltages"));
    std::fs::write(&scenario, text).unwrap();
    let port = free_port();
    let mut robot = sim_robot(port, &["--scenario", scenario.to_str().unwrap()]);
    let out = dir.path().join("exp");
    let e = ep(port);
    let (code, stdout, stderr) = run(
        &[
            "experiment",
            "--robot",
            "r1",
            "--controller",
            "wheel_voltages",
            "--signal",
            "step",
            "--amplitude",
            "3",
            "--duration",
            "1",
            "--settle",
            "0.2",
            "--all-wheels",
            "--peer",
            "--connect",
            &e,
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    robot.kill();
    assert_eq!(code, Some(0), "stdout: {stdout}\nstderr: {stderr}");
    let rec = read_record(&out);
    assert_eq!(rec.commands_topic, "/r1/wheel_voltages/commands");
    // The wheels answered the step: the robot heard the commands on that topic.
    let bag = out.join("rosbag");
    let output = SeriesSpec::parse(&format!(
        "{}:velocity[{}]",
        rec.joint_states_topic, rec.joint_state_index[0]
    ))
    .unwrap();
    let input = SeriesSpec::parse(&format!("{}:data[0]", rec.commands_topic)).unwrap();
    let s = tandem_bag::read_series(&bag, &input, &output, TimeSource::Log, &Limits::default())
        .unwrap();
    let fastest = s.output.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    // 3 V into k = 1.1257 (rad/s)/V for 1 s with T = 33 ms: within 5 % of 3.38 rad/s.
    assert!((fastest / (3.0 * 1.1257) - 1.0).abs() < 0.05, "{fastest}");
}

#[test]
fn a_robot_that_stops_publishing_aborts_with_a_valid_bag() {
    let _live = live();
    let port = free_port();
    // The robot lives 4 s: the experiment's joint states stop mid-plan (14 s).
    let e = ep(port);
    let robot = Proc::spawn(
        "sim-robot",
        &[
            "sim-robot",
            "--name",
            "r1",
            "--ros2-control",
            "--peer",
            "--listen",
            &e,
            "--duration",
            "4",
        ],
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let (code, stdout, stderr) = run(
        &[
            "experiment",
            "--robot",
            "r1",
            "--signal",
            "step",
            "--amplitude",
            "2",
            "--duration",
            "5",
            "--peer",
            "--connect",
            &e,
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    drop(robot);
    assert_eq!(code, Some(2), "stdout: {stdout}\nstderr: {stderr}");
    let last = stderr.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("error: experiment aborted: joint_states stopped"),
        "{stderr}"
    );
    let rec = read_record(&out);
    let why = rec.aborted.expect("marked as aborted");
    assert!(why.contains("joint_states stopped"), "{why}");
    // The bag is complete and readable: commands and joint states up to the abort.
    let input = SeriesSpec::parse(&format!("{}:data[0]", rec.commands_topic)).unwrap();
    let output = SeriesSpec::parse(&format!("{}:velocity[0]", rec.joint_states_topic)).unwrap();
    let s = tandem_bag::read_series(
        &out.join("rosbag"),
        &input,
        &output,
        TimeSource::Log,
        &Limits::default(),
    )
    .unwrap();
    assert!(s.time.len() > 50, "{}", s.time.len());
}

#[test]
fn experiment_refusals_are_one_line_and_exit_2() {
    let _live = live();
    let port = free_port();
    let mut robot = sim_robot(port, &[]);
    let e = ep(port);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let o = out.to_str().unwrap();
    let base = |extra: &[&'static str]| -> Vec<String> {
        let mut v: Vec<String> = [
            "experiment",
            "--robot",
            "r1",
            "--peer",
            "--connect",
            &e,
            "--out",
            o,
            "--start-timeout",
            "5",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let cases: [(&[&str], &str); 6] = [
        // Above the scenario's voltage limit of 12 V.
        (
            &["--amplitude", "2", "--max-command", "13"],
            "--max-command",
        ),
        // Level + amplitude beyond the cap.
        (
            &["--amplitude", "5", "--level", "2", "--max-command", "6"],
            "--amplitude",
        ),
        (
            &["--amplitude", "2", "--signal", "sine"],
            "unknown signal 'sine'",
        ),
        (&["--amplitude", "0"], "--amplitude"),
        (
            &["--amplitude", "2", "--max-joint-speed", "-1"],
            "--max-joint-speed",
        ),
        // A joint the robot does not publish: refused before anything is played.
        (
            &["--amplitude", "2", "--joints", "r1_left_wheel_joint,nope"],
            "joint 'nope' is not in the robot's joint_states",
        ),
    ];
    for (extra, want) in cases {
        let args = base(extra);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, _, stderr) = run(&refs, Duration::from_secs(30));
        assert_eq!(code, Some(2), "{extra:?}: {stderr}");
        let lines: Vec<&str> = stderr
            .lines()
            .filter(|l| l.starts_with("error: "))
            .collect();
        assert_eq!(lines.len(), 1, "{extra:?}: {stderr}");
        assert!(lines[0].contains(want), "{extra:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(
            !out.exists(),
            "{extra:?}: a refused experiment wrote {}",
            out.display()
        );
    }
    robot.kill();
}

/// One autotune against a fresh sim-robot started with `robot_extra`: its output directory
/// and autotune.json.
fn autotune_once(
    dir: &std::path::Path,
    robot_extra: &[&str],
) -> (std::path::PathBuf, serde_json::Value) {
    let port = free_port();
    let mut robot = sim_robot(port, robot_extra);
    let out = dir.join("tune");
    let e = ep(port);
    let (code, stdout, stderr) = run(
        &[
            "autotune",
            "--robot",
            "r1",
            "--signal",
            "prbs",
            "--amplitude",
            "4",
            "--duration",
            "4",
            "--settle",
            "0.5",
            "--verify-step",
            "5",
            "--verify-duration",
            "2",
            "--peer",
            "--connect",
            &e,
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(240),
    );
    robot.kill();
    assert_eq!(code, Some(0), "stdout: {stdout}\nstderr: {stderr}");
    let text = std::fs::read_to_string(out.join("autotune.json")).unwrap();
    (out, serde_json::from_str(&text).unwrap())
}

/// Runs of a live autotune test at most (each about 20 s).
const AUTOTUNE_RUNS: usize = 5;

/// [`autotune_once`] until a run's verification ran as designed and `check` holds, at most
/// [`AUTOTUNE_RUNS`] runs.
///
/// A verification whose loop woke late (a joint state skipped, or an update more than half a
/// period after its joint state), or whose joint states came late against their stamps
/// (their spread above one period), says so in its report: another process held both cores.
/// Such a run, or one whose comparison fails, is run again; the test fails when no run
/// passes, printing every run's figures. (On an idle machine the first run passes: one in
/// about eight CI runs measured an undisturbed-looking loop settle 0.13 to 0.2 s late. On
/// 2026-12-20 one CI run had that, then two disturbed runs, and failed at three runs.)
fn autotune_matching(
    dirs: &[tempfile::TempDir],
    robot_extra: &[&str],
    check: impl Fn(&serde_json::Value) -> Result<(), String>,
) -> (std::path::PathBuf, serde_json::Value) {
    let mut why = Vec::new();
    for d in dirs.iter().take(AUTOTUNE_RUNS) {
        let (out, v) = autotune_once(d.path(), robot_extra);
        let l = &v["verification_loop"];
        eprintln!("verification loop: {l}");
        let disturbed = l["skipped_joint_states"].as_u64().unwrap() > 0
            || l["late_updates"].as_u64().unwrap() > 0
            || l["arrival_spread_s"].as_f64().unwrap() > 0.010;
        if disturbed {
            why.push(format!("disturbed: {l}"));
            continue;
        }
        match check(&v) {
            Ok(()) => return (out, v),
            Err(e) => why.push(e),
        }
    }
    panic!(
        "no run of {} passed:\n{}",
        dirs.len().min(AUTOTUNE_RUNS),
        why.join("\n")
    );
}

/// The wheels whose measured step is not within `overshoot_pp` points and 10 % + 20 ms of
/// the prediction for the loop as run (printing every wheel's figures).
fn compare_wheels(v: &serde_json::Value, overshoot_pp: f64) -> Result<(), String> {
    let mut bad = Vec::new();
    for w in v["wheels"].as_array().unwrap() {
        let (pred, meas) = (&w["predicted_loop"], &w["measured"]);
        let op = pred["overshoot_pct"].as_f64().unwrap();
        let om = meas["overshoot_pct"].as_f64().unwrap();
        let tp = pred["settling_time_s"].as_f64().unwrap();
        let Some(tm) = meas["settling_time_s"].as_f64() else {
            bad.push(format!("{}: did not settle: {w}", w["joint"]));
            continue;
        };
        eprintln!(
            "{}: h {:.4}; overshoot {op:.2} % predicted, {om:.2} % measured; settling {tp:.3} s, \
             {tm:.3} s",
            w["joint"],
            w["plant"]["h"].as_f64().unwrap_or(f64::NAN)
        );
        if (om - op).abs() > overshoot_pp || (tm - tp).abs() > 0.1 * tp + 0.02 {
            bad.push(format!("{}: {w}", w["joint"]));
        }
    }
    if bad.is_empty() {
        Ok(())
    } else {
        Err(bad.join("\n"))
    }
}

#[test]
fn autotune_designs_exports_and_verifies_on_the_sim_robot() {
    let _live = live();
    let dirs: Vec<_> = (0..AUTOTUNE_RUNS)
        .map(|_| tempfile::tempdir().unwrap())
        .collect();
    // The measurement noise (0.02 rad/s, white) lifts the measured peak by its largest
    // excursion over ~200 samples: allowed 4 sigma of the 5 rad/s step (1.6 pp) plus 0.5 pp.
    // Settling: within 10 % and two periods (the measured time is quantised to the 10 ms
    // loop). Measured on this machine without noise: 0.00 / 0.00 % vs 0.00 / 0.00 %,
    // 0.329 / 0.328 s vs 0.332 / 0.327 s; with it, 0.93 to 1.33 % measured.
    let noise = 100.0 * 4.0 * 0.02 / 5.0;
    let (out, v) = autotune_matching(&dirs, &["--velocity-noise", "0.02"], |v| {
        compare_wheels(v, noise + 0.5)
    });
    let l = &v["verification_loop"];
    assert_eq!(v["schema"], "tandem.autotune/1");
    assert!(v["verification_aborted"].is_null(), "{v}");
    // The joint states come at the command rate (100 Hz): one PI update per joint state.
    assert_eq!(l["clock"], "joint_states", "{v}");
    let age = l["measurement_age_s"].as_f64().unwrap();
    assert!((0.0..0.005).contains(&age), "{age}");
    let wheels = v["wheels"].as_array().unwrap();
    assert_eq!(wheels.len(), 2);
    for w in wheels {
        // The sampled design keeps the asked 0 % on the digital loop (within the design's
        // slack).
        let od = w["predicted"]["overshoot_pct"].as_f64().unwrap();
        assert!(od <= 0.1, "{w}");
        let spread = w["measured_noise_rad_s"].as_f64().unwrap();
        assert!((0.01..0.04).contains(&spread), "{spread}");
    }
    let yaml = std::fs::read_to_string(out.join("pid_controller.yaml")).unwrap();
    assert!(
        yaml.contains("r1_left_wheel_joint") && yaml.contains("r1_right_wheel_joint"),
        "{yaml}"
    );
    let h = std::fs::read_to_string(out.join("tandem_pi.h")).unwrap();
    assert!(h.contains("TANDEM_PI_KP_R1_LEFT_WHEEL_JOINT"), "{h}");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("<svg") && html.contains("overshoot measured"),
        "html"
    );
    assert!(out
        .join("experiment")
        .join("rosbag")
        .join("metadata.yaml")
        .is_file());
    assert!(out.join("identification.json").is_file());
}

#[test]
fn autotune_from_positions_only_differences_them_and_still_matches_its_prediction() {
    let _live = live();
    // A robot whose joint states carry positions only: the experiment records that, the
    // identification differences the positions (half a sample of delay more in h), and the
    // verification loop differences them as well, so the prediction holds again.
    let dirs: Vec<_> = (0..AUTOTUNE_RUNS)
        .map(|_| tempfile::tempdir().unwrap())
        .collect();
    // No noise: within half a point and 10 % + two periods.
    let (out, v) = autotune_matching(&dirs, &["--positions-only"], |v| compare_wheels(v, 0.5));
    let rec = read_record(&out.join("experiment"));
    assert_eq!(rec.measurement, Measure::PositionDifference);
    assert!(v["verification_aborted"].is_null(), "{v}");
    let truth_h = [0.0954, 0.084];
    for (w, h) in v["wheels"].as_array().unwrap().iter().zip(truth_h) {
        let hi = w["plant"]["h"].as_f64().unwrap();
        // The backward difference is the mean speed over the last 10 ms: about 5 ms late.
        assert!((0.002..0.010).contains(&(hi - h)), "{w}");
    }
}

#[test]
fn ros2_control_sim_robot_drops_bad_commands_clamps_and_keeps_publishing() {
    let _live = live();
    use std::sync::{Arc, Mutex};
    use tandem_ros::wire::msg::{Float64MultiArray, JointState, RosMessage};
    use tandem_ros::wire::rmw::topic_keyexpr;
    use zenoh::Wait;

    let port = free_port();
    let robot = Proc::spawn(
        "sim-robot",
        &[
            "sim-robot",
            "--name",
            "r1",
            "--ros2-control",
            "--listen",
            &ep(port),
            "--duration",
            "8",
            "--joint-states-rate",
            "50",
        ],
    );
    let s = common::raw_session(&ep(port));
    let js_key = topic_keyexpr::<JointState>(0, "/r1/joint_states").unwrap();
    let cmd_key =
        topic_keyexpr::<Float64MultiArray>(0, "/r1/forward_command_controller/commands").unwrap();
    let log: Arc<Mutex<Vec<(std::time::Instant, JointState)>>> = Arc::default();
    let l = Arc::clone(&log);
    let _sub = s
        .declare_subscriber(js_key)
        .callback(move |sample| {
            if let Ok(m) = JointState::from_cdr(&sample.payload().to_bytes()) {
                l.lock().unwrap().push((std::time::Instant::now(), m));
            }
        })
        .wait()
        .unwrap();
    let p = common::blocking_publisher(&s, cmd_key);
    let t0 = std::time::Instant::now();
    while log.lock().unwrap().is_empty() {
        assert!(t0.elapsed() < Duration::from_secs(10), "no joint states");
        std::thread::sleep(Duration::from_millis(50));
    }
    // Malformed: garbage, truncated, a NaN, the wrong length (1 and 3 voltages).
    let valid = Float64MultiArray::flat(vec![1.0, 1.0]).to_cdr();
    let bad: Vec<Vec<u8>> = vec![
        vec![],
        vec![0, 1, 0, 0],
        valid[..valid.len() - 1].to_vec(),
        Float64MultiArray::flat(vec![f64::NAN, 0.0]).to_cdr(),
        Float64MultiArray::flat(vec![1.0]).to_cdr(),
        Float64MultiArray::flat(vec![1.0, 2.0, 3.0]).to_cdr(),
    ];
    for b in &bad {
        p.put(b.clone()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    // Nothing moved: every joint at rest.
    std::thread::sleep(Duration::from_millis(300));
    {
        let l = log.lock().unwrap();
        let last = &l.last().unwrap().1;
        assert_eq!(
            last.name,
            vec!["r1_left_wheel_joint", "r1_right_wheel_joint"]
        );
        assert!(last.velocity.iter().all(|v| *v == 0.0), "{last:?}");
    }
    // 20 V on the left wheel, beyond the 12 V limit: clamped, the wheel turns towards
    // k · 12 V (k = 1.1257) and no faster, held by repeated commands.
    let t1 = std::time::Instant::now();
    while t1.elapsed() < Duration::from_secs(2) {
        p.put(Float64MultiArray::flat(vec![20.0, 0.0]).to_cdr())
            .wait()
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let v = log.lock().unwrap().last().unwrap().1.velocity.clone();
    let top = 1.1257 * 12.0;
    assert!((v[0] - top).abs() < 0.01 * top, "{v:?}");
    assert_eq!(v[1], 0.0);
    let (code, stdout, stderr) = robot.wait(Duration::from_secs(20));
    assert_eq!(code, Some(0), "{stderr}");
    // Six dropped; every 20 V command clamped.
    assert!(stdout.contains("(6 dropped, "), "{stdout}");
    assert!(!stdout.contains(" 0 clamped"), "{stdout}");
    assert!(stderr.contains("dropped"), "{stderr}");
}

#[test]
fn bad_flags_of_the_ros2_control_mode_and_of_autotune_are_one_line() {
    let _live = live();
    let cases: [(&[&str], &str); 6] = [
        (
            &[
                "sim-robot",
                "--name",
                "r1",
                "--ros2-control",
                "--joint-states-rate",
                "0",
            ],
            "--joint-states-rate",
        ),
        (
            &[
                "sim-robot",
                "--name",
                "r1",
                "--ros2-control",
                "--velocity-noise",
                "-1",
            ],
            "--velocity-noise",
        ),
        (
            &[
                "sim-robot",
                "--name",
                "r1",
                "--ros2-control",
                "--encoder-cpr",
                "1",
            ],
            "--encoder-cpr",
        ),
        (
            &[
                "sim-robot",
                "--name",
                "r1",
                "--ros2-control",
                "--joints",
                "a",
            ],
            "--joints",
        ),
        (
            &[
                "autotune",
                "--robot",
                "r1",
                "--amplitude",
                "2",
                "--verify-step",
                "100",
            ],
            "--verify-step",
        ),
        (
            &[
                "autotune",
                "--robot",
                "r1",
                "--amplitude",
                "2",
                "--max-overshoot",
                "-1",
            ],
            "--max-overshoot",
        ),
    ];
    for (args, want) in cases {
        let mut a: Vec<&str> = args.to_vec();
        a.extend(["--peer", "--listen", "tcp/127.0.0.1:0"]);
        let (code, _, stderr) = run(&a, Duration::from_secs(30));
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        let lines: Vec<&str> = stderr
            .lines()
            .filter(|l| l.starts_with("error: "))
            .collect();
        assert_eq!(lines.len(), 1, "{args:?}: {stderr}");
        assert!(lines[0].contains(want), "{args:?}: {stderr}");
    }
}

/// Run an experiment against a live sim-robot with `extra` flags; `interrupt_after`: send
/// SIGINT after that long. Returns the exit code, stderr and the output directory's record
/// with the last command held at the last joint state of each wheel.
fn experiment_until_aborted(
    extra: &[&str],
    interrupt_after: Option<Duration>,
) -> (Option<i32>, String, ExperimentRecord, [f64; 2]) {
    let port = free_port();
    let mut robot = sim_robot(port, &[]);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let e = ep(port);
    let mut args = vec![
        "experiment",
        "--robot",
        "r1",
        "--signal",
        "step",
        "--level",
        "1",
        "--duration",
        "5",
        "--peer",
        "--connect",
        &e,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let x = Proc::spawn("experiment", &args);
    if let Some(after) = interrupt_after {
        std::thread::sleep(after);
        let pid = x.0.as_ref().unwrap().id().to_string();
        let st = std::process::Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap();
        assert!(st.success());
    }
    let (code, _, stderr) = x.wait(Duration::from_secs(60));
    robot.kill();
    let rec = read_record(&out);
    let mut last = [f64::NAN; 2];
    for (j, l) in last.iter_mut().enumerate() {
        let input = SeriesSpec::parse(&format!("{}:data[{j}]", rec.commands_topic)).unwrap();
        let output =
            SeriesSpec::parse(&format!("{}:velocity[{j}]", rec.joint_states_topic)).unwrap();
        let s = tandem_bag::read_series(
            &out.join("rosbag"),
            &input,
            &output,
            TimeSource::Log,
            &Limits::default(),
        )
        .unwrap();
        *l = *s.input.last().unwrap();
    }
    (code, stderr, rec, last)
}

#[test]
fn a_wheel_beyond_the_speed_limit_aborts_and_every_wheel_ends_at_zero() {
    let _live = live();
    // A 5 V step (level 1 + amplitude 4) drives the left wheel towards 5.6 rad/s: beyond
    // the 3 rad/s threshold it aborts, during the first wheel's turn.
    let (code, stderr, rec, last) =
        experiment_until_aborted(&["--amplitude", "4", "--max-joint-speed", "3"], None);
    assert_eq!(code, Some(2), "{stderr}");
    let why = rec.aborted.expect("aborted");
    assert!(
        why.contains("r1_left_wheel_joint") && why.contains("--max-joint-speed 3"),
        "{why}"
    );
    assert_eq!(last, [0.0, 0.0], "the last commands recorded are zero");
    assert!(
        stderr
            .lines()
            .last()
            .unwrap()
            .contains("experiment aborted"),
        "{stderr}"
    );
}

#[test]
fn ctrl_c_aborts_sends_zero_and_leaves_a_valid_bag() {
    let _live = live();
    let (code, stderr, rec, last) =
        experiment_until_aborted(&["--amplitude", "2"], Some(Duration::from_secs(4)));
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(rec.aborted.as_deref(), Some("interrupted (Ctrl-C)"));
    assert_eq!(last, [0.0, 0.0], "the last commands recorded are zero");
    assert!(rec.commands_sent > 50, "{rec:?}");
}

#[test]
fn a_panic_mid_experiment_sends_zero_and_exits_2() {
    let _live = live();
    use std::sync::{Arc, Mutex};
    use tandem_ros::wire::msg::{Float64MultiArray, RosMessage};
    use tandem_ros::wire::rmw::topic_keyexpr;
    use zenoh::Wait;

    let port = free_port();
    let mut robot = sim_robot(port, &[]);
    // The test listens to the commands on its own session.
    let s = common::raw_session(&ep(port));
    let key =
        topic_keyexpr::<Float64MultiArray>(0, "/r1/forward_command_controller/commands").unwrap();
    let log: Arc<Mutex<Vec<Vec<f64>>>> = Arc::default();
    let l = Arc::clone(&log);
    let _sub = s
        .declare_subscriber(key)
        .callback(move |sample| {
            if let Ok(m) = Float64MultiArray::from_cdr(&sample.payload().to_bytes()) {
                l.lock().unwrap().push(m.data);
            }
        })
        .wait()
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let e = ep(port);
    let x = Proc::spawn_env(
        "experiment",
        &[
            "experiment",
            "--robot",
            "r1",
            "--signal",
            "step",
            "--level",
            "1",
            "--amplitude",
            "2",
            "--duration",
            "5",
            "--peer",
            "--connect",
            &e,
            "--out",
            out.to_str().unwrap(),
        ],
        &[("TANDEM_ROS_TEST_PANIC_AFTER", "4")],
    );
    let (code, _, stderr) = x.wait(Duration::from_secs(60));
    std::thread::sleep(Duration::from_millis(300));
    robot.kill();
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("internal error"), "{stderr}");
    let l = log.lock().unwrap();
    // It was playing (3 V on the left wheel), and the last commands are zero.
    assert!(l.iter().any(|u| u[0] == 3.0), "{} commands", l.len());
    assert_eq!(l.last().unwrap(), &vec![0.0, 0.0]);
}
