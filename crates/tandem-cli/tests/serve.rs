//! `tandem serve`: the JSON API answers what the CLI's `--json` prints (the CLI run as a
//! separate process is the independent route), bad requests get one-line 400s, oversized
//! ones 413, 50 concurrent clients all get the right answer, and Ctrl-C stops the server.
//! Every server here binds 127.0.0.1 on a free port.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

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
        let mut child = tandem()
            .args(["serve", "--port", "0"])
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
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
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
            "needs \\\"kp\\\"",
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
