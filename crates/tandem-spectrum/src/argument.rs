//! Argument-principle root count: the number of zeros of `f` inside a closed contour equals
//! the winding number of `f` along it, `(1/2π) Δ arg f`.

use num_complex::Complex64;

use crate::QuasiPolynomial;

const MAX_DEPTH: u32 = 40;
const MAX_ARG_STEP: f64 = std::f64::consts::FRAC_PI_4;

/// Δ arg f along the segment `a → b` with adaptive bisection, so no step turns by more than
/// π/4; `None` when `f` vanishes (numerically) on the segment.
fn arg_change(
    qp: &QuasiPolynomial,
    a: Complex64,
    fa: Complex64,
    b: Complex64,
    fb: Complex64,
    depth: u32,
) -> Option<f64> {
    let step = (fb / fa).arg();
    if step.abs() <= MAX_ARG_STEP {
        return Some(step);
    }
    if depth >= MAX_DEPTH {
        return None;
    }
    let m = 0.5 * (a + b);
    let fm = qp.eval(m);
    if fm.norm() == 0.0 || !fm.norm().is_finite() {
        return None;
    }
    Some(arg_change(qp, a, fa, m, fm, depth + 1)? + arg_change(qp, m, fm, b, fb, depth + 1)?)
}

/// Number of roots (with multiplicity) of `qp` in the open rectangle
/// `re_lo < Re s < re_hi`, `im_lo < Im s < im_hi`, by the argument principle.
///
/// Each edge starts from a sampling fine enough that `e^{−hs}` turns by at most π/8 between
/// samples, then bisects adaptively. Returns `None` when a root lies on (or numerically at)
/// the contour, or the winding number is not close to an integer; move the contour then.
#[must_use]
pub fn count_roots_in_rectangle(
    qp: &QuasiPolynomial,
    re_lo: f64,
    re_hi: f64,
    im_lo: f64,
    im_hi: f64,
) -> Option<usize> {
    let finite = [re_lo, re_hi, im_lo, im_hi].iter().all(|v| v.is_finite());
    if !(finite && re_lo < re_hi && im_lo < im_hi) {
        return None;
    }
    let corners = [
        Complex64::new(re_lo, im_lo),
        Complex64::new(re_hi, im_lo),
        Complex64::new(re_hi, im_hi),
        Complex64::new(re_lo, im_hi),
    ];
    let mut total = 0.0;
    for e in 0..4 {
        let (a, b) = (corners[e], corners[(e + 1) % 4]);
        let len = (b - a).norm();
        let pieces =
            ((len * qp.h() / (std::f64::consts::PI / 8.0)).ceil() as usize).clamp(64, 200_000);
        let mut prev = a;
        let mut fprev = qp.eval(a);
        if fprev.norm() == 0.0 || !fprev.norm().is_finite() {
            return None;
        }
        for k in 1..=pieces {
            let z = a + (b - a) * (k as f64 / pieces as f64);
            let fz = qp.eval(z);
            if fz.norm() == 0.0 || !fz.norm().is_finite() {
                return None;
            }
            total += arg_change(qp, prev, fprev, z, fz, 0)?;
            prev = z;
            fprev = fz;
        }
    }
    let w = total / (2.0 * std::f64::consts::PI);
    let n = w.round();
    ((w - n).abs() < 0.05 && n >= 0.0).then_some(n as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_polynomial_roots() {
        // (s+1)(s+2)(s-3) = s^3 - 7s - 6
        let qp = QuasiPolynomial::new(vec![-6.0, -7.0, 0.0, 1.0], vec![], 0.0).unwrap();
        assert_eq!(count_roots_in_rectangle(&qp, -5.0, 5.0, -1.0, 1.0), Some(3));
        assert_eq!(count_roots_in_rectangle(&qp, -1.5, 5.0, -1.0, 1.0), Some(2));
        assert_eq!(count_roots_in_rectangle(&qp, 0.0, 5.0, -1.0, 1.0), Some(1));
        // A root on the contour is reported, not miscounted.
        assert_eq!(count_roots_in_rectangle(&qp, -1.0, 5.0, -1.0, 1.0), None);
    }
}
