//! Identification speed (issue 8 targets on this 2-core machine): a 1,500-sample step
//! record ≤ 0.05 s; 1e6 samples ≤ 2 s; 5e6 samples ≤ 10 s (peak memory: see
//! `bench/peers/ident_scale.py`, which measures the CLI's RSS). Also the model evaluation
//! that dominates the cost.
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::time::Duration;
use tandem_ident::model::ZohDelay;
use tandem_ident::synth::{synthesize, Signal, SynthSpec};
use tandem_ident::{identify, IdentOptions};
use tandem_plant::Fopdt;

fn long_record(samples: usize) -> tandem_ident::Dataset {
    let truth = Fopdt::seed_right();
    synthesize(&SynthSpec {
        signal: Signal::Prbs,
        duration: (samples - 1) as f64 * 1e-3,
        prbs_period: Some(0.05),
        noise: 0.01 * truth.k(),
        u0: 3.0,
        y0: 1.2,
        seed: 1,
        ..SynthSpec::step(truth)
    })
    .expect("valid synthetic spec")
}

fn bench(c: &mut Criterion) {
    let truth = Fopdt::seed_right();
    let data = synthesize(&SynthSpec {
        u0: 3.0,
        y0: 1.2,
        noise: 0.01 * truth.k(),
        seed: 1,
        ..SynthSpec::step(truth)
    })
    .expect("valid synthetic spec");
    let opts = IdentOptions::default();
    let mut g = c.benchmark_group("identify");
    g.sample_size(20);
    g.bench_function("step_1500_samples", |b| {
        b.iter(|| identify(black_box(&data), &opts, |_, _| {}).expect("identifies"))
    });
    let du: Vec<f64> = data.u().iter().map(|u| u - 3.0).collect();
    g.bench_function("projected_cost_1500_samples", |b| {
        let z = ZohDelay::new(1e-3, 0.0843, 0.0561);
        b.iter(|| z.sums(black_box(&du), data.y()))
    });
    g.finish();
    let mut g = c.benchmark_group("identify_long");
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(100));
    g.measurement_time(Duration::from_secs(5));
    for samples in [1_000_000, 5_000_000] {
        let d = long_record(samples);
        g.bench_function(format!("prbs_{samples}_samples"), |b| {
            b.iter(|| identify(black_box(&d), &opts, |_, _| {}).expect("identifies"))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
