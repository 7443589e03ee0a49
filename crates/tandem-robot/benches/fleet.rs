//! The fleet benchmark (issues 10 and 16): N differential robots (the paper's build, PI-sigma
//! wheels) holding a ring formation on a circle, 200 s at a 1 ms step, the safety filter on,
//! for N = 2 to 200; and the 20-robot lattice shuffle (every robot starts on another's
//! slot). `bench/fleet.sh` times the same scenes as whole commands.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use tandem_robot::engine::Discard;
use tandem_robot::safety::SafetyFilter;
use tandem_robot::shape::{Orientation, ShapeGains, ShapeTarget};
use tandem_robot::{FormationConfig, InnerLoop, Law, PlanarPath, Thresholds};

#[path = "../tests/common/mod.rs"]
mod common;

/// N robots on a ring of radius 0.2 N m (0.63 m apart or more), starting 5 cm off their
/// places, following a 20 m circle.
fn ring(n: usize) -> FormationConfig {
    let rho = 0.2 * n as f64;
    let offsets: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            [rho * a.cos(), rho * a.sin()]
        })
        .collect();
    let robots = offsets
        .iter()
        .enumerate()
        .map(|(i, o)| {
            common::diff(
                &format!("r{i}"),
                20.0 + o[1] + 0.05,
                -o[0],
                std::f64::consts::FRAC_PI_2,
            )
        })
        .collect();
    FormationConfig {
        duration: 200.0,
        step: 1e-3,
        control_period: 1e-3,
        sample_period: 1e-2,
        inner_loop: InnerLoop::Pi,
        trajectory: PlanarPath::Circle {
            center: [0.0, 0.0],
            radius: 20.0,
            omega: 0.005,
            phase: 0.0,
        },
        law: Law::Slots {
            target: ShapeTarget::new(offsets, Orientation::Path).expect("offsets"),
            gains: ShapeGains::new(&[0.5], n).expect("gains"),
        },
        robots,
        safety: Some(SafetyFilter::new(0.05, 2.0).expect("filter")),
        settling_time: 20.0,
        seed: 1,
        thresholds: Thresholds::default(),
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("fleet_200s_1ms_safety");
    g.sample_size(10);
    for n in [2usize, 5, 10, 20, 50, 100, 200] {
        let valid = ring(n).validate().expect("valid");
        let s = tandem_robot::simulate(&valid, &mut Discard, |_| {}).expect("runs");
        assert!(!s.collision, "ring of {n} collides");
        g.bench_with_input(BenchmarkId::from_parameter(n), &valid, |b, v| {
            b.iter(|| tandem_robot::simulate(black_box(v), &mut Discard, |_| {}).expect("runs"))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
