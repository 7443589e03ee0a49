//! Closed-loop step of the seed-right plant with its PI-sigma gains, exact delay, the way
//! `tandem step` computes it: one fixed-resolution run (what searches call) and the converged
//! response with recorded `y`, `u` (what reports show).
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use tandem_pi::PiGains;
use tandem_plant::{
    continuous_metrics, continuous_response, digital_response, Accuracy, Fopdt, ResponseSpec,
};

fn bench(c: &mut Criterion) {
    let plant = Fopdt::seed_right();
    let gains = PiGains::new(0.293, 5.96).unwrap();
    let spec = ResponseSpec {
        duration: 2.0,
        reference: 1.0,
        disturbance: 0.0,
        band: 0.02,
        record_period: None,
    };
    c.bench_function("step_2s_continuous_metrics_m200", |b| {
        b.iter(|| black_box(continuous_metrics(black_box(&plant), &gains, &spec, 200).unwrap()))
    });
    let recorded = ResponseSpec {
        record_period: Some(1e-3),
        ..spec
    };
    let acc = Accuracy::default();
    c.bench_function("step_2s_continuous_converged_recorded", |b| {
        b.iter(|| {
            black_box(continuous_response(black_box(&plant), &gains, &recorded, &acc).unwrap())
        })
    });
    // What `tandem step --control-period 1e-4 --dt 1e-4` runs (the peer comparison's row).
    let fine = ResponseSpec {
        record_period: Some(1e-4),
        ..spec
    };
    c.bench_function("step_2s_digital_1e-4_recorded", |b| {
        b.iter(|| {
            black_box(digital_response(black_box(&plant), &gains, 1e-4, &fine, &acc).unwrap())
        })
    });
    c.bench_function("step_2s_digital_1ms_converged", |b| {
        b.iter(|| {
            black_box(digital_response(black_box(&plant), &gains, 1e-3, &spec, &acc).unwrap())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
