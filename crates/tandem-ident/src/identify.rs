//! The estimator: `y(t) = y0 + k x(t; h, T)` fitted by least squares (sum of squared output
//! errors).
//!
//! 1. **PSO** ([`crate::pso`]) searches `(h, ln T)` inside the bounds. For each candidate, `k`
//!    and `y0` enter linearly and are solved in closed form (separable least squares, "variable
//!    projection", Golub & Pereyra, *SIAM J. Numer. Anal.* 10(2), 1973), so the swarm searches
//!    two dimensions instead of four.
//! 2. **Levenberg–Marquardt** ([`crate::lm`]) refines `(k, h, T, y0)` together, with `∂/∂k`,
//!    `∂/∂y0` analytic and `∂/∂h`, `∂/∂T` by central differences of the exact model.
//! 3. **Uncertainty**: `cov = s² (JᵀJ)⁻¹` with `s² = SSE/(n − 4)` at the optimum (asymptotic,
//!    assumes white noise; residual autocorrelation is reported so users can judge that), and
//!    95 % intervals `± 1.96 σ`.

use std::time::Instant;

use nalgebra::DMatrix;
use serde::Serialize;
use tandem_plant::Fopdt;

use crate::data::Dataset;
use crate::lm::levenberg_marquardt;
use crate::model::{is_uniform, unit_response};
use crate::pso::{minimize, PsoOptions};
use crate::IdentError;

/// Optional search bounds, `k=LO:HI,h=LO:HI,T=LO:HI` on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Bounds {
    /// Static gain range \[(rad/s)/V\] (default: unbounded, solved by least squares).
    pub k: Option<(f64, f64)>,
    /// Dead-time range \[s\] (default `[0, span/2]`).
    pub h: Option<(f64, f64)>,
    /// Time-constant range \[s\] (default `[max(Δt_min/10, 1e-5 span), 2 span]`).
    #[serde(rename = "T")]
    pub t: Option<(f64, f64)>,
}

impl Bounds {
    /// Parse `k=LO:HI,h=LO:HI,T=LO:HI` (any subset, any order) and check the ranges.
    pub fn parse(spec: &str) -> Result<Self, IdentError> {
        let bad = |reason: String| IdentError::BadOption {
            name: "--bounds",
            reason,
        };
        let mut b = Bounds::default();
        for part in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (name, range) = part
                .split_once('=')
                .ok_or_else(|| bad(format!("'{part}' is not NAME=LO:HI (NAME one of k, h, T)")))?;
            let (lo, hi) = range
                .split_once(':')
                .ok_or_else(|| bad(format!("'{part}': the range must be LO:HI")))?;
            let num = |s: &str| {
                s.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(format!("'{part}': '{s}' is not a finite number")))
            };
            let (lo, hi) = (num(lo)?, num(hi)?);
            if lo >= hi {
                return Err(bad(format!("'{part}': LO must be < HI")));
            }
            match name.trim() {
                "k" => b.k = Some((lo, hi)),
                "h" if lo < 0.0 => {
                    return Err(bad(format!(
                        "'{part}': a dead time cannot be negative (h >= 0 s)"
                    )))
                }
                "h" => b.h = Some((lo, hi)),
                "T" if lo <= 0.0 => {
                    return Err(bad(format!(
                        "'{part}': identification needs a stable plant, T > 0 s"
                    )))
                }
                "T" => b.t = Some((lo, hi)),
                other => {
                    return Err(bad(format!(
                        "unknown parameter '{other}' (accepted k, h, T)"
                    )))
                }
            }
        }
        Ok(b)
    }
}

/// Estimator settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentOptions {
    /// Swarm settings (seed included).
    pub pso: PsoOptions,
    /// Search bounds.
    pub bounds: Bounds,
    /// Run the Levenberg–Marquardt refinement after the swarm.
    pub refine: bool,
}

impl Default for IdentOptions {
    fn default() -> Self {
        Self {
            pso: PsoOptions::default(),
            bounds: Bounds::default(),
            refine: true,
        }
    }
}

/// Four numbers, one per estimated parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PerParameter<V> {
    /// Gain k.
    pub k: V,
    /// Dead time h.
    pub h: V,
    /// Time constant T.
    #[serde(rename = "T")]
    pub t: V,
    /// Output offset y0.
    pub y0: V,
}

/// Residual statistics `e = y − ŷ`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ResidualStats {
    /// Mean \[rad/s\].
    pub mean: f64,
    /// Standard deviation \[rad/s\].
    pub std: f64,
    /// Largest |e| \[rad/s\].
    pub max_abs: f64,
    /// Lag-1 autocorrelation (≈ 0 for white residuals; near 1 means unmodelled dynamics).
    pub lag1_autocorrelation: f64,
}

/// Operating point of the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Offsets {
    /// Input operating point, the first input sample \[V\].
    pub u0: f64,
    /// Output offset estimated with the plant \[rad/s\].
    pub y0: f64,
}

/// What the swarm did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PsoSummary {
    /// Particles.
    pub swarm: usize,
    /// Iterations run.
    pub iterations: usize,
    /// Model evaluations.
    pub evaluations: usize,
    /// Seed.
    pub seed: u64,
    /// Stopped by the tolerance (not the iteration limit).
    pub converged: bool,
    /// Sum of squared errors at the swarm's best.
    pub cost: f64,
    /// Bounds searched: `h` \[s\] and `T` \[s\] (and `k` if given).
    pub bounds: Bounds,
}

/// What the refinement did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RefineSummary {
    /// Iterations.
    pub iterations: usize,
    /// SSE before.
    pub cost_before: f64,
    /// SSE after.
    pub cost_after: f64,
    /// `100 (1 − after/before)`.
    pub improvement_pct: f64,
}

/// An identified plant with everything needed to trust it. Field names are a JSON contract.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identification {
    /// The plant `{k, h, T}`.
    pub plant: Fopdt,
    /// Operating point.
    pub offsets: Offsets,
    /// Fit `100 (1 − ‖y − ŷ‖/‖y − ȳ‖)` (MATLAB `compare` NRMSE) \[%\].
    pub fit_percent: f64,
    /// Root-mean-square output error \[rad/s\].
    pub rmse: f64,
    /// Standard errors (`None` where `JᵀJ` is singular).
    pub std_errors: Option<PerParameter<f64>>,
    /// 95 % intervals `[lo, hi]`.
    pub ci95: Option<PerParameter<[f64; 2]>>,
    /// How the uncertainty was computed.
    pub uncertainty_method: &'static str,
    /// Residual statistics.
    pub residuals: ResidualStats,
    /// Swarm summary.
    pub pso: PsoSummary,
    /// Refinement summary (`None` when disabled).
    pub refinement: Option<RefineSummary>,
    /// Samples used.
    pub samples: usize,
    /// Whether the time grid was uniform (fast path) or not (merged events).
    pub uniform_sampling: bool,
    /// Wall-clock time of the estimation \[s\].
    pub time_s: f64,
    /// Model output on the data's time grid \[rad/s\] (not serialised).
    #[serde(skip)]
    pub fitted: Vec<f64>,
}

struct Problem<'a> {
    t: &'a [f64],
    du: Vec<f64>,
    y: &'a [f64],
    k_bounds: Option<(f64, f64)>,
}

impl Problem<'_> {
    fn x(&self, h: f64, tc: f64, buf: &mut Vec<f64>) {
        unit_response(self.t, &self.du, h, tc, buf);
    }

    /// Best `(k, y0)` for a given response `x`, and the SSE.
    fn project(&self, x: &[f64]) -> (f64, f64, f64) {
        let n = x.len() as f64;
        let (mut sx, mut sxx, mut sy, mut sxy) = (0.0, 0.0, 0.0, 0.0);
        for (&xi, &yi) in x.iter().zip(self.y) {
            sx += xi;
            sxx += xi * xi;
            sy += yi;
            sxy += xi * yi;
        }
        let det = n * sxx - sx * sx;
        let mut k = if det > 1e-14 * n * sxx.max(f64::MIN_POSITIVE) {
            (n * sxy - sx * sy) / det
        } else {
            0.0
        };
        if let Some((lo, hi)) = self.k_bounds {
            k = k.clamp(lo, hi);
        }
        let y0 = (sy - k * sx) / n;
        let sse = x
            .iter()
            .zip(self.y)
            .map(|(xi, yi)| (yi - y0 - k * xi).powi(2))
            .sum();
        (k, y0, sse)
    }
}

/// Identify `k, h, T` and the output offset from `data`. `progress(i, n)` is called once per
/// swarm iteration.
pub fn identify(
    data: &Dataset,
    opts: &IdentOptions,
    progress: impl FnMut(usize, usize),
) -> Result<Identification, IdentError> {
    let start = Instant::now();
    if opts.pso.swarm < 2 || opts.pso.iterations < 1 {
        return Err(IdentError::BadOption {
            name: "--swarm/--iterations",
            reason: format!(
                "need at least 2 particles and 1 iteration, got {} and {}",
                opts.pso.swarm, opts.pso.iterations
            ),
        });
    }
    let span = data.span();
    let h_b = opts.bounds.h.unwrap_or((0.0, 0.5 * span));
    let t_b = opts
        .bounds
        .t
        .unwrap_or(((data.min_interval() / 10.0).max(1e-5 * span), 2.0 * span));
    let u0 = data.u()[0];
    let prob = Problem {
        t: data.t(),
        du: data.u().iter().map(|u| u - u0).collect(),
        y: data.y(),
        k_bounds: opts.bounds.k,
    };
    let n = data.len();
    let cost = |p: &[f64]| {
        let mut x = Vec::with_capacity(n);
        prob.x(p[0], p[1].exp(), &mut x);
        prob.project(&x).2
    };
    let pso_opts = PsoOptions {
        parallel: opts.pso.parallel && n >= 500,
        ..opts.pso
    };
    let sw = minimize(
        cost,
        &[h_b.0, t_b.0.ln()],
        &[h_b.1, t_b.1.ln()],
        &pso_opts,
        progress,
    );
    let (h1, t1) = (sw.best[0], sw.best[1].exp());
    let mut x = Vec::with_capacity(n);
    prob.x(h1, t1, &mut x);
    let (k1, y01, _) = prob.project(&x);

    // Refinement over p = (k, h, T, y0); residual r = y0 + k x − y.
    let k_b = opts.bounds.k.unwrap_or((-f64::MAX, f64::MAX));
    let lo = [k_b.0, h_b.0, t_b.0, -f64::MAX];
    let hi = [k_b.1, h_b.1, t_b.1, f64::MAX];
    let residuals = |p: &[f64], out: &mut Vec<f64>| {
        let mut x = Vec::with_capacity(n);
        prob.x(p[1], p[2], &mut x);
        out.clear();
        out.extend(x.iter().zip(prob.y).map(|(xi, yi)| p[3] + p[0] * xi - yi));
    };
    let dmin = data.min_interval();
    let jacobian = |p: &[f64], _r: &[f64]| {
        let (k, h, tc) = (p[0], p[1], p[2]);
        let mut x = Vec::new();
        prob.x(h, tc, &mut x);
        let dh = 1e-4 * h.max(dmin);
        let (ha, hb) = ((h - dh).max(h_b.0), h + dh);
        let (mut xa, mut xb) = (Vec::new(), Vec::new());
        prob.x(ha, tc, &mut xa);
        prob.x(hb, tc, &mut xb);
        let dt = 1e-5 * tc;
        let (mut xc, mut xd) = (Vec::new(), Vec::new());
        prob.x(h, tc - dt, &mut xc);
        prob.x(h, tc + dt, &mut xd);
        DMatrix::from_fn(n, 4, |i, j| match j {
            0 => x[i],
            1 => k * (xb[i] - xa[i]) / (hb - ha),
            2 => k * (xd[i] - xc[i]) / (2.0 * dt),
            _ => 1.0,
        })
    };
    let p0 = [k1, h1, t1, y01];
    let (p, refinement, jac) = if opts.refine {
        let r = levenberg_marquardt(residuals, jacobian, &p0, &lo, &hi, 100);
        let summary = RefineSummary {
            iterations: r.iterations,
            cost_before: r.initial_cost,
            cost_after: r.cost,
            improvement_pct: 100.0 * (1.0 - r.cost / r.initial_cost.max(f64::MIN_POSITIVE)),
        };
        (r.params, Some(summary), r.jacobian)
    } else {
        let mut r = Vec::new();
        residuals(&p0, &mut r);
        (p0.to_vec(), None, jacobian(&p0, &r))
    };
    let (k, h, tc, y0) = (p[0], p[1], p[2], p[3]);
    if k == 0.0 || !k.is_finite() {
        return Err(IdentError::BadOption {
            name: "data",
            reason: "the output does not respond to the input (estimated k = 0)".into(),
        });
    }
    let plant = Fopdt::new(k, h, tc)?;
    prob.x(h, tc, &mut x);
    let fitted: Vec<f64> = x.iter().map(|xi| y0 + k * xi).collect();
    let e: Vec<f64> = data.y().iter().zip(&fitted).map(|(y, f)| y - f).collect();
    let sse: f64 = e.iter().map(|v| v * v).sum();
    let ybar = data.y().iter().sum::<f64>() / n as f64;
    let sst: f64 = data.y().iter().map(|y| (y - ybar).powi(2)).sum();
    let mean = e.iter().sum::<f64>() / n as f64;
    let var = e.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    let lag1 = if var > 0.0 {
        e.windows(2)
            .map(|w| (w[0] - mean) * (w[1] - mean))
            .sum::<f64>()
            / (n as f64 * var)
    } else {
        0.0
    };
    let s2 = sse / (n as f64 - 4.0);
    let cov = (jac.transpose() * &jac).try_inverse().map(|m| m * s2);
    let se = cov.as_ref().and_then(|c| {
        let v: Vec<f64> = (0..4).map(|i| c[(i, i)].max(0.0).sqrt()).collect();
        v.iter().all(|x| x.is_finite()).then(|| PerParameter {
            k: v[0],
            h: v[1],
            t: v[2],
            y0: v[3],
        })
    });
    let ci = se.map(|s| PerParameter {
        k: [k - 1.96 * s.k, k + 1.96 * s.k],
        h: [h - 1.96 * s.h, h + 1.96 * s.h],
        t: [tc - 1.96 * s.t, tc + 1.96 * s.t],
        y0: [y0 - 1.96 * s.y0, y0 + 1.96 * s.y0],
    });
    Ok(Identification {
        plant,
        offsets: Offsets { u0, y0 },
        fit_percent: if sst > 0.0 {
            100.0 * (1.0 - (sse / sst).sqrt())
        } else {
            0.0
        },
        rmse: (sse / n as f64).sqrt(),
        std_errors: se,
        ci95: ci,
        uncertainty_method: "jacobian: cov = s^2 (J^T J)^-1 at the optimum, 95 % = +-1.96 sigma",
        residuals: ResidualStats {
            mean,
            std: var.sqrt(),
            max_abs: e.iter().fold(0.0, |m: f64, v| m.max(v.abs())),
            lag1_autocorrelation: lag1,
        },
        pso: PsoSummary {
            swarm: opts.pso.swarm,
            iterations: sw.iterations,
            evaluations: sw.evaluations,
            seed: opts.pso.seed,
            converged: sw.converged,
            cost: sw.cost,
            bounds: Bounds {
                k: opts.bounds.k,
                h: Some(h_b),
                t: Some(t_b),
            },
        },
        refinement,
        samples: n,
        uniform_sampling: is_uniform(data.t()),
        time_s: start.elapsed().as_secs_f64(),
        fitted,
    })
}
