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
        let c = Command::new(env!("CARGO_BIN_EXE_tandem-ros"))
            .args(args)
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
