//! Stage 1 of [`identify`](crate::identify()): the deterministic profile scan of the projected
//! SSE over `(h, ln T)`, which yields the local minima that the global search refines.

use rayon::prelude::*;

use crate::identify::{SCAN_CANDIDATES, SCAN_DENSE_SAMPLES};
use crate::record::{Rec, SearchBox};

/// Input of [`profile_scan`].
pub(crate) struct ScanInput<'a> {
    /// The search record.
    pub(crate) rec: &'a Rec<'a>,
    /// The search box.
    pub(crate) bounds: &'a SearchBox,
    /// Evaluate the grid's rows in parallel.
    pub(crate) parallel: bool,
}

/// A local minimum of the scan grid.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ScanMinimum {
    /// Projected SSE of the cell.
    pub(crate) sse: f64,
    /// Its delay.
    pub(crate) h: f64,
    /// Its time constant.
    pub(crate) t: f64,
}

/// Output of [`profile_scan`].
pub(crate) struct Scan {
    /// Delay grid points.
    pub(crate) h_points: usize,
    /// Time-constant grid points.
    pub(crate) t_points: usize,
    /// The lowest [`SCAN_CANDIDATES`] local minima (by SSE, distinct SSEs), best first.
    pub(crate) minima: Vec<ScanMinimum>,
    /// SSE of the best cell (+∞ when no cell is finite).
    pub(crate) best_cost: f64,
}

/// The profile scan's delay grid: dense near zero, then log-spaced (see the module docs of
/// [`crate::identify`](mod@crate::identify)).
pub(crate) fn h_grid(h_b: (f64, f64), step: f64) -> Vec<f64> {
    let mut g = vec![0.0, 0.25 * step, 0.5 * step, 0.75 * step];
    g.extend((1..=SCAN_DENSE_SAMPLES).map(|j| j as f64 * step));
    let mut h = SCAN_DENSE_SAMPLES as f64 * step;
    loop {
        h *= 1.08;
        if h_b.0 + h >= h_b.1 {
            break;
        }
        g.push(h);
    }
    let mut out: Vec<f64> = g
        .into_iter()
        .map(|d| h_b.0 + d)
        .filter(|&h| h < h_b.1)
        .collect();
    out.push(h_b.1);
    out
}

/// The profile scan's time-constant grid: log-spaced, 8 per decade, 16 to 96 points.
pub(crate) fn t_grid(t_b: (f64, f64)) -> Vec<f64> {
    let decades = (t_b.1 / t_b.0).log10();
    let m = ((8.0 * decades).ceil() as usize).clamp(16, 96);
    let (a, b) = (t_b.0.ln(), t_b.1.ln());
    (0..m)
        .map(|i| (a + (b - a) * i as f64 / (m - 1) as f64).exp())
        .collect()
}

/// The projected SSE (variable projection, Golub & Pereyra 1973) on the grid
/// [`h_grid`] × [`t_grid`], and its local minima: cells no higher than any of their eight
/// neighbours, the lowest [`SCAN_CANDIDATES`] of distinct SSE kept. Deterministic, so the
/// global search has a reference that no random seed can miss.
pub(crate) fn profile_scan(input: &ScanInput) -> Scan {
    let ScanInput {
        rec: search,
        bounds,
        parallel,
    } = *input;
    let (h_b, t_b, t_def) = (bounds.h, bounds.t, bounds.t_default);
    // The scan covers the bounds, but no delay beyond the record's span (no response at
    // all) and no time constant more than 100 times outside the default range (a step or an
    // integrator there): such cells carry no information and would thin the grid. The swarm
    // and the refinement still search the whole box.
    let scan_h = (h_b.0, h_b.1.min(h_b.0.max(bounds.span)));
    let scan_t = match (t_b.0.max(t_def.0 / 100.0), t_b.1.min(t_def.1 * 100.0)) {
        (lo, hi) if lo < hi => (lo, hi),
        _ => t_b,
    };
    let hs = h_grid(scan_h, search.step);
    let ts = t_grid(scan_t);
    let row = |&h: &f64| -> Vec<f64> { search.project_row(h, &ts) };
    let grid: Vec<Vec<f64>> = if parallel {
        hs.par_iter().map(row).collect()
    } else {
        hs.iter().map(row).collect()
    };
    let mut minima: Vec<(f64, usize, usize)> = Vec::new();
    let (nh, nt) = (hs.len(), ts.len());
    for i in 0..nh {
        for j in 0..nt {
            let c = grid[i][j];
            if !c.is_finite() {
                continue;
            }
            let mut is_min = true;
            for di in -1i64..=1 {
                for dj in -1i64..=1 {
                    let (a, b) = (i as i64 + di, j as i64 + dj);
                    if (di, dj) != (0, 0)
                        && a >= 0
                        && b >= 0
                        && (a as usize) < nh
                        && (b as usize) < nt
                    {
                        let o = grid[a as usize][b as usize];
                        if o < c {
                            is_min = false;
                        }
                    }
                }
            }
            if is_min {
                minima.push((c, i, j));
            }
        }
    }
    minima.sort_by(|a, b| a.0.total_cmp(&b.0));
    minima.dedup_by(|a, b| a.0.to_bits() == b.0.to_bits());
    minima.truncate(SCAN_CANDIDATES);
    Scan {
        h_points: nh,
        t_points: nt,
        best_cost: minima.first().map_or(f64::INFINITY, |m| m.0),
        minima: minima
            .iter()
            .map(|&(sse, i, j)| ScanMinimum {
                sse,
                h: hs[i],
                t: ts[j],
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn h_grid_is_dense_near_zero_and_reaches_the_bound() {
        let g = h_grid((0.0, 1.0), 1e-3);
        assert_eq!(&g[..5], &[0.0, 2.5e-4, 5e-4, 7.5e-4, 1e-3]);
        assert!(g.windows(2).all(|w| w[1] > w[0]));
        approx::assert_relative_eq!(*g.last().unwrap(), 1.0);
        let t = t_grid((1e-3, 10.0));
        assert_eq!(t.len(), 32);
        approx::assert_relative_eq!(t[31], 10.0, max_relative = 1e-12);
    }
}
