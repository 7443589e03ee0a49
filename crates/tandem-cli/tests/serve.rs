//! `tandem serve`: the JSON API answers what the CLI's `--json` prints (the CLI run as a
//! separate process is the independent route), bad requests get one-line 400s, oversized
//! ones 413, 50 concurrent clients all get the right answer, and Ctrl-C stops the server.
//! The guards of a server on a shared machine (issue 17): foreign `Host`s and `Origin`s,
//! undeclared bodies, work over the caps, a client that disconnects, the compute budget,
//! half-sent requests, the connection cap and SIGTERM during a long request. Every server
//! here binds 127.0.0.1 on a free port; the only wall-clock bounds are the features' own
//! (a timeout, "within 2 s"), with margin.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

fn tandem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
}

/// `tandem serve --port 0`, killed when dropped.
struct Server {
    child: Child,
    addr: SocketAddr,
}

impl Server {
    fn start() -> Self {
        Self::start_with(&[])
    }

    /// `tandem serve --port 0 ARGS..`.
    fn start_with(args: &[&str]) -> Self {
        let mut child = tandem()
            .args(["serve", "--port", "0"])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.as_mut().unwrap())
            .read_line(&mut line)
            .unwrap();
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("http://"))
            .unwrap_or_else(|| panic!("no URL in {line:?}"));
        let addr = url
            .trim_start_matches("http://")
            .trim_end_matches('/')
            .parse()
            .unwrap();
        Self { child, addr }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One HTTP/1.1 request; returns (status, body).
fn request(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> (u16, String) {
    exchange(addr, method, path, body, true)
}

/// A request declaring `body`'s length, with the body sent only when `send`: an oversized
/// body is refused from its Content-Length before it is read, and a server that closes with
/// unread data resets the connection, which could lose the answer.
fn exchange(addr: SocketAddr, method: &str, path: &str, body: &[u8], send: bool) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: {}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        content_type(path),
        body.len()
    )
    .unwrap();
    if send {
        s.write_all(body).unwrap();
    }
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let text = String::from_utf8(raw).unwrap();
    let (head, body) = text.split_once("\r\n\r\n").unwrap();
    let status = head.split_whitespace().nth(1).unwrap().parse().unwrap();
    (status, body.to_string())
}

/// The documented `Content-Type` of a route's body.
fn content_type(path: &str) -> &'static str {
    if path.starts_with("/api/identify") {
        "text/csv"
    } else if path.starts_with("/api/simulate") {
        "application/toml"
    } else {
        "application/json"
    }
}

fn post(addr: SocketAddr, path: &str, body: &str) -> (u16, String) {
    request(addr, "POST", path, body.as_bytes())
}

fn cli(args: &[&str]) -> String {
    let out = tandem().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "tandem {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// `v` without the wall-clock fields (they differ between any two runs).
fn without_timings(mut v: Value) -> Value {
    fn strip(v: &mut Value) {
        match v {
            Value::Object(m) => {
                for k in [
                    "time_s",
                    "global_time_s",
                    "full_refine_time_s",
                    "compute_time_s",
                    "sink_time_s",
                ] {
                    m.remove(k);
                }
                m.values_mut().for_each(strip);
            }
            Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    strip(&mut v);
    v
}

#[test]
fn tune_and_region_answers_are_the_cli_output_byte_for_byte() {
    let s = Server::start();
    let cases: [(&str, Vec<&str>); 4] = [
        (
            r#"{"plant": {"name": "seed-right"}}"#,
            vec!["tune", "--plant", "seed-right", "--json"],
        ),
        (
            r#"{"plant": {"k": 2, "h": 0.1, "T": 0.5}, "methods": ["sigma", "lambda", "manual"], "kp": 0.3, "ki": 2}"#,
            vec![
                "tune",
                "--k",
                "2",
                "--h",
                "0.1",
                "--T",
                "0.5",
                "--method",
                "sigma,lambda,manual",
                "--kp",
                "0.3",
                "--ki",
                "2",
                "--json",
            ],
        ),
        (
            r#"{"plant": {"k": 1, "h": 0.05, "T": -1}, "methods": ["manual"], "kp": 1.5, "ki": 0.5}"#,
            vec![
                "tune", "--k", "1", "--h", "0.05", "--T", "-1", "--method", "manual", "--kp",
                "1.5", "--ki", "0.5", "--json",
            ],
        ),
        (
            r#"{"plant": {"name": "seed-left"}, "methods": ["lambda", "simc"], "lambda": 0.2, "tau_c": 0.05, "settling_band": 0.05}"#,
            vec![
                "tune",
                "--plant",
                "seed-left",
                "--method",
                "lambda,simc",
                "--lambda",
                "0.2",
                "--tau-c",
                "0.05",
                "--settling-band",
                "0.05",
                "--json",
            ],
        ),
    ];
    for (body, args) in &cases {
        let (status, text) = post(s.addr, "/api/tune", body);
        assert_eq!(status, 200, "{body}: {text}");
        assert_eq!(text, cli(args), "{body}");
    }
    let regions: [(&str, Vec<&str>); 2] = [
        (
            r#"{"plant": {"name": "seed-right"}}"#,
            vec!["region", "--plant", "seed-right", "--json"],
        ),
        (
            r#"{"plant": {"k": 1, "h": 0.05, "T": -1}, "sigma": [0, 1.5], "points": 64, "methods": ["sigma", "manual"], "kp": 1.5, "ki": 0.5}"#,
            vec![
                "region",
                "--k",
                "1",
                "--h",
                "0.05",
                "--T",
                "-1",
                "--sigma",
                "0,1.5",
                "--points",
                "64",
                "--methods",
                "sigma,manual",
                "--kp",
                "1.5",
                "--ki",
                "0.5",
                "--json",
            ],
        ),
    ];
    for (body, args) in &regions {
        let (status, text) = post(s.addr, "/api/region", body);
        assert_eq!(status, 200, "{body}: {text}");
        assert_eq!(text, cli(args), "{body}");
    }
}

#[test]
fn step_answer_is_the_cli_metrics_plus_its_csv_rows_decimated() {
    let s = Server::start();
    let (status, text) = post(
        s.addr,
        "/api/step",
        r#"{"plant": {"name": "seed-left"}, "methods": ["sigma", "manual"], "kp": 0.1, "ki": 1}"#,
    );
    assert_eq!(status, 200, "{text}");
    let mut api: Value = serde_json::from_str(&text).unwrap();
    let series = api.as_object_mut().unwrap().remove("series").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("r.csv");
    let args = [
        "step",
        "--plant",
        "seed-left",
        "--methods",
        "sigma,manual",
        "--kp",
        "0.1",
        "--ki",
        "1",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ];
    let cli_json: Value = serde_json::from_str(&cli(&args)).unwrap();
    assert_eq!(api, cli_json);
    // Every series point is a row of the CLI's CSV (same time, same values).
    let mut rdr = csv::Reader::from_path(&csv).unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
    let rows: Vec<Vec<f64>> = rdr
        .records()
        .map(|r| r.unwrap().iter().map(|x| x.parse().unwrap()).collect())
        .collect();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let series = series.as_array().unwrap();
    assert_eq!(series.len(), 2);
    for sr in series {
        let m = sr["method"].as_str().unwrap();
        let t: Vec<f64> = serde_json::from_value(sr["t"].clone()).unwrap();
        assert!(t.len() <= 2000 && t.len() > 1000, "{} points", t.len());
        let stride = ((t[1] - t[0]) / (rows[1][0] - rows[0][0])).round() as usize;
        assert!(stride >= 1);
        for (key, name) in [("y", "y_"), ("u", "u_"), ("yd", "yd_"), ("ud", "ud_")] {
            let v: Vec<f64> = serde_json::from_value(sr[key].clone()).unwrap();
            assert_eq!(v.len(), t.len());
            let c = col(&format!("{name}{m}"));
            for (i, (&ti, &vi)) in t.iter().zip(&v).enumerate().step_by(97) {
                let row = &rows[i * stride];
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-8 * (1.0 + b.abs());
                assert!(close(ti, row[0]) && close(vi, row[c]), "{m} {key}[{i}]");
            }
        }
    }
}

#[test]
fn identify_and_simulate_answer_what_the_cli_prints() {
    let s = Server::start();
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("d.csv");
    let csv_s = csv.to_str().unwrap();
    cli(&[
        "synth",
        "--plant",
        "seed-left",
        "--out",
        csv_s,
        "--noise",
        "0.01",
        "--seed",
        "3",
    ]);
    let body = std::fs::read(&csv).unwrap();
    let (status, text) = request(s.addr, "POST", "/api/identify?seed=5", &body);
    assert_eq!(status, 200, "{text}");
    let api: Value = serde_json::from_str(&text).unwrap();
    let cli_v: Value =
        serde_json::from_str(&cli(&["identify", csv_s, "--seed", "5", "--json"])).unwrap();
    assert_eq!(without_timings(api.clone()), without_timings(cli_v));
    assert!(api.get("fit_series").is_none());
    let (status, text) = request(s.addr, "POST", "/api/identify?seed=5&series=1", &body);
    assert_eq!(status, 200, "{text}");
    let with: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(with["plant"], api["plant"]);
    let n = with["fit_series"]["model"].as_array().unwrap().len();
    assert!(n > 10 && n <= 2000, "{n}");

    // The scenario of the CLI's tests, sent as the body.
    let toml = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/issue4_example.toml"),
    )
    .unwrap();
    let (status, text) = post(s.addr, "/api/simulate", &toml);
    assert_eq!(status, 200, "{text}");
    let mut api: Value = serde_json::from_str(&text).unwrap();
    let out = dir.path().join("run");
    let file = dir.path().join("s.toml");
    std::fs::write(&file, &toml).unwrap();
    let mut cli_v: Value = serde_json::from_str(&cli(&[
        "simulate",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]))
    .unwrap();
    assert_eq!(api["summary"]["scenario"], "request body");
    api["summary"]["scenario"] = Value::Null;
    cli_v["scenario"] = Value::Null;
    assert_eq!(
        without_timings(api["summary"].clone()),
        without_timings(cli_v.clone())
    );
    let ts = &api["timeseries"];
    let t = ts["t"].as_array().unwrap();
    assert!(t.len() > 10 && t.len() <= 2000);
    assert_eq!(ts["robots"].as_array().unwrap().len(), 2);
    assert_eq!(ts["errors"].as_array().unwrap().len(), 4);
    // The last sample is the run's last row.
    let last = t.last().unwrap().as_f64().unwrap();
    assert!((last - cli_v["duration_s"].as_f64().unwrap()).abs() < 1e-9);
}

#[test]
fn bad_requests_get_one_line_errors() {
    let s = Server::start();
    let cases: [(&str, &str, &str, u16, &str); 13] = [
        ("POST", "/api/tune", "", 400, "empty body"),
        ("POST", "/api/tune", "{", 400, "invalid JSON"),
        ("POST", "/api/tune", "[1]", 400, "JSON object"),
        (
            "POST",
            "/api/tune",
            r#"{"plant": {"k": 0, "h": 1, "T": 1}}"#,
            400,
            "k = 0",
        ),
        (
            "POST",
            "/api/tune",
            r#"{"plant": {"k": 1, "h": -1, "T": 1}}"#,
            400,
            "h >= 0",
        ),
        (
            "POST",
            "/api/tune",
            r#"{"plant": {"name": "nope"}}"#,
            400,
            "seed-right",
        ),
        (
            "POST",
            "/api/tune",
            r#"{"plant": {"name": "seed-right"}, "methods": ["pid"]}"#,
            400,
            "unknown method 'pid'",
        ),
        (
            "POST",
            "/api/tune",
            r#"{"plant": {"name": "seed-right"}, "methods": ["manual"]}"#,
            400,
            "needs --kp KP --ki KI / kp, ki",
        ),
        (
            "POST",
            "/api/tune",
            r#"{"plant": {"name": "seed-right"}, "colour": 1}"#,
            400,
            "unknown field 'colour'",
        ),
        (
            "POST",
            "/api/region",
            r#"{"plant": {"name": "seed-right"}, "points": 3}"#,
            400,
            "points",
        ),
        (
            "POST",
            "/api/region",
            r#"{"plant": {"name": "seed-right"}, "points": 100000, "sigma": [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10]}"#,
            400,
            "boundary points per answer",
        ),
        (
            "POST",
            "/api/identify?swarm=1",
            "time,input,output\n",
            400,
            "swarm",
        ),
        (
            "POST",
            "/api/simulate",
            "[simulation]\nduration = -1\n",
            400,
            "scenario",
        ),
    ];
    for (method, path, body, want, needle) in cases {
        let (status, text) = request(s.addr, method, path, body.as_bytes());
        assert_eq!(status, want, "{path} {body}: {text}");
        assert_eq!(text.trim_end().lines().count(), 1, "{text}");
        let v: Value = serde_json::from_str(&text).unwrap();
        let msg = v["error"].as_str().unwrap();
        assert!(
            msg.contains(needle.trim_matches('\\')) || text.contains(needle),
            "{path} {body}: {msg}"
        );
        assert!(!msg.to_lowercase().contains("nan"), "{msg}");
    }
    let (status, text) = request(s.addr, "GET", "/nope", b"");
    assert_eq!(status, 404, "{text}");
    // Over the 64 KiB JSON limit: 413, with the limit named.
    let big = format!(
        r#"{{"plant": {{"name": "seed-right"}}, "pad": "{}"}}"#,
        "x".repeat(70_000)
    );
    let (status, text) = exchange(s.addr, "POST", "/api/tune", big.as_bytes(), false);
    assert_eq!(status, 413, "{text}");
    assert!(text.contains("65536 bytes"), "{text}");
    // Over the 4 MiB scenario limit.
    let (status, _) = exchange(
        s.addr,
        "POST",
        "/api/simulate",
        &vec![b'#'; (4 << 20) + 1],
        false,
    );
    assert_eq!(status, 413);
    // The server is still up and right.
    let (status, _) = post(
        s.addr,
        "/api/tune",
        r#"{"plant": {"name": "seed-right"}, "methods": ["sigma"]}"#,
    );
    assert_eq!(status, 200);
}

#[test]
fn fifty_concurrent_clients_all_get_their_own_correct_answer() {
    let s = Server::start();
    let body = |i: usize| {
        format!(
            r#"{{"plant": {{"name": "seed-right"}}, "methods": ["manual"], "kp": {}, "ki": {}}}"#,
            0.1 + 0.004 * i as f64,
            2.0 + 0.05 * i as f64
        )
    };
    // The answers one at a time first (two of them also from the CLI).
    let expected: Vec<String> = (0..50)
        .map(|i| post(s.addr, "/api/tune", &body(i)).1)
        .collect();
    for i in [0, 49] {
        let kp = format!("{}", 0.1 + 0.004 * i as f64);
        let ki = format!("{}", 2.0 + 0.05 * i as f64);
        let out = cli(&[
            "tune",
            "--plant",
            "seed-right",
            "--method",
            "manual",
            "--kp",
            &kp,
            "--ki",
            &ki,
            "--json",
        ]);
        assert_eq!(expected[i], out);
    }
    let barrier = std::sync::Arc::new(std::sync::Barrier::new(50));
    let addr = s.addr;
    let handles: Vec<_> = (0..50)
        .map(|i| {
            let b = barrier.clone();
            let body = body(i);
            std::thread::spawn(move || {
                b.wait();
                post(addr, "/api/tune", &body)
            })
        })
        .collect();
    for (i, h) in handles.into_iter().enumerate() {
        let (status, text) = h.join().unwrap();
        assert_eq!(status, 200);
        assert_eq!(text, expected[i], "client {i}");
    }
}

#[test]
fn the_page_and_its_assets_are_served_from_the_binary() {
    let s = Server::start();
    let (status, html) = request(s.addr, "GET", "/", b"");
    assert_eq!(status, 200);
    assert!(html.contains("<script src=\"/app.js\""));
    for asset in ["/app.js", "/style.css", "/api/scenario"] {
        let (status, text) = request(s.addr, "GET", asset, b"");
        assert_eq!(status, 200, "{asset}");
        assert!(!text.is_empty());
    }
    // Nothing refers to another host.
    for asset in ["/", "/app.js", "/style.css"] {
        let (_, text) = request(s.addr, "GET", asset, b"");
        for bad in ["http://", "https://", "//cdn", "@import"] {
            let hits: Vec<&str> = text
                .lines()
                .filter(|l| l.contains(bad) && !l.contains("http://www.w3.org/2000/svg"))
                .collect();
            assert!(hits.is_empty(), "{asset} refers to {bad}: {hits:?}");
        }
    }
}

#[test]
fn ctrl_c_stops_the_server_cleanly() {
    let mut s = Server::start();
    let (status, _) = request(s.addr, "GET", "/", b"");
    assert_eq!(status, 200);
    let pid = s.child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    let code = loop {
        if let Some(c) = s.child.try_wait().unwrap() {
            break c;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "still running after SIGINT"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(code.success(), "{code:?}");
    let mut out = String::new();
    s.child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    assert!(out.contains("stopped"), "{out}");
    assert!(TcpStream::connect(s.addr).is_err());
}

#[test]
fn binding_beyond_loopback_warns_and_a_bind_failure_is_one_line() {
    // 192.0.2.1 (TEST-NET-1) is not an address of this machine: the bind fails, so nothing
    // listens or is sent anywhere, but the warning comes first.
    let out = tandem()
        .args(["serve", "--bind", "192.0.2.1", "--port", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("warning: listening on 192.0.2.1"), "{err}");
    assert!(
        err.contains("error: tandem serve: cannot listen on 192.0.2.1:0"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 2, "{err}");
    let out = tandem().args(["serve", "--bind", "nope"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// A request written as given (`head` without the final blank line), the answer read to
/// its end: (status, body).
fn raw(addr: SocketAddr, head: &str, body: &[u8]) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    write!(
        s,
        "{head}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    )
    .unwrap();
    s.write_all(body).unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    parse_answer(&raw)
}

fn parse_answer(raw: &[u8]) -> (u16, String) {
    let text = String::from_utf8_lossy(raw);
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no status in {text:?}"));
    (status, body.to_string())
}

/// The one-line `{"error"}` of a refusal, checked to be one line of JSON.
fn error_of(text: &str) -> String {
    assert_eq!(text.trim_end().lines().count(), 1, "{text}");
    let v: Value = serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"));
    v["error"]
        .as_str()
        .unwrap_or_else(|| panic!("{text}"))
        .to_string()
}

/// A shape formation of `n` differential robots on a 0.7 m lattice, each on its slot,
/// simulated for `duration` s at 1 ms (so `duration × 1000 × n` robot-steps), 1000 rows.
fn fleet_toml(n: usize, duration: f64) -> String {
    let side = (n as f64).sqrt().ceil() as usize;
    let mut t = format!(
        "[simulation]\nduration = {duration:?}\nstep = 0.001\ncontrol_period = 0.001\n\
         inner_loop = \"pi\"\n\n[output]\nsample_period = {:?}\n\n[evaluation]\n\
         settling_time = {:?}\n\n[trajectory]\nkind = \"line\"\nstart = [0.0, 0.0]\n\
         velocity = [0.1, 0.0]\n\n[formation]\nkind = \"shape\"\nlaw = \"slots\"\n\
         orientation = 0.0\ngains = 0.5\n\n[safety]\nenabled = true\n",
        (duration / 1000.0).max(0.01),
        duration / 2.0
    );
    for i in 0..n {
        let (x, y) = (0.7 * (i % side) as f64, 0.7 * (i / side) as f64);
        t += &format!(
            "\n[[robots]]\nname = \"r{i}\"\npose = [{x:?}, {y:?}, 0.0]\noffset = [{x:?}, {y:?}]\n\
             wheel_radius = 0.035\nhalf_track = 0.1\npoint_offset = 0.1\nvoltage_limit = 12.0\n\
             radius = 0.13\nright_wheel = {{ k = 1.0646, h = 0.084, T = 0.056 }}\n\
             left_wheel = {{ k = 1.1257, h = 0.0954, T = 0.0333 }}\n"
        );
    }
    t
}

/// A pair run of 1e8 robot-steps (5e7 steps, 50,000 s at 1 ms): under the default cap of
/// 2e8, and many seconds of work at any engine speed measured (100-450 ns a robot-step).
fn long_run() -> String {
    fleet_toml(2, 50_000.0)
}

/// Send a long `/api/simulate` and return the open connection (its answer unread).
fn start_long_run(addr: SocketAddr) -> TcpStream {
    let body = long_run();
    let mut s = TcpStream::connect(addr).unwrap();
    write!(
        s,
        "POST /api/simulate HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/toml\r\n\
         Content-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    s
}

const TUNE_SIGMA: &str = r#"{"plant": {"name": "seed-right"}, "methods": ["sigma"]}"#;

#[test]
fn foreign_origins_rebinding_hosts_and_undeclared_bodies_are_refused() {
    let s = Server::start();
    let a = s.addr;
    let port = a.port();
    let json = "Content-Type: application/json";
    let (status, own) = post(a, "/api/tune", TUNE_SIGMA);
    assert_eq!(status, 200, "{own}");
    // DNS rebinding: the attacker's name resolved to 127.0.0.1, the browser sends it as Host.
    for host in [
        "evil.example",
        &format!("evil.example:{port}"),
        "127.0.0.1.nip.io",
    ] {
        let (status, text) = raw(a, &format!("GET / HTTP/1.1\r\nHost: {host}"), b"");
        assert_eq!(status, 403, "{host}: {text}");
        let e = error_of(&text);
        assert!(e.contains("Host") && e.contains("not served"), "{e}");
        let (status, text) = raw(
            a,
            &format!("POST /api/tune HTTP/1.1\r\nHost: {host}\r\n{json}"),
            TUNE_SIGMA.as_bytes(),
        );
        assert_eq!(status, 403, "{host}: {text}");
    }
    // Loopback names and addresses are served, with the same answer.
    for host in [
        format!("localhost:{port}"),
        format!("127.0.0.1:{port}"),
        "localhost".to_string(),
    ] {
        let (status, text) = raw(
            a,
            &format!("POST /api/tune HTTP/1.1\r\nHost: {host}\r\n{json}"),
            TUNE_SIGMA.as_bytes(),
        );
        assert_eq!((status, &text), (200, &own), "{host}");
    }
    // A cross-site request (another page's script) and an opaque origin are refused; the
    // page's own origin, as the browser sends it on its POSTs, is served.
    for origin in [
        "http://evil.example",
        "null",
        &format!("http://localhost:{port}"),
    ] {
        let (status, text) = raw(
            a,
            &format!("POST /api/tune HTTP/1.1\r\nHost: {a}\r\nOrigin: {origin}\r\n{json}"),
            TUNE_SIGMA.as_bytes(),
        );
        assert_eq!(status, 403, "{origin}: {text}");
        assert!(error_of(&text).contains("Origin"), "{text}");
    }
    let (status, text) = raw(
        a,
        &format!("POST /api/tune HTTP/1.1\r\nHost: {a}\r\nOrigin: http://{a}\r\n{json}"),
        TUNE_SIGMA.as_bytes(),
    );
    assert_eq!((status, &text), (200, &own));
    // A CORS preflight from another site gets no permission either.
    let (status, _) = raw(
        a,
        &format!(
            "OPTIONS /api/tune HTTP/1.1\r\nHost: {a}\r\nOrigin: http://evil.example\r\n\
             Access-Control-Request-Method: POST"
        ),
        b"",
    );
    assert_eq!(status, 403);
    // Bodies a page may send anywhere without a preflight (text/plain, forms), none, or
    // a type the API does not take: 415, naming the route's type.
    let toml = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/issue4_example.toml"),
    )
    .unwrap();
    let cases: [(&str, &str, &str, &str); 6] = [
        ("/api/tune", "text/plain", TUNE_SIGMA, "application/json"),
        (
            "/api/tune",
            "application/x-www-form-urlencoded",
            TUNE_SIGMA,
            "application/json",
        ),
        ("/api/tune", "", TUNE_SIGMA, "application/json"),
        ("/api/simulate", "text/plain", &toml, "application/toml"),
        ("/api/identify", "text/html", "t,u,y\n", "text/csv"),
        (
            "/api/region",
            "multipart/form-data; boundary=x",
            "{}",
            "application/json",
        ),
    ];
    for (path, ty, body, want) in cases {
        let ct = if ty.is_empty() {
            String::new()
        } else {
            format!("\r\nContent-Type: {ty}")
        };
        let (status, text) = raw(
            a,
            &format!("POST {path} HTTP/1.1\r\nHost: {a}{ct}"),
            body.as_bytes(),
        );
        assert_eq!(status, 415, "{path} {ty}: {text}");
        let e = error_of(&text);
        assert!(e.contains(want), "{e}");
    }
    // Parameters are fine.
    let (status, text) = raw(
        a,
        &format!(
            "POST /api/tune HTTP/1.1\r\nHost: {a}\r\nContent-Type: application/json; charset=utf-8"
        ),
        TUNE_SIGMA.as_bytes(),
    );
    assert_eq!((status, &text), (200, &own));
}

/// The methods of a tune (`designs`) or step (`responses`) answer, in order.
fn designs(text: &str) -> Vec<String> {
    let v: Value = serde_json::from_str(text).unwrap();
    let key = if v.get("designs").is_some() {
        "designs"
    } else {
        "responses"
    };
    v[key]
        .as_array()
        .unwrap_or_else(|| panic!("{text}"))
        .iter()
        .map(|d| d["method"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn method_lists_are_deduplicated_after_expansion_in_the_api_and_the_cli() {
    let s = Server::start();
    // The issue's 200-byte body that expanded to 80 designs.
    let all16 = format!(
        r#"{{"plant": {{"name": "seed-right"}}, "methods": [{}]}}"#,
        [r#""all""#; 16].join(", ")
    );
    let (status, text) = post(s.addr, "/api/tune", &all16);
    assert_eq!(status, 200, "{text}");
    assert_eq!(
        designs(&text),
        ["sigma", "lambda", "haalman", "simc", "amigo"]
    );
    let cli_all = cli(&["tune", "--plant", "seed-right", "--method", "all", "--json"]);
    assert_eq!(text, cli_all);
    // The CLI's list, with repeats after expansion, is the same.
    let cli_rep = cli(&[
        "tune",
        "--plant",
        "seed-right",
        "--method",
        "all,sigma,all,amigo,lambda",
        "--json",
    ]);
    assert_eq!(cli_rep, cli_all);
    // ["fastest", "sigma"] x 8 is one search.
    let pair8 = format!(
        r#"{{"plant": {{"name": "seed-right"}}, "methods": [{}]}}"#,
        [r#""fastest", "sigma""#; 8].join(", ")
    );
    let (status, text) = post(s.addr, "/api/step", &pair8);
    assert_eq!(status, 200, "{text}");
    assert_eq!(designs(&text), ["fastest", "sigma"]);
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["series"].as_array().unwrap().len(), 2);
}

#[test]
fn work_over_the_caps_is_refused_with_the_cap_named() {
    let s = Server::start();
    // 10^9 steps of a pair (the fuzzer's body): 2e9 robot-steps.
    let (status, text) = post(s.addr, "/api/simulate", &fleet_toml(2, 1e6));
    assert_eq!(status, 422, "{text}");
    let e = error_of(&text);
    assert!(
        e.contains("2000000000 robot-steps")
            && e.contains("200000000")
            && e.contains("--max-robot-steps"),
        "{e}"
    );
    // 101 robots for 10 ms: few robot-steps, too many robots.
    let (status, text) = post(s.addr, "/api/simulate", &fleet_toml(101, 0.01));
    assert_eq!(status, 422, "{text}");
    let e = error_of(&text);
    assert!(
        e.contains("101 robots") && e.contains("--max-robots"),
        "{e}"
    );
    // At the caps: 100 robots are admitted (and run).
    let (status, text) = post(s.addr, "/api/simulate", &fleet_toml(100, 0.01));
    assert_eq!(status, 200, "{text}");
    drop(s);

    // Lower caps, set by the flags.
    let s = Server::start_with(&["--max-design-cost", "10", "--max-robot-steps", "1000"]);
    let body = r#"{"plant": {"name": "seed-right"}, "methods": ["sigma", "fastest"]}"#;
    for route in ["/api/tune", "/api/step", "/api/region"] {
        let (status, text) = post(s.addr, route, body);
        assert_eq!(status, 422, "{route}: {text}");
        let e = error_of(&text);
        assert!(
            e.contains("costs 51") && e.contains("cap of 10") && e.contains("--max-design-cost"),
            "{e}"
        );
    }
    let (status, text) = post(
        s.addr,
        "/api/tune",
        r#"{"plant": {"name": "seed-right"}, "methods": ["all", "all"]}"#,
    );
    assert_eq!(status, 200, "{text}");
    // 1 s of a pair at 1 ms: 1000 steps x 2 robots.
    let (status, text) = post(s.addr, "/api/simulate", &fleet_toml(2, 1.0));
    assert_eq!(status, 422, "{text}");
    assert!(error_of(&text).contains("2000 robot-steps"), "{text}");
    // A bad request is still a 400, not a cap.
    let (status, _) = post(s.addr, "/api/tune", r#"{"plant": {"name": "nope"}}"#);
    assert_eq!(status, 400);
}

#[test]
fn a_request_past_its_budget_gets_503_and_frees_its_slot() {
    let s = Server::start_with(&["--max-request-seconds", "1", "--max-computations", "1"]);
    let t0 = Instant::now();
    let (status, text) = post(s.addr, "/api/simulate", &long_run());
    let took = t0.elapsed();
    assert_eq!(status, 503, "{text}");
    let e = error_of(&text);
    assert!(
        e.contains("budget of 1 s") && e.contains("--max-request-seconds"),
        "{e}"
    );
    assert!(took < Duration::from_secs(10), "answered after {took:?}");
    // The one compute slot is free again: the run stopped, it does not go on in the
    // background (a tune waiting for it past its own 1 s budget would get 503 "busy").
    let (status, text) = post(s.addr, "/api/tune", TUNE_SIGMA);
    assert_eq!(status, 200, "{text}");
}

#[test]
fn a_client_that_disconnects_frees_its_compute_slot() {
    // Two slots, a budget that does not interfere.
    let s = Server::start_with(&["--max-computations", "2", "--max-request-seconds", "600"]);
    let runs = [start_long_run(s.addr), start_long_run(s.addr)];
    std::thread::sleep(Duration::from_millis(1000));
    // Both slots are held: a tune waits (it is not answered within 1 s) ...
    let mut waiting = TcpStream::connect(s.addr).unwrap();
    write!(
        waiting,
        "POST /api/tune HTTP/1.1\r\nHost: {}\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\n\r\n{TUNE_SIGMA}",
        s.addr,
        TUNE_SIGMA.len()
    )
    .unwrap();
    waiting
        .set_read_timeout(Some(Duration::from_millis(1000)))
        .unwrap();
    let mut buf = [0u8; 64];
    let r = waiting.read(&mut buf);
    assert!(
        matches!(&r, Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut)),
        "answered while both slots should be busy: {r:?}"
    );
    // ... until the two clients go away (and the waiting one too): their runs are stopped.
    drop(runs);
    drop(waiting);
    let t0 = Instant::now();
    let (status, text) = post(s.addr, "/api/tune", TUNE_SIGMA);
    assert_eq!(status, 200, "{text}");
    // Each run alone is many seconds of work; the slots came back at once.
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
}

/// Read until the server closes; the bytes read, or `None` if it did not within 20 s.
fn read_until_closed(s: &mut TcpStream) -> Option<Vec<u8>> {
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        match s.read(&mut buf) {
            Ok(0) => return Some(out),
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => return Some(out),
            Err(_) => return None,
        }
    }
}

#[test]
fn half_sent_headers_and_bodies_are_closed_within_their_timeouts() {
    let s = Server::start_with(&[
        "--header-timeout-seconds",
        "1",
        "--body-timeout-seconds",
        "1",
    ]);
    let bound = Duration::from_secs(3);
    // Half a header; then a connection that sends nothing.
    let mut half = TcpStream::connect(s.addr).unwrap();
    write!(
        half,
        "POST /api/tune HTTP/1.1\r\nHost: {}\r\nContent-Le",
        s.addr
    )
    .unwrap();
    let mut idle = TcpStream::connect(s.addr).unwrap();
    let t0 = Instant::now();
    assert!(
        read_until_closed(&mut half).is_some(),
        "half header still open after 20 s"
    );
    let took = t0.elapsed();
    assert!(
        took < bound && took >= Duration::from_millis(900),
        "{took:?}"
    );
    assert!(read_until_closed(&mut idle).is_some());
    assert!(t0.elapsed() < bound, "{:?}", t0.elapsed());
    // Half a body: 408 with the flag named, and the connection closed.
    let mut body = TcpStream::connect(s.addr).unwrap();
    write!(
        body,
        "POST /api/tune HTTP/1.1\r\nHost: {}\r\nContent-Type: application/json\r\n\
         Content-Length: 100\r\n\r\n{{\"plant\": ",
        s.addr
    )
    .unwrap();
    let t0 = Instant::now();
    let answer = read_until_closed(&mut body).expect("half body still open after 20 s");
    let took = t0.elapsed();
    assert!(
        took < bound && took >= Duration::from_millis(900),
        "{took:?}"
    );
    let (status, text) = parse_answer(&answer);
    assert_eq!(status, 408, "{text}");
    assert!(error_of(&text).contains("--body-timeout-seconds"), "{text}");
    // Whole requests are still served.
    assert_eq!(post(s.addr, "/api/tune", TUNE_SIGMA).0, 200);
}

#[cfg(target_os = "linux")]
fn open_fds(pid: u32) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .count()
}

/// Whether `s` has nothing to read for `wait` (the server neither answered nor closed).
fn silent_for(s: &mut TcpStream, wait: Duration) -> bool {
    s.set_read_timeout(Some(wait)).unwrap();
    let mut buf = [0u8; 64];
    matches!(s.read(&mut buf), Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut))
}

fn tune_request(s: &mut TcpStream, addr: SocketAddr) {
    write!(
        s,
        "POST /api/tune HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\nConnection: close\r\n\r\n{TUNE_SIGMA}",
        TUNE_SIGMA.len()
    )
    .unwrap();
}

#[test]
fn idle_connections_beyond_the_cap_make_room_and_busy_ones_are_kept() {
    let s = Server::start_with(&["--max-connections", "4", "--header-timeout-seconds", "60"]);
    #[cfg(target_os = "linux")]
    let base = open_fds(s.child.id());
    // 4 idle connections fill the cap; 30 more idle ones and half a header follow.
    let mut held: Vec<TcpStream> = (0..4)
        .map(|_| TcpStream::connect(s.addr).unwrap())
        .collect();
    std::thread::sleep(Duration::from_millis(300));
    let mut extra: Vec<TcpStream> = (0..30)
        .map(|_| TcpStream::connect(s.addr).unwrap())
        .collect();
    let mut half = TcpStream::connect(s.addr).unwrap();
    write!(half, "GET / HTTP/1.1\r\nHost: {}\r\nAcc", s.addr).unwrap();
    // A request after them all is served, within the header timeout of none of them.
    let mut req = TcpStream::connect(s.addr).unwrap();
    tune_request(&mut req, s.addr);
    let t0 = Instant::now();
    let answer = read_until_closed(&mut req).expect("not served");
    assert_eq!(parse_answer(&answer).0, 200);
    assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
    // 36 connections were opened; the server holds descriptors for at most 4 (and one it
    // is making room for): the oldest idle ones were closed, which their clients see.
    #[cfg(target_os = "linux")]
    {
        let now = open_fds(s.child.id());
        assert!(
            now <= base + 5,
            "{now} descriptors, {base} before the connections"
        );
    }
    for c in held.iter_mut().chain(extra.iter_mut().take(20)) {
        assert!(read_until_closed(c).is_some());
    }
    drop((held, extra, half));

    // Connections with a request in flight are never closed to make room.
    let s = Server::start_with(&[
        "--max-connections",
        "2",
        "--max-computations",
        "2",
        "--max-request-seconds",
        "600",
    ]);
    let mut runs = [start_long_run(s.addr), start_long_run(s.addr)];
    // Time for both to be read and running (generous: CI machines are loaded).
    std::thread::sleep(Duration::from_millis(3000));
    let mut req = TcpStream::connect(s.addr).unwrap();
    tune_request(&mut req, s.addr);
    assert!(
        silent_for(&mut req, Duration::from_millis(1500)),
        "served beyond the cap"
    );
    for r in &mut runs {
        assert!(
            silent_for(r, Duration::from_millis(10)),
            "a busy connection was closed"
        );
    }
    // Once their clients leave, the runs stop and the waiting request is served.
    drop(runs);
    let answer = read_until_closed(&mut req).expect("not served after the others closed");
    let (status, text) = parse_answer(&answer);
    assert_eq!(status, 200, "{text}");
}

#[test]
fn sigterm_stops_the_server_within_2_s_during_a_long_request() {
    let mut s = Server::start_with(&["--max-request-seconds", "600"]);
    let mut run = start_long_run(s.addr);
    std::thread::sleep(Duration::from_millis(1000));
    let pid = s.child.id().to_string();
    let t0 = Instant::now();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let code = loop {
        if let Some(c) = s.child.try_wait().unwrap() {
            break c;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "still running 2 s after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(code.success(), "{code:?}");
    let mut out = String::new();
    s.child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    assert!(out.contains("stopped"), "{out}");
    // The request in flight was answered (503), not left hanging.
    let answer = read_until_closed(&mut run).expect("the request in flight got no end");
    let (status, text) = parse_answer(&answer);
    assert_eq!(status, 503, "{text}");
    assert!(error_of(&text).contains("shutting down"), "{text}");
}

#[test]
fn serve_flags_out_of_range_are_one_line_errors() {
    for (flag, value, range) in [
        ("--max-request-seconds", "0", "0.1 to 3600 s"),
        ("--max-request-seconds", "-1", "0.1 to 3600 s"),
        ("--header-timeout-seconds", "inf", "0.1 to 600 s"),
        ("--max-connections", "0", "1 to 10000"),
        ("--max-robots", "1", "2 to 100000"),
    ] {
        let out = tandem()
            .args(["serve", "--port", "0", flag, value])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(flag) && err.contains(range), "{err}");
    }
}

/// The CLI and the server parse through the same request types: the same bad field gives
/// the same message, naming the CLI flag and the JSON key.
#[test]
fn cli_and_server_name_a_bad_field_the_same_way() {
    let s = Server::start();
    let cases: [(&[&str], &str, &str, &str); 8] = [
        (
            &["tune", "--plant", "seed-right", "--max-ms", "0.5"],
            "/api/tune",
            r#"{"plant": {"name": "seed-right"}, "max_ms": 0.5}"#,
            "--max-ms / max_ms",
        ),
        (
            &[
                "tune",
                "--plant",
                "seed-right",
                "--gain-tolerance",
                "60",
                "--method",
                "fastest",
            ],
            "/api/tune",
            r#"{"plant": {"name": "seed-right"}, "gain_tolerance": 60, "methods": ["fastest"]}"#,
            "--gain-tolerance / gain_tolerance",
        ),
        (
            &["tune", "--k", "1", "--h", "-0.1", "--T", "1"],
            "/api/tune",
            r#"{"plant": {"k": 1, "h": -0.1, "T": 1}}"#,
            "--h / plant.h",
        ),
        (
            &["tune", "--plant", "seed-right", "--method", "pid"],
            "/api/tune",
            r#"{"plant": {"name": "seed-right"}, "methods": ["pid"]}"#,
            "unknown method 'pid'",
        ),
        (
            &["step", "--plant", "seed-right", "--settling-band", "1.5"],
            "/api/step",
            r#"{"plant": {"name": "seed-right"}, "settling_band": 1.5}"#,
            "--settling-band / settling_band",
        ),
        (
            &["tune", "--plant", "seed-right", "--duration", "1e300"],
            "/api/tune",
            r#"{"plant": {"name": "seed-right"}, "duration": 1e300}"#,
            "--duration / duration",
        ),
        (
            &["tune", "--plant", "seed-right", "--uncertainty", "k=10"],
            "/api/tune",
            r#"{"plant": {"name": "seed-right"}, "uncertainty": "k=10"}"#,
            "--uncertainty / uncertainty",
        ),
        (
            &["region", "--plant", "seed-right", "--sigma=-1"],
            "/api/region",
            r#"{"plant": {"name": "seed-right"}, "sigma": [-1]}"#,
            "--sigma / sigma",
        ),
    ];
    for (args, path, body, needle) in cases {
        let out = tandem().args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        let cli = stderr
            .lines()
            .find_map(|l| l.strip_prefix("error: "))
            .unwrap_or_else(|| panic!("{args:?}: {stderr}"))
            .to_string();
        let (status, text) = post(s.addr, path, body);
        assert_eq!(status, 400, "{path} {body}: {text}");
        let v: Value = serde_json::from_str(&text).unwrap();
        let api = v["error"].as_str().unwrap().to_string();
        assert!(cli.contains(needle), "CLI {args:?}: {cli}");
        assert!(api.contains(needle), "API {body}: {api}");
        // The same words after the field (the CLI may add context before it).
        let tail = |m: &str| m[m.find(needle).unwrap_or(0)..].to_string();
        assert_eq!(tail(&cli), tail(&api), "{args:?} vs {body}");
    }
}
