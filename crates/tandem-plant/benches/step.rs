//! 2 s closed-loop step of the seed-right plant at 1e-4 s (20 000 samples), exact delay.
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use tandem_pi::{PiConfig, PiGains};
use tandem_plant::{
    sim::simulate_loop_with, simulate_loop, simulate_loop_into, Fopdt, LoopResponse, LoopSpec,
};

fn bench(c: &mut Criterion) {
    let plant = Fopdt::seed_right();
    let cfg = PiConfig::new(PiGains::new(0.293, 5.96).unwrap(), 1e-4).unwrap();
    let spec = LoopSpec::servo(2.0, 1e-4);
    c.bench_function("step_2s_dt1e-4_metrics_only", |b| {
        b.iter(|| {
            let mut iae = 0.0;
            simulate_loop_with(black_box(&plant), &cfg, &spec, |_, r, y, _| {
                iae += (r - y).abs()
            })
            .unwrap();
            black_box(iae)
        })
    });
    c.bench_function("step_2s_dt1e-4_recorded", |b| {
        b.iter(|| black_box(simulate_loop(black_box(&plant), &cfg, &spec).unwrap()))
    });
    let mut buf = LoopResponse::default();
    c.bench_function("step_2s_dt1e-4_recorded_reused_buffers", |b| {
        b.iter(|| {
            simulate_loop_into(black_box(&plant), &cfg, &spec, &mut buf).unwrap();
            black_box(buf.y.last().copied())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
