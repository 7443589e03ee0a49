//! The issue-10 benchmark: N differential robots (the paper's build, PI-sigma wheels) in a
//! ring formation on a circle, 200 s at a 1 ms step, the safety filter on; N = 2, 5, 10, 20.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use tandem_robot::cascade::fleet::{simulate_fleet, FleetConfig, FleetLaw, VehicleSetup};
use tandem_robot::cascade::Discard;
use tandem_robot::safety::SafetyFilter;
use tandem_robot::shape::{Orientation, ShapeGains, ShapeTarget};
use tandem_robot::PlanarPath;

#[path = "../tests/common/mod.rs"]
mod common;

/// N robots on a ring of radius 0.2 N m (0.63 m apart or more), starting 5 cm off their
/// places, following a 20 m circle.
fn ring(n: usize) -> FleetConfig {
    let base = common::paper_config();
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
            let mut r = base.robots[0].clone();
            r.name = format!("r{i}");
            r.point = [20.0 + o[1] + 0.05, -o[0]];
            r.heading = std::f64::consts::FRAC_PI_2;
            VehicleSetup::Differential(r)
        })
        .collect();
    FleetConfig {
        duration: 200.0,
        step: 1e-3,
        control_period: 1e-3,
        sample_period: 1e-2,
        inner_loop: base.inner_loop,
        trajectory: PlanarPath::Circle {
            center: [0.0, 0.0],
            radius: 20.0,
            omega: 0.005,
            phase: 0.0,
        },
        law: FleetLaw::Shape {
            target: ShapeTarget::new(offsets, Orientation::Path).expect("offsets"),
            gains: ShapeGains::new(&[0.5], n).expect("gains"),
        },
        robots,
        safety: Some(SafetyFilter::new(0.05, 2.0).expect("filter")),
        settling_time: 20.0,
        seed: 1,
        thresholds: Default::default(),
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("fleet_200s_1ms_safety");
    g.sample_size(10);
    for n in [2usize, 5, 10, 20] {
        let valid = ring(n).validate().expect("valid");
        let s = simulate_fleet(&valid, &mut Discard, |_| {}).expect("runs");
        assert!(!s.collision, "ring of {n} collides");
        g.bench_with_input(BenchmarkId::from_parameter(n), &valid, |b, v| {
            b.iter(|| simulate_fleet(black_box(v), &mut Discard, |_| {}).expect("runs"))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
