//! Rightmost roots of the seed-right PI loop, Δ(s) = T s² + s + k e^{−hs}(Kp s + Ki),
//! over the default region Re s > −2/h, including the argument-principle verification.
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use tandem_spectrum::{rightmost_roots, QuasiPolynomial, RootOptions};

fn bench(c: &mut Criterion) {
    let (k, h, t, kp, ki) = (1.0646, 0.084, 0.056, 0.293, 5.96);
    let qp = QuasiPolynomial::new(vec![0.0, 1.0, t], vec![k * ki, k * kp], h).unwrap();
    c.bench_function("rightmost_roots_pi_loop", |b| {
        b.iter(|| black_box(rightmost_roots(black_box(&qp), &RootOptions::default()).unwrap()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
