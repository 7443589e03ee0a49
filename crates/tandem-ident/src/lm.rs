//! The one local optimiser of the crate: box-constrained Levenberg–Marquardt on the full
//! parameter vector `(k, h, T, y0)`, used by the global phase (from the scan's minima and the
//! swarm's best, on the search record) and by the fine phase (on the full record).

use nalgebra::Matrix4;

use crate::record::{Rec, SearchBox};

/// Iteration cap of one refinement.
const MAX_ITERATIONS: usize = 200;

/// Outcome of one Levenberg–Marquardt refinement.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fit {
    /// `(k, h, T, y0)`.
    pub(crate) p: [f64; 4],
    /// SSE at `p`.
    pub(crate) sse: f64,
    /// Iterations run (0: not refined).
    pub(crate) iterations: usize,
    /// `JᵀJ` at `p` (zero when not refined).
    pub(crate) jtj: Matrix4<f64>,
}

/// Box-constrained Levenberg–Marquardt (Marquardt, *J. SIAM* 11(2), 1963, with Moré's
/// diagonal scaling): `(JᵀJ + λ diag JᵀJ) δ = −Jᵀr`, steps projected onto the box; λ /= 3 on
/// success, ×= 4 on failure.
fn levenberg_marquardt(
    rec: &Rec,
    p0: [f64; 4],
    lo: &[f64; 4],
    hi: &[f64; 4],
    max_iter: usize,
) -> Fit {
    let n = rec.n();
    let mut bufs: [Vec<f64>; 5] = std::array::from_fn(|_| Vec::with_capacity(n));
    let mut trial_buf = Vec::with_capacity(n);
    let mut p = p0;
    for i in 0..4 {
        p[i] = p[i].clamp(lo[i], hi[i]);
    }
    let (mut jtj, mut jtr, mut cost) = rec.normal(&p, lo[1], &mut bufs);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    while iterations < max_iter {
        iterations += 1;
        let mut accepted = false;
        for _ in 0..30 {
            let mut a = jtj;
            for i in 0..4 {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-300);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-jtr))) else {
                lambda *= 4.0;
                continue;
            };
            let mut cand = p;
            for i in 0..4 {
                cand[i] = (p[i] + step[i]).clamp(lo[i], hi[i]);
            }
            let c = rec.sse(&cand, &mut trial_buf);
            if c.is_finite() && c < cost {
                let rel = (cost - c) / cost.max(f64::MIN_POSITIVE);
                let moved = (0..4)
                    .map(|i| (cand[i] - p[i]).abs() / (p[i].abs() + 1e-300))
                    .fold(0.0, f64::max);
                p = cand;
                (jtj, jtr, cost) = rec.normal(&p, lo[1], &mut bufs);
                lambda = (lambda / 3.0).max(1e-12);
                accepted = true;
                if rel < 1e-12 || moved < 1e-10 {
                    return Fit {
                        p,
                        sse: cost,
                        iterations,
                        jtj,
                    };
                }
                break;
            }
            lambda *= 4.0;
            if lambda > 1e20 {
                break;
            }
        }
        if !accepted {
            break;
        }
    }
    Fit {
        p,
        sse: cost,
        iterations,
        jtj,
    }
}

/// The refinement as every stage uses it: Levenberg–Marquardt within the search box, or,
/// with refinement switched off, the start point itself.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Refiner {
    /// Run Levenberg–Marquardt (`IdentOptions::refine`).
    enabled: bool,
    /// Lower corner of the box in `(k, h, T, y0)`.
    lo: [f64; 4],
    /// Upper corner.
    hi: [f64; 4],
}

impl Refiner {
    /// The refinement within `bounds` (`k` and `y0` unbounded unless `k` bounds are given).
    pub(crate) fn new(enabled: bool, bounds: &SearchBox) -> Self {
        let (h_b, t_b) = (bounds.h, bounds.t);
        let k_b = bounds.k.unwrap_or((-f64::MAX, f64::MAX));
        Self {
            enabled,
            lo: [k_b.0, h_b.0, t_b.0, -f64::MAX],
            hi: [k_b.1, h_b.1, t_b.1, f64::MAX],
        }
    }

    /// Refine `p` (whose SSE is `sse`) on `rec`.
    pub(crate) fn refine(&self, rec: &Rec, p: [f64; 4], sse: f64) -> Fit {
        if self.enabled {
            levenberg_marquardt(rec, p, &self.lo, &self.hi, MAX_ITERATIONS)
        } else {
            Fit {
                p,
                sse,
                iterations: 0,
                jtj: Matrix4::zeros(),
            }
        }
    }
}
