//! Helpers of the cross-process tests: loopback ports and child processes that die with the
//! test.

#![allow(dead_code)]

use std::io::Read;
use std::net::TcpListener;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A free TCP port on 127.0.0.1 (bound once, released for the child to take).
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

/// `tcp/127.0.0.1:<port>`.
pub fn ep(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// A child process killed when dropped.
pub struct Proc(pub Option<Child>, pub &'static str);

impl Proc {
    pub fn spawn(what: &'static str, args: &[&str]) -> Self {
        Self::spawn_env(what, args, &[])
    }

    /// Spawn with extra environment variables (and without the ROS/zenoh ones of the
    /// caller's environment).
    pub fn spawn_env(what: &'static str, args: &[&str], env: &[(&str, &str)]) -> Self {
        let c = Command::new(env!("CARGO_BIN_EXE_tandem-ros"))
            .args(args)
            .env_remove("ZENOH_SESSION_CONFIG_URI")
            .env_remove("ZENOH_ROUTER_CHECK_ATTEMPTS")
            .envs(env.iter().copied())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn tandem-ros");
        Self(Some(c), what)
    }

    pub fn kill(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Wait for the exit (bounded) and return (status code, stdout, stderr).
    pub fn wait(mut self, limit: Duration) -> (Option<i32>, String, String) {
        let mut c = self.0.take().expect("running");
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = c.try_wait().expect("try_wait") {
                break Some(s);
            }
            if t0.elapsed() > limit {
                let _ = c.kill();
                let _ = c.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        let mut out = String::new();
        let mut err = String::new();
        if let Some(mut o) = c.stdout.take() {
            let _ = o.read_to_string(&mut out);
        }
        if let Some(mut e) = c.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        // A child ended by a signal has no exit code: say which signal (and whether it was
        // this harness's kill at the time limit), so that a failure names its cause.
        {
            use std::os::unix::process::ExitStatusExt;
            match status {
                Some(s) => {
                    if let Some(sig) = s.signal() {
                        let core = if s.core_dumped() { ", core dumped" } else { "" };
                        err.push_str(&format!(
                            "\n[harness: {} ended by signal {sig}{core}]",
                            self.1
                        ));
                    }
                }
                None => err.push_str(&format!(
                    "\n[harness: {} killed at the {:.0} s time limit]",
                    self.1,
                    limit.as_secs_f64()
                )),
            }
        }
        (status.and_then(|s| s.code()), out, err)
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Run tandem-ros to completion (bounded) and return (code, stdout, stderr).
pub fn run(args: &[&str], limit: Duration) -> (Option<i32>, String, String) {
    Proc::spawn("run", args).wait(limit)
}

/// [`run`] with extra environment variables.
pub fn run_env(
    args: &[&str],
    env: &[(&str, &str)],
    limit: Duration,
) -> (Option<i32>, String, String) {
    Proc::spawn_env("run", args, env).wait(limit)
}

/// A zenoh peer session of the test itself (independent of tandem-ros's node code) that
/// connects to `ep` and listens nowhere.
pub fn raw_session(ep: &str) -> zenoh::Session {
    use zenoh::Wait;
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    c.insert_json5("listen/endpoints", "[]").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{ep}\"]"))
        .unwrap();
    zenoh::open(c).wait().unwrap()
}

/// A publisher of the test's own session on `key` that blocks rather than drops when the
/// transport is busy (zenoh's default for a put is to drop), so that every sample the test
/// counts on, a 16 MiB one included, reaches the node.
pub fn blocking_publisher(s: &zenoh::Session, key: String) -> zenoh::pubsub::Publisher<'_> {
    use zenoh::Wait;
    s.declare_publisher(key)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .unwrap()
}

/// Twenty kinds of malformed payload for a message without strings (a
/// `geometry_msgs/msg/Twist`) whose valid CDR encoding is `valid`: the first sixteen of
/// [`hostile_payloads`], then NaN, +inf and 1e308 in the first double and -1e308 in the last
/// (in place of the string corruptions). For the big-endian kind to be malformed, the first
/// double of `valid` must read as a non-finite number byte-swapped (its low two bytes
/// `7f f0`).
pub fn hostile_payloads_without_strings(valid: &[u8]) -> Vec<(&'static str, Vec<u8>)> {
    let mut v: Vec<_> = hostile_payloads(valid).into_iter().take(16).collect();
    assert_eq!(v[10].0, "big-endian header on little-endian data");
    assert_eq!(&valid[4..6], &[0x7f, 0xf0], "see the doc comment");
    for (what, at, x) in [
        ("NaN in the first double", 4, f64::NAN),
        ("+inf in the first double", 4, f64::INFINITY),
        ("1e308 in the first double", 4, 1e308),
        ("-1e308 in the last double", valid.len() - 8, -1e308),
    ] {
        let mut b = valid.to_vec();
        b[at..at + 8].copy_from_slice(&x.to_le_bytes());
        v.push((what, b));
    }
    assert_eq!(v.len(), 20);
    v
}

/// Twenty kinds of malformed payload for a message whose valid CDR encoding is `valid`:
/// empty, short, bad encapsulations, truncations, trailing data, corrupted lengths and
/// numbers, and a 16 MiB one.
pub fn hostile_payloads(valid: &[u8]) -> Vec<(&'static str, Vec<u8>)> {
    let mut v: Vec<(&'static str, Vec<u8>)> = vec![
        ("empty", vec![]),
        ("one byte", vec![0]),
        ("three bytes", vec![0, 1, 0]),
        ("header only", vec![0, 1, 0, 0]),
        (
            "unknown encapsulation",
            [&[0x12u8, 0x34, 0, 0][..], &valid[4..]].concat(),
        ),
        (
            "XCDR2 encapsulation",
            [&[0u8, 0x07, 0, 0][..], &valid[4..]].concat(),
        ),
        ("truncated by one byte", valid[..valid.len() - 1].to_vec()),
        ("half", valid[..valid.len() / 2].to_vec()),
        ("16 trailing bytes", [valid, &[0u8; 16][..]].concat()),
        ("all 0xff", vec![0xff; valid.len()]),
        (
            "big-endian header on little-endian data",
            [&[0u8, 0, 0, 0][..], &valid[4..]].concat(),
        ),
        (
            "64 KiB of zeros after a header",
            [&[0u8, 1, 0, 0][..], &vec![0u8; 65536][..]].concat(),
        ),
        ("16 MiB", {
            let mut b = vec![0u8; 16 << 20];
            b[1] = 1;
            b
        }),
    ];
    // Corrupt each 8-byte word in turn from the end: NaN, +inf, -inf, 1e308, -1e308 (the
    // twist's and pose's doubles are at the end of every message here).
    let n = valid.len();
    for (what, x) in [
        ("NaN in the last double", f64::NAN),
        ("+inf in the last double", f64::INFINITY),
        ("-inf in the second-to-last double", f64::NEG_INFINITY),
    ] {
        let mut b = valid.to_vec();
        let at = if what.contains("second") {
            n - 16
        } else {
            n - 8
        };
        b[at..at + 8].copy_from_slice(&x.to_le_bytes());
        v.push((what, b));
    }
    // A string length of 2^32 - 1 and of 0 where the first string's length is (after the
    // stamp, at body offset 8), and a frame id without its NUL.
    for (what, len) in [
        ("string length 2^32-1", u32::MAX),
        ("string length 0", 0u32),
    ] {
        let mut b = valid.to_vec();
        b[12..16].copy_from_slice(&len.to_le_bytes());
        v.push((what, b));
    }
    let mut b = valid.to_vec();
    let l = u32::from_le_bytes([b[12], b[13], b[14], b[15]]) as usize;
    if l > 0 && 16 + l <= b.len() {
        b[16 + l - 1] = b'x';
    }
    v.push(("string without its NUL", b));
    let mut b = valid.to_vec();
    if l > 1 && 16 + l <= b.len() {
        b[16] = 0xc3; // a lone UTF-8 lead byte
    }
    v.push(("string not UTF-8", b));
    assert_eq!(v.len(), 20);
    v
}
