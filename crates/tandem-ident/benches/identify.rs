//! Identification of a 1,500-sample step record (1.5 s at 1 kHz, 1 % noise, offsets): the
//! issue's target is under 0.3 s. Also the exact-delay model evaluation that dominates the cost.
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use tandem_ident::synth::{synthesize, SynthSpec};
use tandem_ident::{identify, IdentOptions};
use tandem_plant::Fopdt;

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
    g.bench_function("step_1500_samples_pso_lm", |b| {
        b.iter(|| identify(black_box(&data), &opts, |_, _| {}).expect("identifies"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
