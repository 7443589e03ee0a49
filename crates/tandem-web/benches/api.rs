//! Latency of the API over HTTP on loopback, as the page sees it (a new connection per
//! request, the answer read to its end): `/api/tune` for one design, `/api/region` with the
//! default five levels and the five rules marked, and `/api/step` for the manual gains the
//! page sends on every move of the point. Targets (issue 12): tune <= 20 ms, region <= 30 ms.
//!
//! `cargo bench -p tandem-web --bench api`
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};

use criterion::{criterion_group, criterion_main, Criterion};

fn post(addr: SocketAddr, path: &str, body: &str) -> usize {
    let mut s = TcpStream::connect(addr).unwrap();
    write!(
        s,
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    assert!(raw.starts_with(b"HTTP/1.1 200"), "{path} {body}");
    raw.len()
}

fn bench(c: &mut Criterion) {
    let server = tandem_web::spawn(&tandem_web::ServeOptions {
        bind: [127, 0, 0, 1].into(),
        port: 0,
    })
    .unwrap();
    let addr = server.addr();
    let mut g = c.benchmark_group("api");
    g.sample_size(30);
    for (name, path, body) in [
        (
            "tune_sigma",
            "/api/tune",
            r#"{"plant": {"name": "seed-right"}, "methods": ["sigma"]}"#,
        ),
        (
            "tune_manual",
            "/api/tune",
            r#"{"plant": {"name": "seed-right"}, "methods": ["manual"], "kp": 0.2, "ki": 3}"#,
        ),
        (
            "region_default",
            "/api/region",
            r#"{"plant": {"name": "seed-right"}}"#,
        ),
        (
            "step_manual",
            "/api/step",
            r#"{"plant": {"name": "seed-right"}, "methods": ["manual"], "kp": 0.2, "ki": 3}"#,
        ),
    ] {
        g.bench_function(name, |b| b.iter(|| post(addr, path, body)));
    }
    g.finish();
    drop(server);
}

criterion_group!(benches, bench);
criterion_main!(benches);
