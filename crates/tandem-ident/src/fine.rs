//! Stage 3 of [`identify`](crate::identify()): the fine half of coarse to fine, the final
//! refinement on the full record.

use crate::lm::{Fit, Refiner};
use crate::record::Rec;
use crate::search::Global;

/// Input of [`fine_phase`].
pub(crate) struct FineInput<'a> {
    /// The full record.
    pub(crate) full: &'a Rec<'a>,
    /// Mean sample interval of the search record.
    pub(crate) search_step: f64,
    /// Decimation factor of the search record (1: the global phase ran on the full record).
    pub(crate) decimation: usize,
    /// The global phase's outcome.
    pub(crate) global: &'a Global,
    /// The refinement.
    pub(crate) refiner: &'a Refiner,
}

/// Output of [`fine_phase`].
pub(crate) struct Fine {
    /// The optimum.
    pub(crate) best: Fit,
    /// SSE on the full record of the global phase's best before refinement, `k` and `y0`
    /// projected.
    pub(crate) cost_before: f64,
}

/// Box-constrained Levenberg–Marquardt (Marquardt 1963, Moré) on the full record. Without
/// decimation the global phase already refined on the full record and its best candidate
/// is the optimum. With decimation the best candidate is refined again on the full record,
/// and a second basin too when the search record cannot tell it from the best (SSE within
/// 1 %, `h` more than a search sample or `T` more than 0.1 % apart); the lower result is
/// kept.
pub(crate) fn fine_phase(input: &FineInput) -> Fine {
    let FineInput {
        full,
        search_step,
        decimation,
        global,
        refiner,
    } = *input;
    let cands = &global.candidates;
    let (best, cost_before) = if decimation > 1 {
        let mut distinct: Vec<Fit> = Vec::new();
        for c in cands {
            // A second basin is refined on the full record only when the search record
            // cannot tell it from the best (within 1 %).
            if distinct.len() == 2 || (!distinct.is_empty() && c.sse > 1.01 * cands[0].sse) {
                break;
            }
            if distinct.iter().all(|d| {
                (d.p[1] - c.p[1]).abs() > search_step || (d.p[2] / c.p[2] - 1.0).abs() > 1e-3
            }) {
                distinct.push(*c);
            }
        }
        let fits: Vec<(Fit, f64)> = distinct
            .iter()
            .map(|c| {
                let (p, s) = full.start_point(c.p[1], c.p[2]);
                (refiner.refine(full, p, s), full.sse(&p, &mut Vec::new()))
            })
            .collect();
        fits.into_iter()
            .min_by(|a, b| a.0.sse.total_cmp(&b.0.sse))
            .map_or((cands[0], f64::NAN), |x| x)
    } else {
        // The global phase's best point before refinement, `k` and `y0` projected.
        let (h0, t0) = global.unrefined_best;
        let (p0, _) = full.start_point(h0, t0);
        (cands[0], full.sse(&p0, &mut Vec::new()))
    };
    Fine { best, cost_before }
}
