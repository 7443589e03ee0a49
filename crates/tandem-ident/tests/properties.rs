//! Invariants of the identification model and estimator.
use proptest::prelude::*;
use tandem_ident::model::unit_response;
use tandem_ident::synth::{synthesize, SynthSpec};
use tandem_ident::{identify, Dataset, IdentOptions};
use tandem_plant::Fopdt;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Time scaling: stretching the grid, h and T by α leaves the sampled response unchanged;
    /// the model is linear in the input (superposition of two PRBS-like inputs).
    #[test]
    fn unit_response_time_scaling_and_superposition(
        h in 0.0f64..0.3, tc in 0.005f64..0.5, alpha in 0.1f64..10.0, seed in 0u64..1000,
    ) {
        let n = 400;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3 * (1.0 + 0.3 * ((i * 31 % 7) as f64) / 7.0)).collect();
        let t: Vec<f64> = t.iter().scan(0.0, |s, &d| { *s += d; Some(*s) }).collect();
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let mut level = || { state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); ((state >> 33) % 5) as f64 - 2.0 };
        let u1: Vec<f64> = (0..n).map(|i| if i % 40 == 0 { level() } else { 0.0 }).scan(0.0, |s, d| { if d != 0.0 { *s = d; } Some(*s) }).collect();
        let u2: Vec<f64> = (0..n).map(|i| ((i / 25) % 2) as f64).collect();
        let (mut a, mut b, mut c, mut d) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        unit_response(&t, &u1, h, tc, &mut a);
        let ts: Vec<f64> = t.iter().map(|x| alpha * x).collect();
        unit_response(&ts, &u1, alpha * h, alpha * tc, &mut b);
        for (x, y) in a.iter().zip(&b) {
            prop_assert!((x - y).abs() < 1e-9, "{x} vs {y}");
        }
        unit_response(&t, &u2, h, tc, &mut c);
        let sum: Vec<f64> = u1.iter().zip(&u2).map(|(p, q)| 2.0 * p - 3.0 * q).collect();
        unit_response(&t, &sum, h, tc, &mut d);
        for j in 0..n {
            prop_assert!((d[j] - (2.0 * a[j] - 3.0 * c[j])).abs() < 1e-9);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(6))]

    /// Scaling the output by c scales the identified k and offset by c and leaves h, T alone.
    #[test]
    fn output_scaling_scales_only_k(c in 0.2f64..5.0) {
        let truth = Fopdt::seed_left();
        let spec = SynthSpec { noise: 0.01, y0: 0.4, seed: 3, ..SynthSpec::step(truth) };
        let d = synthesize(&spec).unwrap();
        let ys: Vec<f64> = d.y().iter().map(|y| c * y).collect();
        let ds = Dataset::new(d.t().to_vec(), d.u().to_vec(), ys, "scaled").unwrap();
        let opts = IdentOptions::default();
        let a = identify(&d, &opts, |_, _| {}).unwrap();
        let b = identify(&ds, &opts, |_, _| {}).unwrap();
        prop_assert!((b.plant.k() / (c * a.plant.k()) - 1.0).abs() < 1e-6);
        prop_assert!((b.plant.h() - a.plant.h()).abs() < 1e-6);
        prop_assert!((b.plant.t() / a.plant.t() - 1.0).abs() < 1e-5);
        prop_assert!((b.offsets.y0 - c * a.offsets.y0).abs() < 1e-6 * c.max(1.0));
    }
}
