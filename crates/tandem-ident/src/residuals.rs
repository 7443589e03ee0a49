//! Stage 4 of [`identify`](crate::identify()): the model output at the optimum, the checks
//! that there is a result at all, and the residual statistics.

use tandem_plant::Fopdt;

use crate::data::Dataset;
use crate::identify::{ResidualStats, MIN_FIT_PERCENT};
use crate::lm::Fit;
use crate::record::Rec;
use crate::IdentError;

/// Input of [`final_fit`].
pub(crate) struct FinalFitInput<'a> {
    /// The data (its output and source name).
    pub(crate) data: &'a Dataset,
    /// The full record.
    pub(crate) full: &'a Rec<'a>,
    /// The optimum.
    pub(crate) best: &'a Fit,
}

/// Output of [`final_fit`].
pub(crate) struct FinalFit {
    /// The plant `{k, h, T}`.
    pub(crate) plant: Fopdt,
    /// Gain.
    pub(crate) k: f64,
    /// Dead time.
    pub(crate) h: f64,
    /// Time constant.
    pub(crate) tc: f64,
    /// Output offset.
    pub(crate) y0: f64,
    /// Model output on the data's time grid.
    pub(crate) fitted: Vec<f64>,
    /// Samples.
    pub(crate) n: usize,
    /// SSE of `fitted`, residual by residual.
    pub(crate) sse: f64,
    /// Residual statistics.
    pub(crate) stats: ResidualStats,
    /// Fit \[%\].
    pub(crate) fit_percent: f64,
    /// `max y − min y`.
    pub(crate) output_range: f64,
}

/// The model output `ŷ = y0 + k x(t; h, T)` at the optimum on the full record, refused when a
/// parameter or the SSE is not finite ([`IdentError::NonFiniteFit`]), when the model does
/// not respond measurably ([`IdentError::NoResponse`]) or when the fit
/// `100 (1 − ‖y − ŷ‖/‖y − ȳ‖)` (MATLAB `compare` NRMSE) is below [`MIN_FIT_PERCENT`]
/// ([`IdentError::NoFit`]); the residuals' mean, standard deviation, largest magnitude and
/// lag-1 autocorrelation.
pub(crate) fn final_fit(input: &FinalFitInput) -> Result<FinalFit, IdentError> {
    let FinalFitInput { data, full, best } = *input;
    let n = data.len();
    let [k, h, tc, y0] = best.p;
    for (quantity, value) in [("k", k), ("h", h), ("T", tc), ("y0", y0), ("SSE", best.sse)] {
        if !value.is_finite() {
            return Err(IdentError::NonFiniteFit {
                what: data.source().to_string(),
                quantity,
                value,
            });
        }
    }
    let mut x = Vec::with_capacity(n);
    full.response(h, tc, &mut x);
    let (xlo, xhi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (ylo, yhi) = data
        .y()
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let response = k.abs() * (xhi - xlo);
    if k == 0.0 || response <= 1e-9 * (yhi - ylo) {
        return Err(IdentError::NoResponse {
            what: data.source().to_string(),
            k,
            response,
            variation: yhi - ylo,
        });
    }
    let plant = Fopdt::new(k, h, tc)?;
    let fitted: Vec<f64> = x.iter().map(|xi| y0 + k * xi).collect();
    drop(x);
    let sse: f64 = data
        .y()
        .iter()
        .zip(&fitted)
        .map(|(y, f)| (y - f).powi(2))
        .sum();
    let mean = data
        .y()
        .iter()
        .zip(&fitted)
        .map(|(y, f)| y - f)
        .sum::<f64>()
        / n as f64;
    let var = data
        .y()
        .iter()
        .zip(&fitted)
        .map(|(y, f)| (y - f - mean).powi(2))
        .sum::<f64>()
        / n as f64;
    let (y, f) = (data.y(), &fitted);
    let lag1 = if var > 0.0 {
        (1..n)
            .map(|i| (y[i - 1] - f[i - 1] - mean) * (y[i] - f[i] - mean))
            .sum::<f64>()
            / (n as f64 * var)
    } else {
        0.0
    };
    let max_abs = y
        .iter()
        .zip(f)
        .fold(0.0f64, |m, (y, f)| m.max((y - f).abs()));
    let fit_percent = if full.syy > 0.0 {
        100.0 * (1.0 - (sse / full.syy).sqrt())
    } else {
        0.0
    };
    if fit_percent < MIN_FIT_PERCENT {
        return Err(IdentError::NoFit {
            what: data.source().to_string(),
            fit_percent,
            min_percent: MIN_FIT_PERCENT,
        });
    }
    Ok(FinalFit {
        plant,
        k,
        h,
        tc,
        y0,
        fitted,
        n,
        sse,
        stats: ResidualStats {
            mean,
            std: var.sqrt(),
            max_abs,
            lag1_autocorrelation: lag1,
        },
        fit_percent,
        output_range: yhi - ylo,
    })
}
