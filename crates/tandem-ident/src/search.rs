//! Stage 2 of [`identify`](crate::identify()): the global search on the search record. The
//! swarm (the paper's method) and the profile scan are two independent searches; both are
//! refined by Levenberg–Marquardt and the optimum is *established* when they agree, or when
//! the swarm found the lower minimum. A disagreeing swarm gets one restart with a derived
//! seed.

use rayon::prelude::*;

use crate::identify::{AGREEMENT_TOL, RESTART_SALT};
use crate::lm::{Fit, Refiner};
use crate::pso::{minimize, PsoOptions, PsoResult};
use crate::record::{Rec, SearchBox};
use crate::scan::Scan;

/// Input of [`global_search`].
pub(crate) struct SearchInput<'a> {
    /// The search record.
    pub(crate) rec: &'a Rec<'a>,
    /// The search box.
    pub(crate) bounds: &'a SearchBox,
    /// The profile scan of `rec`.
    pub(crate) scan: &'a Scan,
    /// The user's swarm settings.
    pub(crate) pso: &'a PsoOptions,
    /// Evaluate in parallel (overrides `pso.parallel`).
    pub(crate) parallel: bool,
    /// The refinement.
    pub(crate) refiner: &'a Refiner,
}

/// Output of [`global_search`].
pub(crate) struct Global {
    /// The first swarm's outcome (`best[0]` mapped back to `h`), its evaluations including
    /// those of the restart.
    pub(crate) swarm: PsoResult,
    /// Swarm restarts (0 or 1).
    pub(crate) swarm_restarts: usize,
    /// The refined scan minima, best first.
    pub(crate) scan_fits: Vec<Fit>,
    /// SSE of the best refined scan minimum (+∞ without one).
    pub(crate) scan_refined_cost: f64,
    /// The refined swarm minimum kept (of the first swarm or of its restart).
    pub(crate) swarm_fit: Fit,
    /// The swarm's and the scan's refined minima agree.
    pub(crate) agreement: bool,
    /// `agreement || swarm_lower`.
    pub(crate) optimum_established: bool,
    /// How far above the best the swarm alone ended \[%\].
    pub(crate) swarm_excess_percent: f64,
    /// In words.
    pub(crate) established_by: String,
    /// All refined minima, best first.
    pub(crate) candidates: Vec<Fit>,
    /// The best point before refinement, `(h, T)`: the best scan cell when no higher than
    /// the swarm's best, else the swarm's best.
    pub(crate) unrefined_best: (f64, f64),
}

/// How a refined swarm minimum compares with the scan's best refined minimum.
#[derive(Debug, Clone, Copy)]
struct Verdict {
    /// Same SSE within [`AGREEMENT_TOL`] (relative to `scale`), or the same point.
    agree: bool,
    /// Lower and not agreeing.
    lower: bool,
    /// The SSE scale of the comparison.
    scale: f64,
}

/// Run the swarm on `(ln(h − h_lo + Δ), ln T)`: like the scan, dense near the smallest
/// delays, where a linear coordinate would leave a few-sample delay almost unvisited. The
/// cost is the projected SSE, so the swarm searches two dimensions, not four.
fn run_swarm(
    search: &Rec,
    bounds: &SearchBox,
    o: &PsoOptions,
    prog: &mut dyn FnMut(usize, usize),
) -> PsoResult {
    let (h_b, t_b) = (bounds.h, bounds.t);
    let hmap = |s: f64| (s.exp() - search.step + h_b.0).clamp(h_b.0, h_b.1);
    let s_b = (search.step.ln(), (h_b.1 - h_b.0 + search.step).ln());
    let mut sw = minimize(
        |p: &[f64]| search.project(hmap(p[0]), p[1].exp()).sse,
        &[s_b.0, t_b.0.ln()],
        &[s_b.1, t_b.1.ln()],
        o,
        prog,
    );
    sw.best[0] = hmap(sw.best[0]);
    sw
}

/// Refine every start on the search record (in parallel when asked; gathered in order).
fn refine_all(
    search: &Rec,
    refiner: &Refiner,
    parallel: bool,
    starts: &[([f64; 4], f64)],
) -> Vec<Fit> {
    if parallel {
        starts
            .par_iter()
            .map(|&(p, s)| refiner.refine(search, p, s))
            .collect()
    } else {
        starts
            .iter()
            .map(|&(p, s)| refiner.refine(search, p, s))
            .collect()
    }
}

/// Agreement of a refined swarm minimum `f` with the best refined scan minimum `best`
/// (SSE `scan_cost`), and whether `f` is the lower.
fn judge(f: &Fit, best: Option<&Fit>, scan_cost: f64, search: &Rec) -> Verdict {
    let scale = scan_cost.min(f.sse).max(1e-300 * search.syy.max(1e-300));
    let same_point = best.is_some_and(|g| {
        (f.p[1] - g.p[1]).abs() <= 1e-9 * search.step && (f.p[2] / g.p[2] - 1.0).abs() <= 1e-9
    });
    let agree = (f.sse - scan_cost).abs() <= AGREEMENT_TOL * scale || same_point;
    Verdict {
        agree,
        lower: f.sse < scan_cost && !agree,
        scale,
    }
}

/// How the optimum was established, in words.
fn established_by(
    agreement: bool,
    swarm_lower: bool,
    swarm_restarts: usize,
    swarm_sse: f64,
    scan_refined_cost: f64,
    swarm_excess_percent: f64,
) -> String {
    if agreement && swarm_restarts > 0 {
        "profile scan and swarm reach the same minimum (the swarm after one restart)".to_string()
    } else if agreement {
        "profile scan and swarm reach the same minimum".to_string()
    } else if swarm_lower {
        format!(
            "the swarm found a minimum {:.3e} % below the profile scan's; kept",
            100.0 * (1.0 - swarm_sse / scan_refined_cost)
        )
    } else {
        format!(
            "the profile scan's minimum is kept; the swarm alone ended {swarm_excess_percent:.3e} % above it"
        )
    }
}

/// The global phase: the seeded particle swarm (Clerc & Kennedy constriction, [`crate::pso`])
/// over the search box, box-constrained Levenberg–Marquardt (Marquardt 1963, Moré) from each
/// scan minimum and from the swarm's best, the agreement test of the two refined minima
/// (within [`AGREEMENT_TOL`]) and, when the swarm is neither in agreement nor lower, one
/// restart with the seed `seed ^` [`RESTART_SALT`]. `progress` sees the first swarm's
/// iterations.
pub(crate) fn global_search(input: &SearchInput, progress: impl FnMut(usize, usize)) -> Global {
    let SearchInput {
        rec: search,
        bounds,
        scan,
        pso,
        parallel,
        refiner,
    } = *input;
    let pso_opts = PsoOptions { parallel, ..*pso };
    let mut progress = progress;
    let mut sw = run_swarm(search, bounds, &pso_opts, &mut progress);
    // Refinement of the candidates on the search record.
    let scan_starts: Vec<([f64; 4], f64)> = scan
        .minima
        .iter()
        .map(|m| search.start_point(m.h, m.t))
        .collect();
    let mut scan_fits = refine_all(search, refiner, parallel, &scan_starts);
    scan_fits.sort_by(|a, b| a.sse.total_cmp(&b.sse));
    let scan_refined_cost = scan_fits.first().map_or(f64::INFINITY, |f| f.sse);
    let compare = |f: &Fit| judge(f, scan_fits.first(), scan_refined_cost, search);
    let (swp, sws) = search.start_point(sw.best[0], sw.best[1].exp());
    let mut swarm_fit = refiner.refine(search, swp, sws);
    let mut verdict = compare(&swarm_fit);
    let mut swarm_restarts = 0;
    if !verdict.agree && !verdict.lower {
        // One restart with a derived seed: a second independent swarm.
        let again = run_swarm(
            search,
            bounds,
            &PsoOptions {
                seed: pso.seed ^ RESTART_SALT,
                ..pso_opts
            },
            &mut |_, _| {},
        );
        swarm_restarts = 1;
        let (p, s) = search.start_point(again.best[0], again.best[1].exp());
        let fit2 = refiner.refine(search, p, s);
        let v2 = compare(&fit2);
        sw.evaluations += again.evaluations;
        if v2.agree || v2.lower || fit2.sse < swarm_fit.sse {
            swarm_fit = fit2;
            verdict = v2;
        }
    }
    let Verdict {
        agree: agreement,
        lower: swarm_lower,
        scale,
    } = verdict;
    let swarm_excess_percent = 100.0 * (swarm_fit.sse / scale - 1.0).max(0.0);
    let established_by = established_by(
        agreement,
        swarm_lower,
        swarm_restarts,
        swarm_fit.sse,
        scan_refined_cost,
        swarm_excess_percent,
    );
    // Candidates, best first.
    let mut candidates: Vec<Fit> = scan_fits.clone();
    candidates.push(swarm_fit);
    candidates.sort_by(|a, b| a.sse.total_cmp(&b.sse));
    let unrefined_best = match scan.minima.first() {
        Some(m) if m.sse <= sw.cost => (m.h, m.t),
        _ => (sw.best[0], sw.best[1].exp()),
    };
    Global {
        swarm: sw,
        swarm_restarts,
        scan_fits,
        scan_refined_cost,
        swarm_fit,
        agreement,
        optimum_established: agreement || swarm_lower,
        swarm_excess_percent,
        established_by,
        candidates,
        unrefined_best,
    }
}
