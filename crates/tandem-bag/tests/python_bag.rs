//! Bags written by an independent writer: Python `mcap` + `mcap-ros2-support`
//! (tests/python/write_bag.py, pinned in tests/python/requirements.txt), with the real ROS 2
//! definitions of std_msgs/msg/Float64, sensor_msgs/msg/JointState and nav_msgs/msg/Odometry.
//! The values the script wrote (its JSON) are compared with what tandem-bag reads back.
//! The interpreter comes from `TANDEM_BAG_PYTHON`, which `.ci/run` sets; without it the
//! tests say so and pass, except under CI (`CI` set), where a missing writer is a failure.

use std::path::{Path, PathBuf};
use std::process::Command;

use tandem_bag::{read_series, BagError, Limits, SeriesSpec, TimeSource};

fn python() -> Option<PathBuf> {
    match std::env::var_os("TANDEM_BAG_PYTHON") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must set TANDEM_BAG_PYTHON (see .ci/run)"
            );
            eprintln!("skipped: TANDEM_BAG_PYTHON is not set (a Python with tests/python/requirements.txt)");
            None
        }
    }
}

/// Run the writer; returns its JSON report.
fn write_bag(py: &Path, out: &Path, args: &[&str]) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/write_bag.py");
    let o = Command::new(py)
        .arg(script)
        .arg("--out")
        .arg(out)
        .args(args)
        .output()
        .expect("run the Python writer");
    assert!(
        o.status.success(),
        "write_bag.py failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("JSON from write_bag.py")
}

fn spec(s: &str) -> SeriesSpec {
    SeriesSpec::parse(s).unwrap()
}

fn read(path: &Path, out: &str, time: TimeSource) -> Result<tandem_bag::BagSeries, BagError> {
    read_series(
        path,
        &spec("/motor_cmd:data"),
        &spec(out),
        time,
        &Limits::default(),
    )
}

/// (time_ns, value) pairs of a JSON array of arrays, taking columns `t` and `v`.
fn pairs(v: &serde_json::Value, t: usize, val: usize) -> Vec<(i64, f64)> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| (r[t].as_i64().unwrap(), r[val].as_f64().unwrap()))
        .collect()
}

/// The expected series, by brute force: for each output sample, the last command at or
/// before it (a linear scan, not the reader's merge).
fn expected(cmd: &[(i64, f64)], out: &[(i64, f64)]) -> (Vec<f64>, Vec<f64>, Vec<f64>, usize) {
    let mut t = Vec::new();
    let mut u = Vec::new();
    let mut y = Vec::new();
    let mut dropped = 0;
    let mut t0 = None;
    for &(ty, vy) in out {
        let held = cmd.iter().rfind(|c| c.0 <= ty);
        let Some(&(_, vu)) = held else {
            dropped += 1;
            continue;
        };
        let origin = *t0.get_or_insert(ty);
        t.push((ty - origin) as f64 / 1e9);
        u.push(vu);
        y.push(vy);
    }
    (t, u, y, dropped)
}

#[test]
fn series_read_back_as_written_for_every_compression_and_time_source() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut first = None;
    for comp in ["zstd", "lz4", "none"] {
        let bag = dir.path().join(format!("{comp}.mcap"));
        let truth = write_bag(&py, &bag, &["--compression", comp, "--seconds", "3"]);
        let cmd = pairs(&truth["cmd"], 0, 1);
        for (time, col) in [(TimeSource::Log, 1), (TimeSource::Header, 0)] {
            let out = pairs(&truth["joint_states"], col, 2);
            let s = read(&bag, "/joint_states:velocity[1]", time).unwrap();
            let (t, u, y, dropped) = expected(&cmd, &out);
            assert_eq!(s.time, t, "{comp} {time:?}");
            assert_eq!(s.input, u);
            assert_eq!(s.output, y);
            assert_eq!(s.dropped_before_input, dropped);
            // Log time: stamps 0, 10, 20 ms arrive at 25, 35, 45 ms, before the first
            // command at 50 ms; header time: stamps 0 to 40 ms.
            assert_eq!(dropped, if time == TimeSource::Log { 3 } else { 5 });
            assert_eq!(s.input_type, "std_msgs/msg/Float64");
            assert_eq!(s.output_type, "sensor_msgs/msg/JointState");
            assert!(
                s.warnings
                    .iter()
                    .any(|w| w.contains(&format!("{dropped} samples of /joint_states:velocity[1] came before the first sample of /motor_cmd:data"))),
                "{:?}",
                s.warnings
            );
            let fallback = s
                .warnings
                .iter()
                .any(|w| w.contains("/motor_cmd (std_msgs/msg/Float64) has no header.stamp"));
            assert_eq!(fallback, time == TimeSource::Header);
        }
        // Nested path through Header, PoseWithCovariance and TwistWithCovariance.
        let s = read(&bag, "/odom:twist.twist.linear.x", TimeSource::Header).unwrap();
        let r = truth["wheel_radius"].as_f64().unwrap();
        let js = pairs(&truth["joint_states"], 0, 2);
        for (t, v) in s.time.iter().zip(&s.output) {
            // Odometry every 20 ms from 0: the first kept stamp is 60 ms (js[6]).
            let t_ns = js[6].0 + (t * 1e9).round() as i64;
            let y = js.iter().find(|p| p.0 == t_ns).unwrap().1;
            assert_eq!(*v, r * y);
        }
        assert_eq!(s.output.len(), 150 - 3);
        // The same series whatever the compression.
        let s = read(&bag, "/joint_states:velocity[1]", TimeSource::Log).unwrap();
        match &first {
            None => first = Some(s),
            Some(f) => assert_eq!(f.output, s.output),
        }
    }
}

#[test]
fn unknown_topics_and_fields_get_one_line_listing_the_bag() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("b.mcap");
    write_bag(&py, &bag, &["--seconds", "1"]);
    let e = read(&bag, "/joint_state:velocity[1]", TimeSource::Log).unwrap_err();
    let m = e.to_string();
    assert!(matches!(e, BagError::NoTopic { .. }), "{m}");
    assert!(
        m.ends_with("no topic /joint_state; the bag has /joint_states (sensor_msgs/msg/JointState), /motor_cmd (std_msgs/msg/Float64), /odom (nav_msgs/msg/Odometry)"),
        "{m}"
    );
    for (field, why) in [
        ("velocity[1].x", "velocity is a primitive with no fields"),
        (
            "velocity",
            "velocity is an array: give an element, e.g. velocity[0]",
        ),
        (
            "speed[1]",
            "sensor_msgs/msg/JointState has no field 'speed'",
        ),
        ("name[0]", "name is a string, not a number"),
        (
            "header.stamp",
            "stamp is a builtin_interfaces/msg/Time, not a number",
        ),
    ] {
        let e = read(&bag, &format!("/joint_states:{field}"), TimeSource::Log).unwrap_err();
        let m = e.to_string();
        assert!(matches!(e, BagError::NoField { .. }), "{m}");
        assert_eq!(
            m,
            format!("/joint_states: no numeric field '{field}' in sensor_msgs/msg/JointState ({why}); numeric fields: header.stamp.sec, header.stamp.nanosec, position[i], velocity[i], effort[i]")
        );
    }
    // A rosbag2 directory: metadata.yaml beside the one .mcap file.
    let rb = dir.path().join("rosbag2_run");
    std::fs::create_dir(&rb).unwrap();
    std::fs::write(
        rb.join("metadata.yaml"),
        "rosbag2_bagfile_information: {}\n",
    )
    .unwrap();
    std::fs::copy(&bag, rb.join("rosbag2_run_0.mcap")).unwrap();
    assert!(tandem_bag::is_mcap(&rb).unwrap());
    assert_eq!(
        read(&rb, "/joint_states:velocity[1]", TimeSource::Log).unwrap(),
        read(&bag, "/joint_states:velocity[1]", TimeSource::Log).unwrap()
    );
    std::fs::copy(&bag, rb.join("rosbag2_run_1.mcap")).unwrap();
    let e = read(&rb, "/joint_states:velocity[1]", TimeSource::Log).unwrap_err();
    assert!(
        e.to_string().ends_with(
            "a directory with 2 .mcap files (a rosbag2 directory has one; give the file)"
        ),
        "{e}"
    );
    let e = read(&bag, "/odom:twist.twist.linear.w", TimeSource::Log).unwrap_err();
    assert!(
        e.to_string()
            .contains("pose.covariance[0..35], twist.twist.linear.x"),
        "{e}"
    );
}

#[test]
fn shorter_sequences_are_skipped_with_a_warning() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("b.mcap");
    let truth = write_bag(&py, &bag, &["--seconds", "2", "--short-every", "7"]);
    let s = read(&bag, "/joint_states:velocity[1]", TimeSource::Header).unwrap();
    let short = truth["short"].as_u64().unwrap();
    assert_eq!(short, 28);
    assert!(
        s.warnings.iter().any(|w| w
            == &format!("{short} messages on /joint_states have no velocity[1] (a shorter sequence) and were skipped")),
        "{:?}",
        s.warnings
    );
    assert_eq!(s.output_samples, 200 - 28);
    // velocity[0] is in every message.
    let s = read(&bag, "/joint_states:velocity[0]", TimeSource::Header).unwrap();
    assert_eq!(s.output_samples, 200);
}

#[test]
fn truncated_and_corrupt_bags_fail_with_one_line_and_never_panic() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    for comp in ["zstd", "none"] {
        let bag = dir.path().join(format!("{comp}.mcap"));
        write_bag(
            &py,
            &bag,
            &[
                "--seconds",
                "1",
                "--compression",
                comp,
                "--chunk-size",
                "4096",
            ],
        );
        let good = std::fs::read(&bag).unwrap();
        let bad = dir.path().join("bad.mcap");
        let check = |bytes: &[u8], what: &str| -> Option<String> {
            std::fs::write(&bad, bytes).unwrap();
            match read(&bad, "/joint_states:velocity[1]", TimeSource::Log) {
                Ok(_) => None,
                Err(e) => {
                    let m = e.to_string();
                    assert!(!m.contains('\n'), "{what}: {m}");
                    Some(m)
                }
            }
        };
        // Every truncation fails: the end magic is missing.
        let n = good.len();
        let mut cuts: Vec<usize> = (0..n).step_by(97).collect();
        cuts.extend(n.saturating_sub(40)..n);
        for cut in cuts {
            let m = check(&good[..cut], &format!("{comp} cut at {cut}"));
            let m = m.unwrap_or_else(|| panic!("{comp} cut at {cut} of {n} was accepted"));
            assert!(m.contains("bad.mcap"), "{m}");
        }
        let m = check(&good[..n / 2], "half").unwrap();
        assert!(m.contains("not a readable MCAP file"), "{m}");
        // Flipped bytes: an error or, in bytes nothing reads (padding, summary, an unused
        // string), the same result; never a panic.
        let mut errors = 0;
        for pos in (8..n - 8).step_by(53) {
            let mut b = good.clone();
            b[pos] ^= 0x5A;
            if check(&b, &format!("{comp} flip at {pos}")).is_some() {
                errors += 1;
            }
        }
        assert!(errors > 0);
        // A chunk CRC mismatch is named as such (uncompressed chunks are read in place).
        if comp == "none" {
            let pos = good.windows(10).position(|w| w == b"left_wheel").unwrap();
            let mut b = good.clone();
            b[pos] = b'L';
            let m = check(&b, "crc").unwrap();
            assert!(m.contains("CRC"), "{m}");
        }
    }
    // Not an MCAP file at all.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"time,input,output\n0,1,2\n").unwrap();
    let e = read(&junk, "/joint_states:velocity[1]", TimeSource::Log).unwrap_err();
    assert!(e.to_string().contains("not a readable MCAP file"), "{e}");
    std::fs::write(&junk, b"").unwrap();
    assert!(read(&junk, "/joint_states:velocity[1]", TimeSource::Log).is_err());
}

#[test]
fn caps_bound_what_a_bag_can_make_the_reader_hold() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("b.mcap");
    write_bag(&py, &bag, &["--seconds", "1"]);
    let go = |l: Limits| {
        read_series(
            &bag,
            &spec("/motor_cmd:data"),
            &spec("/joint_states:velocity[1]"),
            TimeSource::Log,
            &l,
        )
    };
    assert!(go(Limits::default()).is_ok());
    let e = go(Limits {
        max_messages: 40,
        ..Limits::default()
    })
    .unwrap_err();
    assert!(matches!(&e, BagError::TooMany { max: 40, .. }), "{e}");
    assert!(
        e.to_string()
            .starts_with("/motor_cmd: more than 40 messages")
            || e.to_string().starts_with("/joint_states: more than 40"),
        "{e}"
    );
    let e = go(Limits {
        max_bytes: 1000,
        ..Limits::default()
    })
    .unwrap_err();
    assert!(matches!(e, BagError::TooLarge { max: 1000, .. }), "{e}");
    let e = go(Limits {
        max_chunk_bytes: 1000,
        ..Limits::default()
    })
    .unwrap_err();
    assert!(e.to_string().contains("exceeds"), "{e}");
}
