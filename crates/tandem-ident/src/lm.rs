//! Levenberg–Marquardt least squares with box constraints (Marquardt, *J. SIAM* 11(2), 1963;
//! Moré's scaling, 1978): solve `(JᵀJ + λ diag(JᵀJ)) δ = −Jᵀr`, accept the step if the
//! sum of squares falls (then λ /= 3), else λ *= 2; steps are projected onto the box.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Outcome of a refinement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LmResult {
    /// Parameters at the end.
    pub params: Vec<f64>,
    /// Sum of squared residuals at the start.
    pub initial_cost: f64,
    /// Sum of squared residuals at the end.
    pub cost: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Accepted steps.
    pub accepted: usize,
    /// Jacobian of the residuals at the end (rows: samples).
    #[serde(skip)]
    pub jacobian: DMatrix<f64>,
}

/// Minimise `Σ r(p)²`, `r` from `residuals(p, out)`, `jacobian(p, r) -> J` (`∂r/∂p`), within
/// `lo..hi`, from `p0`.
pub fn levenberg_marquardt(
    residuals: impl Fn(&[f64], &mut Vec<f64>),
    jacobian: impl Fn(&[f64], &[f64]) -> DMatrix<f64>,
    p0: &[f64],
    lo: &[f64],
    hi: &[f64],
    max_iter: usize,
) -> LmResult {
    let d = p0.len();
    let mut p: Vec<f64> = p0
        .iter()
        .zip(lo.iter().zip(hi))
        .map(|(v, (a, b))| v.clamp(*a, *b))
        .collect();
    let mut r = Vec::new();
    residuals(&p, &mut r);
    let sse = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut cost = sse(&r);
    let initial_cost = cost;
    let mut lambda = 1e-3;
    let mut j = jacobian(&p, &r);
    let mut iterations = 0;
    let mut accepted = 0;
    let mut trial = Vec::new();
    'outer: while iterations < max_iter {
        iterations += 1;
        let jt = j.transpose();
        let jtj = &jt * &j;
        let g = &jt * DVector::from_column_slice(&r);
        let mut improved = false;
        for _ in 0..12 {
            let mut a = jtj.clone();
            for i in 0..d {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-30);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-&g))) else {
                lambda *= 4.0;
                continue;
            };
            let cand: Vec<f64> = (0..d)
                .map(|i| (p[i] + step[i]).clamp(lo[i], hi[i]))
                .collect();
            residuals(&cand, &mut trial);
            let c = sse(&trial);
            if c.is_finite() && c < cost {
                let rel = (cost - c) / cost.max(f64::MIN_POSITIVE);
                let moved = (0..d)
                    .map(|i| (cand[i] - p[i]).abs() / (p[i].abs() + 1e-12))
                    .fold(0.0, f64::max);
                p = cand;
                std::mem::swap(&mut r, &mut trial);
                cost = c;
                lambda = (lambda / 3.0).max(1e-12);
                accepted += 1;
                improved = true;
                j = jacobian(&p, &r);
                if rel < 1e-14 || moved < 1e-13 {
                    break 'outer;
                }
                break;
            }
            lambda *= 2.0;
        }
        if !improved {
            break;
        }
    }
    LmResult {
        params: p,
        initial_cost,
        cost,
        iterations,
        accepted,
        jacobian: j,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_exactly() {
        // y = a e^{−b t} + c, noise-free: the true parameters are recovered.
        let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.05).collect();
        let (a, b, c) = (2.0, 1.3, 0.4);
        let y: Vec<f64> = t.iter().map(|t| a * (-b * t).exp() + c).collect();
        let res = |p: &[f64], out: &mut Vec<f64>| {
            out.clear();
            out.extend(
                t.iter()
                    .zip(&y)
                    .map(|(t, y)| p[0] * (-p[1] * t).exp() + p[2] - y),
            );
        };
        let jac = |p: &[f64], _: &[f64]| {
            DMatrix::from_fn(t.len(), 3, |i, k| match k {
                0 => (-p[1] * t[i]).exp(),
                1 => -p[0] * t[i] * (-p[1] * t[i]).exp(),
                _ => 1.0,
            })
        };
        let r = levenberg_marquardt(
            res,
            jac,
            &[1.0, 0.5, 0.0],
            &[-10.0, 0.0, -10.0],
            &[10.0, 10.0, 10.0],
            200,
        );
        assert!(
            (r.params[0] - a).abs() < 1e-9
                && (r.params[1] - b).abs() < 1e-9
                && (r.params[2] - c).abs() < 1e-9,
            "{r:?}"
        );
        assert!(r.cost < 1e-20 && r.initial_cost > 1.0);
    }
}
