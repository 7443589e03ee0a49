//! Stage 7 of [`identify`](crate::identify()): the stages' outputs gathered into the public
//! report, [`Identification`].

use std::time::Instant;

use crate::diagnostics::Diagnostics;
use crate::fine::Fine;
use crate::identify::{
    Bounds, IdentOptions, Identification, Offsets, PsoSummary, RefineSummary, SearchSummary,
    POOR_FIT_PERCENT,
};
use crate::record::Problem;
use crate::residuals::FinalFit;
use crate::scan::Scan;
use crate::search::Global;
use crate::uncertainty::Uncertainty;

/// Input of [`report`]: every stage's output.
pub(crate) struct ReportInput<'a> {
    /// The options.
    pub(crate) opts: &'a IdentOptions,
    /// The prepared records and box.
    pub(crate) problem: &'a Problem<'a>,
    /// The profile scan.
    pub(crate) scan: &'a Scan,
    /// The global search.
    pub(crate) global: Global,
    /// The fine phase.
    pub(crate) fine: &'a Fine,
    /// The fit at the optimum.
    pub(crate) fit: FinalFit,
    /// Its uncertainty.
    pub(crate) uncertainty: Uncertainty,
    /// The warnings.
    pub(crate) diagnostics: Diagnostics,
    /// Wall time of the global phase \[s\].
    pub(crate) global_time_s: f64,
    /// Wall time of the refinement on the full record \[s\].
    pub(crate) full_refine_time_s: f64,
    /// When the estimation started.
    pub(crate) start: Instant,
}

/// The report: the plant, fit and residual statistics, uncertainty, how the optimum was
/// established (search, swarm and refinement summaries) and the warnings.
pub(crate) fn report(input: ReportInput) -> Identification {
    let ReportInput {
        opts,
        problem,
        scan,
        global,
        fine,
        fit,
        uncertainty: unc,
        diagnostics,
        global_time_s,
        full_refine_time_s,
        start,
    } = input;
    let (sse, n) = (fit.sse, fit.n);
    let cost_before = fine.cost_before;
    let refinement = opts.refine.then(|| RefineSummary {
        iterations: fine.best.iterations,
        cost_before,
        cost_after: sse,
        improvement_pct: 100.0 * (1.0 - sse / cost_before.max(f64::MIN_POSITIVE)),
    });
    let sw = &global.swarm;
    Identification {
        schema: tandem_json::Schema::default(),
        plant: fit.plant,
        offsets: Offsets {
            u0: problem.u0,
            y0: fit.y0,
        },
        fit_percent: fit.fit_percent,
        rmse: (sse / n as f64).sqrt(),
        sse,
        std_errors: unc.std_errors,
        ci95: unc.ci95,
        covariance: unc.covariance,
        ci95_clipped: unc.clipped,
        ci95_h_method: unc.h_method,
        uncertainty_method: unc.method.to_string(),
        residuals: fit.stats,
        search: SearchSummary {
            method: "variable projection; profile scan over (h, ln T) dense near h = 0; PSO; Levenberg-Marquardt from the best scan minima and the swarm's best".to_string(),
            search_samples: problem.search_record().n(),
            decimation: problem.decimation,
            scan_h_points: scan.h_points,
            scan_t_points: scan.t_points,
            scan_best_cost: scan.best_cost,
            scan_candidates: global.scan_fits.len(),
            scan_refined_cost: global.scan_refined_cost,
            swarm_refined_cost: global.swarm_fit.sse,
            swarm_excess_percent: global.swarm_excess_percent,
            swarm_restarts: global.swarm_restarts,
            agreement: global.agreement,
            optimum_established: global.optimum_established,
            established_by: global.established_by.clone(),
            global_time_s,
            full_refine_time_s,
        },
        pso: PsoSummary {
            swarm: opts.pso.swarm,
            iterations: sw.iterations,
            evaluations: sw.evaluations,
            seed: opts.pso.seed,
            converged: sw.converged
                && global.optimum_established
                && fit.fit_percent >= POOR_FIT_PERCENT,
            stopped_by_tolerance: sw.converged,
            cost: sw.cost,
            bounds: Bounds {
                k: opts.bounds.k,
                h: Some(problem.bounds.h),
                t: Some(problem.bounds.t),
            },
        },
        refinement,
        warnings: diagnostics.warnings,
        warning_codes: diagnostics.codes,
        units: opts.units.labels(),
        samples: n,
        uniform_sampling: problem.uniform,
        time_s: start.elapsed().as_secs_f64(),
        fitted: fit.fitted,
    }
}
