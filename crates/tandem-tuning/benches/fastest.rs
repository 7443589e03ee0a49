//! `fastest` per seed plant (target ≤ 1 s), the robust variant over k ± 10 %, h ± 20 %,
//! T ± 20 % (target ≤ 10 s), and the worst-case analysis of one design over that box; an Ms
//! limit that never binds (`max_ms = 1e300`, target ≤ 2x `fastest_seed_right`) and PI-sigma
//! under `Ms ≤ 1.3` (the README's example).
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use std::time::Duration;
use tandem_plant::Fopdt;
use tandem_tuning::rules::sigma_max_ms;
use tandem_tuning::{fastest, worst_case, FastestSpec, PlantBox};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("fastest");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for (name, p) in [
        ("seed_right", Fopdt::seed_right()),
        ("seed_left", Fopdt::seed_left()),
    ] {
        g.bench_function(format!("fastest_{name}"), |b| {
            b.iter(|| black_box(fastest(black_box(&p), &FastestSpec::default()).unwrap()))
        });
    }
    let p = Fopdt::seed_right();
    let loose = FastestSpec {
        max_ms: Some(1e300),
        ..FastestSpec::default()
    };
    g.bench_function("fastest_seed_right_max_ms_1e300", |b| {
        b.iter(|| black_box(fastest(black_box(&p), &loose).unwrap()))
    });
    g.bench_function("sigma_max_ms_1_3_seed_right", |b| {
        b.iter(|| black_box(sigma_max_ms(black_box(&p), 1.3).unwrap()))
    });
    let bx = PlantBox::relative(&p, 0.1, 0.2, 0.2).unwrap();
    let spec = FastestSpec {
        uncertainty: Some(bx),
        ..FastestSpec::default()
    };
    g.sample_size(10).measurement_time(Duration::from_secs(60));
    g.bench_function("fastest_robust_seed_right", |b| {
        b.iter(|| black_box(fastest(black_box(&p), &spec).unwrap()))
    });
    let (gains, _) = fastest(&p, &spec).unwrap();
    g.bench_function("worst_case_seed_right", |b| {
        b.iter(|| black_box(worst_case(&gains, &bx, 0.02, 32).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
