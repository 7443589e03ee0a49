//! The page in a real browser: headless Chromium (Debian's `chromium`) driven over the
//! DevTools protocol by a minimal client on a WebSocket. The server runs in this process on
//! 127.0.0.1 and a free port; the test sets a plant, drags and clicks the point, presses arrow
//! keys, picks a rule's marker, identifies a CSV and runs a formation, and checks every shown
//! number against the API's answer for the same request (sent from here), that the plots
//! change, that nothing was logged as an error and that no request left for another host.
//! Screenshots go to `target/screenshots/` (or `$TANDEM_SCREENSHOTS`).
//!
//! Chromium missing fails the test, loudly; `TANDEM_SKIP_BROWSER=1` skips it with a notice.
//! `TANDEM_CHROMIUM` names another Chromium binary.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

const FLAGS: [&str; 10] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--remote-debugging-port=0",
    // A container's small /dev/shm must not crash the renderer.
    "--disable-dev-shm-usage",
];

fn chromium() -> Option<PathBuf> {
    let p = std::env::var_os("TANDEM_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    p.exists().then_some(p)
}

/// Chromium with a fresh profile, killed when dropped.
struct Browser {
    child: Child,
    ws_base: String,
    browser_path: String,
    _profile: tempfile::TempDir,
}

impl Browser {
    fn launch(exe: &Path) -> Self {
        let profile = tempfile::tempdir().unwrap();
        let child = Command::new(exe)
            .args(FLAGS)
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("--window-size=1400,1000")
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", exe.display()));
        let file = profile.path().join("DevToolsActivePort");
        let deadline = Instant::now() + Duration::from_secs(60);
        let (port, path) = loop {
            if let Ok(text) = std::fs::read_to_string(&file) {
                let mut lines = text.lines();
                if let (Some(port), Some(path)) = (lines.next(), lines.next()) {
                    if let Ok(port) = port.trim().parse::<u16>() {
                        break (port, path.trim().to_string());
                    }
                }
            }
            assert!(
                Instant::now() < deadline,
                "Chromium wrote no DevToolsActivePort"
            );
            std::thread::sleep(Duration::from_millis(100));
        };
        Self {
            child,
            ws_base: format!("127.0.0.1:{port}"),
            browser_path: path,
            _profile: profile,
        }
    }

    /// A new page target, connected.
    fn page(&self) -> Cdp {
        let mut browser = Cdp::connect(&format!("ws://{}{}", self.ws_base, self.browser_path));
        let t = browser.call("Target.createTarget", json!({"url": "about:blank"}));
        let id = t["targetId"].as_str().unwrap();
        Cdp::connect(&format!("ws://{}/devtools/page/{id}", self.ws_base))
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The DevTools protocol over one WebSocket: commands answered by id, events kept.
struct Cdp {
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    next: u64,
    events: Vec<Value>,
}

impl Cdp {
    fn connect(url: &str) -> Self {
        let (ws, _) = tungstenite::connect(url).unwrap_or_else(|e| panic!("{url}: {e}"));
        if let MaybeTlsStream::Plain(s) = ws.get_ref() {
            s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
        }
        Self {
            ws,
            next: 0,
            events: Vec::new(),
        }
    }

    fn call(&mut self, method: &str, params: Value) -> Value {
        self.next += 1;
        let id = self.next;
        let msg = json!({"id": id, "method": method, "params": params}).to_string();
        self.ws.send(Message::Text(msg.into())).unwrap();
        loop {
            let m = self.ws.read().unwrap();
            let Message::Text(t) = m else { continue };
            let v: Value = serde_json::from_str(t.as_str()).unwrap();
            if v["id"].as_u64() == Some(id) {
                if let Some(e) = v.get("error") {
                    panic!("{method}: {e}");
                }
                return v["result"].clone();
            }
            if v.get("method").is_some() {
                self.events.push(v);
            }
        }
    }

    /// Evaluate a JavaScript expression (awaiting a promise) and return its value.
    fn eval(&mut self, expr: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({"expression": expr, "returnByValue": true, "awaitPromise": true}),
        );
        if let Some(e) = r.get("exceptionDetails") {
            panic!("{expr}: {e}");
        }
        r["result"]["value"].clone()
    }

    /// Wait until `cond` (JavaScript) is true.
    fn wait_for(&mut self, cond: &str, what: &str) {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            if self.eval(&format!("!!({cond})")) == json!(true) {
                return;
            }
            // The page may still be loading: no status element yet is not an error.
            let status = self.eval("(document.getElementById('status') || {}).textContent || ''");
            assert!(
                Instant::now() < deadline,
                "timed out waiting for {what}; status: {status}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Wait for the page's analysis to settle after `updates` updates.
    fn wait_updated(&mut self, after: u64, what: &str) {
        self.wait_for(
            &format!("tandem.updates > {after} && !tandem.busy && !tandem.pending"),
            what,
        );
    }

    fn updates(&mut self) -> u64 {
        self.eval("tandem.updates").as_u64().unwrap()
    }

    /// The centre of an element in CSS pixels.
    fn centre(&mut self, selector: &str) -> (f64, f64) {
        let v = self.eval(&format!(
            "(() => {{ const r = document.querySelector({selector:?}).getBoundingClientRect(); \
             return [r.x + r.width / 2, r.y + r.height / 2]; }})()"
        ));
        (v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
    }

    fn mouse(&mut self, kind: &str, x: f64, y: f64) {
        let buttons = if kind == "mouseReleased" { 0 } else { 1 };
        self.call(
            "Input.dispatchMouseEvent",
            json!({"type": kind, "x": x, "y": y, "button": "left", "buttons": buttons, "clickCount": 1}),
        );
    }

    fn click(&mut self, selector: &str) {
        self.eval(&format!(
            "document.querySelector({selector:?}).scrollIntoView({{block: 'center'}})"
        ));
        let (x, y) = self.centre(selector);
        self.mouse("mousePressed", x, y);
        self.mouse("mouseReleased", x, y);
    }

    fn key(&mut self, key: &str) {
        for kind in ["keyDown", "keyUp"] {
            self.call(
                "Input.dispatchKeyEvent",
                json!({"type": kind, "key": key, "code": key, "windowsVirtualKeyCode": match key {
                    "ArrowLeft" => 37, "ArrowUp" => 38, "ArrowRight" => 39, "ArrowDown" => 40, _ => 0 }}),
            );
        }
    }

    fn screenshot(&mut self, dir: &Path, name: &str) {
        let r = self.call("Page.captureScreenshot", json!({"format": "png"}));
        let png = base64_decode(r["data"].as_str().unwrap());
        assert!(png.starts_with(b"\x89PNG"), "not a PNG");
        std::fs::write(dir.join(format!("{name}.png")), png).unwrap();
    }
}

fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => u32::from(c - b'A'),
            b'a'..=b'z' => u32::from(c - b'a') + 26,
            b'0'..=b'9' => u32::from(c - b'0') + 52,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("bad base64 byte {c}"),
        }
    };
    let bytes: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let data: Vec<u8> = chunk.iter().copied().filter(|&c| c != b'=').collect();
        let mut n = 0u32;
        for (i, &c) in data.iter().enumerate() {
            n |= val(c) << (18 - 6 * i);
        }
        let k = data.len().saturating_sub(1);
        out.extend_from_slice(&n.to_be_bytes()[1..1 + k]);
    }
    out
}

/// The first difference between two JSON values, numbers compared as doubles (the browser
/// sends `0` for the double `0.0`), as a path; `None` when equal.
fn diff(a: &Value, b: &Value, path: &str) -> Option<String> {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            (x.as_f64() != y.as_f64()).then(|| format!("{path}: {x} != {y}"))
        }
        (Value::Array(x), Value::Array(y)) => {
            if x.len() != y.len() {
                return Some(format!("{path}: {} items != {}", x.len(), y.len()));
            }
            x.iter()
                .zip(y)
                .enumerate()
                .find_map(|(i, (u, v))| diff(u, v, &format!("{path}[{i}]")))
        }
        (Value::Object(x), Value::Object(y)) => {
            if x.len() != y.len() {
                return Some(format!("{path}: keys {:?} != {:?}", x.keys(), y.keys()));
            }
            x.iter().find_map(|(k, u)| match y.get(k) {
                Some(v) => diff(u, v, &format!("{path}.{k}")),
                None => Some(format!("{path}.{k}: missing")),
            })
        }
        _ => (a != b).then(|| format!("{path}: {a} != {b}")),
    }
}

#[track_caller]
fn assert_same(a: &Value, b: &Value, what: &str) {
    if let Some(d) = diff(a, b, "") {
        panic!("{what}: {d}");
    }
}

/// One HTTP/1.1 request; returns (status, body).
fn http(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: {}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        if path.starts_with("/api/identify") {
            "text/csv"
        } else if path.starts_with("/api/simulate") {
            "application/toml"
        } else {
            "application/json"
        },
        body.len()
    )
    .unwrap();
    s.write_all(body).unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let text = String::from_utf8(raw).unwrap();
    let (head, body) = text.split_once("\r\n\r\n").unwrap();
    let status = head.split_whitespace().nth(1).unwrap().parse().unwrap();
    (status, body.to_string())
}

fn api(addr: SocketAddr, path: &str, body: &str) -> Value {
    let (status, text) = http(addr, "POST", path, body.as_bytes());
    assert_eq!(status, 200, "{path} {body}: {text}");
    serde_json::from_str(&text).unwrap()
}

/// The metrics table's full-precision values against the design report of the API.
fn check_metrics(page: &mut Cdp, d: &Value, what: &str) {
    let cells = [
        ("m-decay", &d["decay_rate"]),
        ("m-overshoot", &d["step"]["overshoot_pct"]),
        ("m-rise", &d["step"]["rise_time_s"]),
        ("m-settle", &d["step"]["settling_time_s"]),
        ("m-iae", &d["step"]["iae"]),
        ("m-dpeak", &d["disturbance"]["peak_deviation"]),
        ("m-gm", &d["margins"]["gain_margin"]),
        ("m-pm", &d["margins"]["phase_margin_deg"]),
        ("m-dm", &d["margins"]["delay_margin_s"]),
        ("m-ms", &d["margins"]["ms"]),
    ];
    for (id, want) in cells {
        let shown = page.eval(&format!(
            "document.getElementById('{id}').getAttribute('data-value')"
        ));
        let shown = shown.as_str().unwrap();
        match want.as_f64() {
            // The same double: JavaScript's shortest round-trip text parses back exactly.
            Some(w) => assert_eq!(shown.parse::<f64>().ok(), Some(w), "{what}: {id}"),
            None => assert_eq!(shown, "", "{what}: {id}"),
        }
        let text = page.eval(&format!("document.getElementById('{id}').textContent"));
        assert!(
            !text.as_str().unwrap().contains("NaN"),
            "{what}: {id} {text}"
        );
    }
}

/// The design the page shows, asked of the API from here.
fn api_design(page: &mut Cdp, addr: SocketAddr) -> Value {
    let req = page.eval("JSON.stringify(tandem.request)");
    let v = api(addr, "/api/tune", req.as_str().unwrap());
    v["designs"][0].clone()
}

fn step_path(page: &mut Cdp) -> String {
    page.eval("document.getElementById('curve-step').getAttribute('d')")
        .as_str()
        .unwrap()
        .to_string()
}

#[test]
fn the_page_tunes_by_clicking_with_the_api_numbers() {
    if std::env::var("TANDEM_SKIP_BROWSER").as_deref() == Ok("1") {
        eprintln!("NOTICE: browser test skipped (TANDEM_SKIP_BROWSER=1)");
        return;
    }
    let Some(exe) = chromium() else {
        panic!(
            "Chromium not found at /usr/bin/chromium (or $TANDEM_CHROMIUM): install it with \
             `apt-get install -y chromium`, or set TANDEM_SKIP_BROWSER=1 to skip this test"
        );
    };
    let shots = std::env::var_os("TANDEM_SCREENSHOTS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/screenshots"));
    std::fs::create_dir_all(&shots).unwrap();

    let server = tandem_web::spawn(&tandem_web::ServeOptions {
        bind: [127, 0, 0, 1].into(),
        port: 0,
    })
    .unwrap();
    let addr = server.addr();
    let origin = server.url();
    let browser = Browser::launch(&exe);
    let mut page = browser.page();
    for domain in ["Page", "Runtime", "Log", "Network"] {
        page.call(&format!("{domain}.enable"), json!({}));
    }
    page.call(
        "Emulation.setDeviceMetricsOverride",
        json!({"width": 1400, "height": 1000, "deviceScaleFactor": 1, "mobile": false}),
    );
    page.call("Page.navigate", json!({"url": format!("{origin}/")}));
    page.wait_for(
        "window.tandem && tandem.updates >= 1 && !tandem.busy",
        "the first analysis",
    );
    // The seed plant's PI-sigma design, as the API gives it.
    let d = api_design(&mut page, addr);
    assert_eq!(d["method"], "sigma");
    check_metrics(&mut page, &d, "seed-right sigma");
    page.screenshot(&shots, "01-seed-right-sigma");

    // A custom plant, typed in.
    let n = page.updates();
    page.eval(
        "(() => { for (const [id, v] of [['plant-k', '1.5'], ['plant-h', '0.08'], ['plant-T', '0.3']]) { \
           const e = document.getElementById(id); e.value = v; e.dispatchEvent(new Event('input')); } })()",
    );
    page.click("#apply-plant");
    page.wait_updated(n, "the custom plant");
    assert_eq!(page.eval("tandem.plantInfo.k"), json!(1.5));
    assert_eq!(page.eval("tandem.plantInfo.name"), json!("custom"));
    let region = api(
        addr,
        "/api/region",
        r#"{"plant": {"k": 1.5, "h": 0.08, "T": 0.3}, "methods": ["all", "fastest"]}"#,
    );
    assert_same(
        &page.eval("tandem.region"),
        &region,
        "the page's region is the API's",
    );
    let markers = page
        .eval("[...document.querySelectorAll('.marker')].map(m => m.getAttribute('data-method'))");
    for m in ["sigma", "lambda", "haalman", "simc", "amigo", "fastest"] {
        assert!(
            markers.as_array().unwrap().contains(&json!(m)),
            "no {m} marker: {markers}"
        );
    }
    let d = api_design(&mut page, addr);
    check_metrics(&mut page, &d, "custom sigma");
    let before = step_path(&mut page);

    // Drag the point from the sigma design towards larger gains.
    let n = page.updates();
    let (x0, y0) = page.centre("#gain-point");
    page.mouse("mousePressed", x0, y0);
    for i in 1..=10 {
        let f = f64::from(i);
        page.mouse("mouseMoved", x0 + 4.0 * f, y0 - 3.0 * f);
    }
    page.mouse("mouseReleased", x0 + 40.0, y0 - 30.0);
    page.wait_updated(n, "the drag");
    assert_eq!(page.eval("tandem.method"), json!("manual"));
    let d = api_design(&mut page, addr);
    assert_eq!(d["method"], "manual");
    assert_eq!(
        Some(d["kp"].as_f64().unwrap()),
        page.eval("tandem.kp").as_f64()
    );
    check_metrics(&mut page, &d, "after the drag");
    let after = step_path(&mut page);
    assert_ne!(before, after, "the step plot did not change");
    let points = after.matches('L').count() + 1;
    let series = page
        .eval("tandem.step.series[0].t.length")
        .as_u64()
        .unwrap() as usize;
    assert_eq!(points, series);
    assert!(series <= 2000);
    let ms = page.eval("tandem.lastUpdateMs").as_f64().unwrap();
    println!("drag: metrics and plots updated {ms:.1} ms after the last move (not asserted: benches measure speed)");
    page.screenshot(&shots, "02-custom-plant-dragged");

    // The arrow keys move the focused point by 1 % of the axis.
    let kp0 = page.eval("tandem.kp").as_f64().unwrap();
    let n = page.updates();
    page.eval("document.getElementById('gain-point').focus()");
    page.key("ArrowRight");
    page.key("ArrowRight");
    page.wait_updated(n, "the arrow keys");
    let kp1 = page.eval("tandem.kp").as_f64().unwrap();
    assert!(kp1 > kp0, "ArrowRight did not raise Kp ({kp0} -> {kp1})");
    let d = api_design(&mut page, addr);
    check_metrics(&mut page, &d, "after the arrow keys");

    // Keep it, choose the lambda marker: two curves overlaid, the lambda numbers shown.
    page.click("#keep");
    let n = page.updates();
    page.click(".marker[data-method=lambda]");
    page.wait_updated(n, "the lambda marker");
    assert_eq!(page.eval("tandem.method"), json!("lambda"));
    let d = api_design(&mut page, addr);
    assert_eq!(d["method"], "lambda");
    check_metrics(&mut page, &d, "lambda");
    let curves = page.eval("document.querySelectorAll('#plot-step path[stroke-width]').length");
    assert!(curves.as_u64().unwrap() >= 3, "{curves}");
    // Export: the tune --json contract, exactly the API's text.
    let exported = page.eval("tandem.tuneText");
    let req = page.eval("JSON.stringify(tandem.request)");
    let (_, text) = http(addr, "POST", "/api/tune", req.as_str().unwrap().as_bytes());
    assert_eq!(exported.as_str().unwrap(), text);
    page.screenshot(&shots, "03-compare-lambda");

    // A CSV, identified.
    let truth = tandem_plant::Fopdt::new(1.2, 0.06, 0.25).unwrap();
    let mut spec = tandem_ident::synth::SynthSpec::step(truth);
    spec.noise = 0.005;
    let data = tandem_ident::synth::synthesize(&spec).unwrap();
    let csv = tandem_ident::synth::to_csv(&data);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("wheel.csv");
    std::fs::write(&file, &csv).unwrap();
    let doc = page.call("DOM.getDocument", json!({}));
    let node = page.call(
        "DOM.querySelector",
        json!({"nodeId": doc["root"]["nodeId"], "selector": "#csv-file"}),
    );
    page.call(
        "DOM.setFileInputFiles",
        json!({"files": [file.to_str().unwrap()], "nodeId": node["nodeId"]}),
    );
    page.wait_for(
        "tandem.ident && !document.getElementById('ident').hidden",
        "the identification",
    );
    let id = api(addr, "/api/identify?series=1", &csv);
    assert_same(
        &page.eval("tandem.ident.plant"),
        &id["plant"],
        "identified plant",
    );
    assert_same(
        &page.eval("tandem.ident.fit_percent"),
        &id["fit_percent"],
        "fit",
    );
    let n = page.updates();
    page.click("#use-ident");
    page.wait_updated(n, "the identified plant");
    assert_same(
        &page.eval("tandem.plantInfo.k"),
        &id["plant"]["k"],
        "plant k",
    );
    page.screenshot(&shots, "04-identified");

    // The formation tab: the default scenario, run.
    page.click("#tab-formation");
    page.wait_for(
        "document.getElementById('scenario').value.length > 100",
        "the default scenario",
    );
    page.click("#run-sim");
    page.wait_for("tandem.sim", "the formation run");
    let toml = page.eval("document.getElementById('scenario').value");
    let sim = api(addr, "/api/simulate", toml.as_str().unwrap());
    let mut shown = page.eval("tandem.sim.summary");
    let mut want_summary = sim["summary"].clone();
    for k in ["compute_time_s", "sink_time_s"] {
        shown[k] = Value::Null;
        want_summary[k] = Value::Null;
    }
    assert_same(&shown, &want_summary, "formation summary");
    assert_same(
        &page.eval("tandem.sim.timeseries"),
        &sim["timeseries"],
        "formation timeseries",
    );
    let verdict = page.eval("document.getElementById('verdict').textContent");
    let want = sim["summary"]["verdict"].as_str().unwrap().to_uppercase();
    assert!(verdict.as_str().unwrap().contains(&want), "{verdict}");
    page.click("#play");
    std::thread::sleep(Duration::from_millis(500));
    let i = page.eval("Number(document.getElementById('time-slider').value)");
    assert!(i.as_u64().unwrap() > 0, "the animation did not move");
    page.screenshot(&shots, "05-formation");

    // Nothing logged as an error, no request beyond the server.
    let page_errors = page.eval("tandem.errors");
    assert_eq!(page_errors, json!([]), "the page reported errors");
    let mut bad = Vec::new();
    let mut requests = 0;
    for e in &page.events {
        let m = e["method"].as_str().unwrap_or("");
        let p = &e["params"];
        match m {
            "Runtime.exceptionThrown" => bad.push(format!("exception: {p}")),
            "Runtime.consoleAPICalled" if p["type"] == "error" || p["type"] == "warning" => {
                bad.push(format!("console.{}: {}", p["type"], p["args"]))
            }
            "Log.entryAdded" if p["entry"]["level"] == "error" => {
                bad.push(format!("log: {}", p["entry"]))
            }
            "Network.requestWillBeSent" => {
                requests += 1;
                let url = p["request"]["url"].as_str().unwrap_or("");
                let ours = url.starts_with(&format!("{origin}/"))
                    || url.starts_with("data:")
                    || url.starts_with("blob:");
                if !ours {
                    bad.push(format!("request to {url}"));
                }
            }
            _ => {}
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
    assert!(
        requests >= 10,
        "only {requests} requests seen: is Network.enable working?"
    );
    println!(
        "{requests} requests, all to {origin}; screenshots in {}",
        shots.display()
    );
    drop(page);
    drop(browser);
    server.stop().unwrap();
}
