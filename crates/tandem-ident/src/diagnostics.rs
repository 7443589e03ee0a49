//! Stage 6 of [`identify`](crate::identify()): the warnings of the report, each in words and
//! with its machine-readable code.

use crate::identify::{Parameter, Units, WarningCode, AUTOCORRELATION_WARNING, POOR_FIT_PERCENT};
use crate::record::SearchBox;
use crate::residuals::FinalFit;
use crate::uncertainty::Uncertainty;

/// Input of [`diagnose`].
pub(crate) struct DiagnosticsInput<'a> {
    /// The fit at the optimum.
    pub(crate) fit: &'a FinalFit,
    /// Its uncertainty.
    pub(crate) uncertainty: &'a Uncertainty,
    /// The search box.
    pub(crate) bounds: &'a SearchBox,
    /// Unit labels, for the messages.
    pub(crate) units: &'a Units,
    /// The global search established the optimum.
    pub(crate) optimum_established: bool,
    /// How far above the scan's minimum the swarm alone ended \[%\].
    pub(crate) swarm_excess_percent: f64,
}

/// Output of [`diagnose`].
pub(crate) struct Diagnostics {
    /// Warnings in words.
    pub(crate) warnings: Vec<String>,
    /// Their codes, same order.
    pub(crate) codes: Vec<WarningCode>,
}

/// Where `v` is on a bound of `b`: within 1e-6 of the bound width, the width capped by the
/// parameter's own scale (the span for h, one e-fold for ln T, |k| for k) so a huge box
/// flags nothing.
fn on_bound(v: f64, b: (f64, f64), log: bool, scale: f64) -> Option<(&'static str, f64)> {
    let (v, lo, hi) = if log {
        (v.ln(), b.0.ln(), b.1.ln())
    } else {
        (v, b.0, b.1)
    };
    let tol = 1e-6 * (hi - lo).min(scale);
    if v - lo <= tol {
        Some(("lower", b.0))
    } else if hi - v <= tol {
        Some(("upper", b.1))
    } else {
        None
    }
}

/// The warnings, in this order: an estimate on a search bound (`on_bound`; `h`, `T`, then
/// `k` when bounded), a fit below [`POOR_FIT_PERCENT`] (`poor_fit`), a lag-1 residual
/// autocorrelation above [`AUTOCORRELATION_WARNING`] unless the fit is exact
/// (`autocorrelated_residuals`), each clipped interval (`interval_clipped`), an interval of
/// `k` containing 0 (`sign_undetermined`), and a global search that did not establish the
/// optimum (`optimum_not_established`). No external reference: the thresholds are the
/// crate's constants.
pub(crate) fn diagnose(input: &DiagnosticsInput) -> Diagnostics {
    let DiagnosticsInput {
        fit,
        uncertainty: unc,
        bounds,
        units: u,
        optimum_established,
        swarm_excess_percent,
    } = *input;
    let (k, h, tc) = (fit.k, fit.h, fit.tc);
    let (h_b, t_b, span) = (bounds.h, bounds.t, bounds.span);
    let (fit_percent, sse, n, lag1) = (
        fit.fit_percent,
        fit.sse,
        fit.n,
        fit.stats.lag1_autocorrelation,
    );
    let mut warnings = Vec::new();
    let mut codes = Vec::new();
    let mut warn = |code: WarningCode, msg: String| {
        codes.push(code);
        warnings.push(msg);
    };
    for (name, v, b, log, scale, unit) in [
        ("h", h, Some(h_b), false, span, u.time.clone()),
        ("T", tc, Some(t_b), true, 1.0, u.time.clone()),
        ("k", k, bounds.k, false, k.abs(), u.gain()),
    ] {
        if let Some((side, bound)) = b.and_then(|b| on_bound(v, b, log, scale)) {
            let hint = if name == "h" && side == "lower" && bound == 0.0 {
                "the delay is zero or below what the record resolves"
            } else {
                "the least-squares optimum may lie beyond it; widen the bounds or check the record"
            };
            warn(
                WarningCode::OnBound,
                format!("estimate on a bound: {name} = {v:.6e} {unit} is on its {side} search bound {bound:.6e} {unit}; {hint}"),
            );
        }
    }
    if fit_percent < POOR_FIT_PERCENT {
        warn(
            WarningCode::PoorFit,
            format!("fit {fit_percent:.2} % is below {POOR_FIT_PERCENT} %: the model explains little of the output; do not trust the parameters"),
        );
    }
    // Residuals at rounding level (an exact fit) are not evidence of a bad model.
    let exact = (sse / n as f64).sqrt() <= 1e-9 * fit.output_range;
    if lag1 > AUTOCORRELATION_WARNING && !exact {
        warn(
            WarningCode::AutocorrelatedResiduals,
            format!("strongly autocorrelated residuals (lag-1 {lag1:.3} > {AUTOCORRELATION_WARNING}): the model may be inadequate (unmodelled dynamics, a non-steady start, drift) and the intervals too narrow"),
        );
    }
    if let (Some(c), Some(s)) = (unc.ci95, unc.std_errors) {
        for &name in &unc.clipped {
            let msg = match (name, unc.h_profile) {
                (Parameter::H, Some((_, at))) => {
                    format!(
                    "the 95 % profile interval of h reaches the {} {:.6e} {} ({}) and is cut there",
                    if at[0] { "lower search bound" } else { "upper search bound" },
                    if at[0] { c.h[0] } else { c.h[1] },
                    u.time,
                    if at[0] && h_b.0 == 0.0 {
                        "the physical limit h >= 0"
                    } else {
                        "a search bound"
                    }
                )
                }
                _ => {
                    let (v, sd) = if name == Parameter::H {
                        (h, s.h)
                    } else {
                        (tc, s.t)
                    };
                    format!(
                        "the 95 % interval of {name} ({v:.6e} +- {:.3e} {}) crosses the physical limit {name} {} 0 and is clipped there",
                        1.96 * sd,
                        u.time,
                        if name == Parameter::H { ">=" } else { ">" }
                    )
                }
            };
            warn(WarningCode::IntervalClipped, msg);
        }
        if c.k[0] < 0.0 && c.k[1] > 0.0 {
            warn(
                WarningCode::SignUndetermined,
                format!("the 95 % interval of k [{:.4e}, {:.4e}] {} contains 0: the sign of the gain is not determined", c.k[0], c.k[1], u.gain()),
            );
        }
    }
    if !optimum_established {
        warn(
            WarningCode::OptimumNotEstablished,
            format!("the swarm and the profile scan disagree (swarm {swarm_excess_percent:.3e} % above); the scan's minimum is reported"),
        );
    }
    Diagnostics { warnings, codes }
}
