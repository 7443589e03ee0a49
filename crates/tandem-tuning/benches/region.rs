//! Five-level D-partition region (σ = 0, ¼, ½, ¾, 0.95 of σ*) for the seed-right wheel,
//! each level including its root-count check.
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use tandem_plant::Fopdt;
use tandem_tuning::rules::pi_sigma;
use tandem_tuning::stability_region;

fn bench(c: &mut Criterion) {
    let plant = Fopdt::seed_right();
    let star = pi_sigma(&plant).unwrap().sigma_star;
    let levels = [0.0, 0.25 * star, 0.5 * star, 0.75 * star, 0.95 * star];
    c.bench_function("region_5_levels", |b| {
        b.iter(|| {
            for &s in &levels {
                black_box(stability_region(black_box(&plant), s).unwrap());
            }
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
