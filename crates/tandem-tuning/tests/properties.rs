//! Invariants of the tuning rules over random plants.
use num_complex::Complex64;
use proptest::prelude::*;
use tandem_plant::Fopdt;
use tandem_tuning::rules::{pi_sigma, tune, Method};

fn plant() -> impl Strategy<Value = Fopdt> {
    // Gains 0.1–10, delays 1 ms–1 s, time constants with T/h from 0.1 to 20.
    (0.1f64..10.0, 1e-3f64..1.0, 0.1f64..20.0)
        .prop_map(|(k, h, r)| Fopdt::new(k, h, r * h).unwrap())
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// G → c G must give C → C / c for every rule (each rule is linear in 1/k).
    #[test]
    fn gain_scaling(p in plant(), c in 0.05f64..20.0) {
        let q = Fopdt::new(p.k() * c, p.h(), p.t()).unwrap();
        for m in Method::all_rules() {
            let a = tune(&p, &m).unwrap().gains;
            let b = tune(&q, &m).unwrap().gains;
            prop_assert!(close(a.kp() / c, b.kp(), 1e-9), "{}: {} vs {}", m.name(), a.kp() / c, b.kp());
            prop_assert!(close(a.ki() / c, b.ki(), 1e-9), "{}", m.name());
        }
    }

    /// Time scaling h, T → αh, αT leaves Kp unchanged and divides Ki by α (λ = 3T and τc = h
    /// scale with the plant by default).
    #[test]
    fn time_scaling(p in plant(), alpha in 0.05f64..20.0) {
        let q = Fopdt::new(p.k(), p.h() * alpha, p.t() * alpha).unwrap();
        for m in Method::all_rules() {
            let a = tune(&p, &m).unwrap().gains;
            let b = tune(&q, &m).unwrap().gains;
            prop_assert!(close(a.kp(), b.kp(), 1e-9), "{}", m.name());
            prop_assert!(close(a.ki() / alpha, b.ki(), 1e-9), "{}", m.name());
        }
    }

    /// The PI-sigma design puts a verified triple root at s0: Δ, Δ', Δ'' vanish there
    /// (closed-form derivatives, not the root finder's).
    #[test]
    fn sigma_triple_root(p in plant()) {
        let d = pi_sigma(&p).unwrap();
        prop_assert_eq!(d.numerical_multiplicity, 3);
        let (k, h, t) = (p.k(), p.h(), p.t());
        let s = Complex64::new(d.s0, 0.0);
        let e = (-h * s).exp();
        let n = d.gains().kp() * s + d.gains().ki();
        let f0 = t * s * s + s + k * e * n;
        let f1 = 2.0 * t * s + 1.0 + k * e * (d.gains().kp() - h * n);
        let f2 = 2.0 * t + k * e * (h * h * n - 2.0 * h * d.gains().kp());
        // Scales of the terms in each expression.
        let s0 = (t * s * s).norm() + s.norm();
        let s1 = (2.0 * t * s).norm() + 1.0;
        let s2 = 2.0 * t;
        prop_assert!(f0.norm() < 1e-10 * s0, "{}", f0.norm() / s0);
        prop_assert!(f1.norm() < 1e-10 * s1, "{}", f1.norm() / s1);
        prop_assert!(f2.norm() < 1e-9 * s2, "{}", f2.norm() / s2);
        // And σ* = −s0 scales as 1/h for fixed T/h.
        let q = Fopdt::new(k, 2.0 * h, 2.0 * t).unwrap();
        prop_assert!(close(pi_sigma(&q).unwrap().sigma_star, d.sigma_star / 2.0, 1e-10));
    }
}
