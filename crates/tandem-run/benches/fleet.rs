//! The fleet benchmark (issue 16): the engine alone (`tandem_robot::simulate` with no sink)
//! on the scenes of `bench/scenes/` (written by `bench/fleet_scenes.py`): N differential
//! robots holding a ring on a 20 m circle for 200 s at 1 ms with the safety filter on,
//! N = 10 to 200, and the lattice shuffles of 10, 20 and 50 robots (120 s, every robot
//! starting on another's slot). `bench/fleet.sh` times the same scenes as whole commands.
use std::path::Path;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use tandem_robot::engine::Discard;
use tandem_scenario::{Scenario, ValidScenario};

fn scene(name: &str) -> ValidScenario {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../bench/scenes")
        .join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&p).expect("bench/scenes: run bench/fleet_scenes.py");
    Scenario::parse(&text)
        .and_then(|s| s.validate())
        .expect("valid scene")
}

fn bench(c: &mut Criterion) {
    for (group, names) in [
        (
            "fleet_ring_200s_1ms_safety",
            vec![10usize, 20, 50, 100, 200],
        ),
        ("fleet_shuffle_120s_1ms_safety", vec![10, 20, 50]),
    ] {
        let mut g = c.benchmark_group(group);
        g.sample_size(10);
        for n in names {
            let kind = if group.contains("ring") {
                "ring"
            } else {
                "shuffle"
            };
            let valid = scene(&format!("{kind}_{n}"));
            let s = tandem_robot::simulate(valid.formation(), &mut Discard, |_| {}).expect("runs");
            assert!(s.passed, "{kind} of {n}: {:?}", s.checks);
            g.bench_with_input(BenchmarkId::from_parameter(n), &valid, |b, v| {
                b.iter(|| {
                    tandem_robot::simulate(black_box(v.formation()), &mut Discard, |_| {})
                        .expect("runs")
                })
            });
        }
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
