//! The root finder against independent routes to the same answer.
use num_complex::Complex64;
use tandem_spectrum::{
    count_roots_in_rectangle, rightmost_roots, QuasiPolynomial, RootOptions, Verification,
};

/// Lambert W, branch k, by Halley's iteration from the asymptotic guess
/// `L1 − ln L1`, `L1 = ln z + 2πik` (Corless et al., Adv. Comput. Math. 5, 1996, eq. 4.19).
fn lambert_w(z: Complex64, k: i32) -> Complex64 {
    let l1 = z.ln() + Complex64::new(0.0, 2.0 * std::f64::consts::PI * k as f64);
    let mut w = l1 - l1.ln();
    for _ in 0..100 {
        let ew = w.exp();
        let f = w * ew - z;
        let wp1 = w + 1.0;
        let step = f / (ew * wp1 - (w + 2.0) * f / (2.0 * wp1));
        w -= step;
        if step.norm() < 1e-15 * (1.0 + w.norm()) {
            break;
        }
    }
    w
}

#[test]
fn lambert_w_published_value() {
    // W0(−1) = −0.318131505204764 + 1.337235701430689 i (e.g. DLMF §4.13 / mpmath).
    let w = lambert_w(Complex64::new(-1.0, 0.0), 0);
    assert!((w - Complex64::new(-0.318_131_505_204_764_1, 1.337_235_701_430_689_5)).norm() < 1e-12);
}

#[test]
fn scalar_delay_equation_matches_lambert_w() {
    // s + a e^{−hs} = 0  ⇔  (hs) e^{hs} = −ah  ⇔  s = W_k(−ah)/h for every branch k.
    for &(a, h) in &[(1.0, 1.0), (3.0, 0.2), (0.5, 2.0), (20.0, 0.084)] {
        let qp = QuasiPolynomial::new(vec![0.0, 1.0], vec![a], h).unwrap();
        let re_min = -3.0 / h;
        let sp = rightmost_roots(&qp, &RootOptions::with_re_min(re_min)).unwrap();
        assert!(sp.is_verified(), "{:?}", sp.verification);
        let mut expected: Vec<Complex64> = (-200..=200)
            .map(|k| lambert_w(Complex64::new(-a * h, 0.0), k) / h)
            .filter(|s| s.re > re_min)
            .collect();
        // Branches 0 and −1 coincide for real arguments above −1/e.
        expected.sort_by(|x, y| y.re.total_cmp(&x.re).then(y.im.total_cmp(&x.im)));
        expected.dedup_by(|x, y| (*x - *y).norm() < 1e-9);
        let found: usize = sp.roots.iter().map(|r| r.multiplicity).sum();
        assert_eq!(found, expected.len(), "a={a} h={h}");
        for e in &expected {
            let best = sp
                .roots
                .iter()
                .map(|r| (r.value() - e).norm())
                .fold(f64::MAX, f64::min);
            assert!(
                best < 1e-9 * (1.0 + e.norm()),
                "a={a} h={h}: root {e} missing ({best})"
            );
        }
    }
}

#[test]
fn delay_free_matches_polynomial_roots() {
    // (s+1)(s+2)²(s²+2s+5) = s⁵ + 7s⁴ + 23s³ + 45s² + 48s + 20
    let qp = QuasiPolynomial::new(vec![20.0, 48.0, 45.0, 23.0, 7.0, 1.0], vec![], 0.0).unwrap();
    let sp = rightmost_roots(&qp, &RootOptions::default()).unwrap();
    assert_eq!(sp.verification, Verification::Polynomial);
    let want = [
        (-1.0, 2.0, 1),
        (-1.0, -2.0, 1),
        (-1.0, 0.0, 1),
        (-2.0, 0.0, 2),
    ];
    assert_eq!(sp.roots.len(), 4, "{:?}", sp.roots);
    for (w, r) in want.iter().zip(&sp.roots) {
        assert!(
            (r.re - w.0).abs() < 1e-9 && (r.im - w.1).abs() < 1e-9,
            "{r:?} vs {w:?}"
        );
        assert_eq!(r.multiplicity, w.2);
    }
}

#[test]
fn double_root_of_a_delay_equation() {
    // s + a e^{−hs} has a double root at s = −1/h when a h = 1/e (W0 = W−1 = −1 at −1/e).
    let h = 0.5;
    let a = (-1.0f64).exp() / h;
    let qp = QuasiPolynomial::new(vec![0.0, 1.0], vec![a], h).unwrap();
    let sp = rightmost_roots(&qp, &RootOptions::with_re_min(-8.0)).unwrap();
    let r = sp.roots[0];
    assert_eq!(r.multiplicity, 2, "{:?}", sp.roots);
    assert!((r.re + 1.0 / h).abs() < 1e-7 && r.im.abs() < 1e-12, "{r:?}");
    assert!(sp.is_verified());
}

#[test]
fn pi_loop_spectrum_is_verified_and_counts_agree() {
    // Δ(s) = T s² + s + k e^{−hs}(Kp s + Ki) for the seed-right wheel and moderate gains.
    let (k, h, t, kp, ki) = (1.0646, 0.084, 0.056, 0.3, 5.0);
    let qp = QuasiPolynomial::new(vec![0.0, 1.0, t], vec![k * ki, k * kp], h).unwrap();
    let sp = rightmost_roots(&qp, &RootOptions::default()).unwrap();
    assert!(sp.is_verified(), "{:?}", sp.verification);
    // A second, independent count over a smaller box containing only the dominant roots.
    let sa = sp.spectral_abscissa.unwrap();
    assert!(sa < 0.0);
    let n_right = sp
        .roots
        .iter()
        .filter(|r| r.re > sa - 1.0)
        .map(|r| r.multiplicity)
        .sum::<usize>();
    assert_eq!(
        count_roots_in_rectangle(&qp, sa - 1.0, 1.0, -1e3, 1e3),
        Some(n_right)
    );
    for r in &sp.roots {
        assert!(r.residual < 1e-10, "{r:?}");
    }
}
