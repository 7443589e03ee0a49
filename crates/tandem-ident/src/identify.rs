//! The estimator: `y(t) = y0 + k x(t; h, T)` fitted by least squares (sum of squared output
//! errors, SSE), with the global optimum established by two independent searches.
//!
//! 1. **Variable projection** (Golub & Pereyra, *SIAM J. Numer. Anal.* 10(2), 1973): for fixed
//!    `(h, T)` the model is linear in `k` and `y0`, so `k = Sxy/Sxx` and `y0 = ȳ − k x̄`
//!    (centred sums) and `SSE(h, T) = Syy − 2k Sxy + k² Sxx`, all in one pass over the record
//!    without storing the response. Every search below is over `(h, ln T)` only.
//! 2. **Coarse to fine**: records longer than [`SEARCH_SAMPLES`] are searched globally on a
//!    decimated copy (every `m`-th sample; the input averaged over each block of `m`, held),
//!    then refined on the full record.
//! 3. **Profile scan** (deterministic): `h` on a grid dense near zero — `0`, `Δ/4`, `Δ/2`,
//!    `3Δ/4`, then every sample `jΔ` for `j = 1..=`[`SCAN_DENSE_SAMPLES`], then log-spaced by
//!    8 % up to the bound — times `T` on a log grid (8 points per decade, 16 to 64 points).
//!    Cost: cells × samples.
//! 4. **PSO** ([`crate::pso`], the paper's method) searches the same `(h, ln T)` box.
//! 5. **Refinement**: box-constrained Levenberg–Marquardt on `(k, h, T, y0)` from the best
//!    [`SCAN_CANDIDATES`] local minima of the scan and from the swarm's best. The optimum is
//!    *established* when the swarm's refined minimum agrees with the scan's (SSE within
//!    1e-6 relative) or is the better one.
//! 6. **Uncertainty**: `cov = s² (JᵀJ)⁻¹` with `s² = SSE/(n − 4)` at the optimum (asymptotic,
//!    white noise); 95 % intervals `± 1.96 σ`, clipped to the physical limits `h >= 0`,
//!    `T > 0` and labelled when clipped.
//!
//! Memory: the record (24 bytes per sample) plus about 64 bytes per sample of working buffers
//! (input deviation and five response buffers for the Jacobian), plus the search record.

use std::borrow::Cow;
use std::cell::RefCell;
use std::time::Instant;

use nalgebra::{Matrix4, Vector4};
use rayon::prelude::*;
use serde::Serialize;
use tandem_plant::Fopdt;

use crate::data::{quote, Dataset};
use crate::error::BoundsError;
use crate::model::{is_uniform, unit_response, ZohDelay};
use crate::pso::{minimize, PsoOptions};
use crate::IdentError;

/// Largest swarm accepted.
pub const MAX_SWARM: usize = 4096;
/// Most swarm iterations accepted.
pub const MAX_ITERATIONS: usize = 100_000;
/// Largest swarm work accepted: particles × (iterations + 1) × samples of the search record
/// (about a minute on one core).
pub const MAX_SWARM_WORK: f64 = 2e10;
/// Records longer than this are searched globally on a decimated copy of about this length.
pub const SEARCH_SAMPLES: usize = 16_384;
/// The profile scan visits every whole-sample delay up to this many samples.
pub const SCAN_DENSE_SAMPLES: usize = 32;
/// Local minima of the scan refined by Levenberg–Marquardt.
pub const SCAN_CANDIDATES: usize = 4;
/// Records up to this length get a profile-likelihood interval for `h`; longer ones the
/// clipped Wald interval.
pub const PROFILE_MAX_SAMPLES: usize = 50_000;
/// `χ²₁` 95 % quantile: the profile interval is `{h : SSE_p(h) <= SSE (1 + q/(n − 4))}`.
const CHI2_1_95: f64 = 3.841_458_820_694_124;
/// Fit below which there is no result: the output does not respond measurably \[%\].
pub const MIN_FIT_PERCENT: f64 = 1.0;
/// Fit below which a warning is given \[%\].
pub const POOR_FIT_PERCENT: f64 = 50.0;
/// Lag-1 residual autocorrelation above which a warning is given.
pub const AUTOCORRELATION_WARNING: f64 = 0.8;
/// Salt of the derived seed of the one swarm restart (when the first swarm disagrees).
pub const RESTART_SALT: u64 = 0x9E37_79B9_7F4A_7C15;
/// Relative SSE agreement between the swarm's and the scan's refined minima.
pub const AGREEMENT_TOL: f64 = 1e-6;

/// Optional search bounds, `k=LO:HI,h=LO:HI,T=LO:HI` in text form.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Bounds {
    /// Static gain range \[output unit / input unit\] (default: unbounded, least squares).
    pub k: Option<(f64, f64)>,
    /// Dead-time range \[time unit\] (default `[0, span/2]`).
    pub h: Option<(f64, f64)>,
    /// Time-constant range \[time unit\] (default `[max(Δt_min/10, 1e-5 span), 2 span]`).
    #[serde(rename = "T")]
    pub t: Option<(f64, f64)>,
}

impl Bounds {
    /// Parse `k=LO:HI,h=LO:HI,T=LO:HI` (any subset, any order, each at most once) and check
    /// the ranges: `LO < HI`, `h >= 0`, `T > 0`.
    pub fn parse(spec: &str) -> Result<Self, BoundsError> {
        let mut b = Bounds::default();
        for part in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let q = || quote(part);
            let (name, range) = part
                .split_once('=')
                .ok_or_else(|| BoundsError::Syntax { part: q() })?;
            let (lo, hi) = range
                .split_once(':')
                .ok_or_else(|| BoundsError::Syntax { part: q() })?;
            let num = |s: &str| {
                s.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| BoundsError::NotANumber {
                        part: q(),
                        text: quote(s),
                    })
            };
            let (lo, hi) = (num(lo)?, num(hi)?);
            if lo >= hi {
                return Err(BoundsError::Order { part: q() });
            }
            let (slot, label) = match name.trim() {
                "k" => (&mut b.k, "k"),
                "h" if lo < 0.0 => return Err(BoundsError::NegativeDelay { part: q() }),
                "h" => (&mut b.h, "h"),
                "T" if lo <= 0.0 => return Err(BoundsError::NonPositiveT { part: q() }),
                "T" => (&mut b.t, "T"),
                other => return Err(BoundsError::Unknown { name: quote(other) }),
            };
            if slot.is_some() {
                return Err(BoundsError::Repeated { name: label });
            }
            *slot = Some((lo, hi));
        }
        Ok(b)
    }
}

/// Unit labels of the record (defaults s, V, rad/s). They label the report; the estimator is
/// unit-agnostic.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Units {
    /// Time unit (default `s`).
    pub time: String,
    /// Input unit (default `V`).
    pub input: String,
    /// Output unit (default `rad/s`).
    pub output: String,
}

impl Default for Units {
    fn default() -> Self {
        Self {
            time: "s".into(),
            input: "V".into(),
            output: "rad/s".into(),
        }
    }
}

impl Units {
    /// Unit of the gain `k`: output per input, e.g. `(rad/s)/V`.
    #[must_use]
    pub fn gain(&self) -> String {
        let wrap = |s: &str| {
            if s.contains(['/', ' ', '*', '^']) {
                format!("({s})")
            } else {
                s.to_string()
            }
        };
        format!("{}/{}", wrap(&self.output), wrap(&self.input))
    }

    fn labels(&self) -> UnitLabels {
        UnitLabels {
            time: self.time.clone(),
            input: self.input.clone(),
            output: self.output.clone(),
            k: self.gain(),
            h: self.time.clone(),
            t: self.time.clone(),
            y0: self.output.clone(),
            u0: self.input.clone(),
        }
    }
}

/// The unit of every quantity in the report.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct UnitLabels {
    /// Time column, `time_s` excepted (always seconds of wall clock).
    pub time: String,
    /// Input column.
    pub input: String,
    /// Output column, `rmse`, `residuals`.
    pub output: String,
    /// Gain `k`.
    pub k: String,
    /// Dead time `h`.
    pub h: String,
    /// Time constant `T`.
    #[serde(rename = "T")]
    pub t: String,
    /// Output offset `y0`.
    pub y0: String,
    /// Input operating point `u0`.
    pub u0: String,
}

/// Estimator settings.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentOptions {
    /// Swarm settings (seed included).
    pub pso: PsoOptions,
    /// Search bounds.
    pub bounds: Bounds,
    /// Run the Levenberg–Marquardt refinement (otherwise the best grid cell or swarm
    /// position, with `k`, `y0` projected, is the result).
    pub refine: bool,
    /// Unit labels of the record.
    pub units: Units,
}

impl Default for IdentOptions {
    fn default() -> Self {
        Self {
            pso: PsoOptions::default(),
            bounds: Bounds::default(),
            refine: true,
            units: Units::default(),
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

/// The asymptotic covariance `s² (JᵀJ)⁻¹` of the estimates at the optimum, `s² = SSE/(n − 4)`
/// (Seber & Wild, *Nonlinear Regression*, §2.1): what a Monte Carlo over the identified plant
/// draws from (`tandem simulate --monte-carlo N --uncertainty cov --from ident.json`).
/// Units are the products of the parameters' units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Covariance {
    /// The order of the rows and columns: `["k", "h", "T", "y0"]`.
    pub order: [&'static str; 4],
    /// The symmetric matrix.
    pub matrix: [[f64; 4]; 4],
}

/// Residual statistics `e = y − ŷ` \[output unit\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ResidualStats {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    /// Largest |e|.
    pub max_abs: f64,
    /// Lag-1 autocorrelation (≈ 0 for white residuals; near 1 means unmodelled dynamics).
    pub lag1_autocorrelation: f64,
}

/// Operating point of the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Offsets {
    /// Input operating point, the first input sample \[input unit\].
    pub u0: f64,
    /// Output offset estimated with the plant \[output unit\].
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
    /// The swarm stopped by its tolerance, its refined minimum is the global one (agrees with
    /// the profile scan's, or is lower) and the fit is usable (>= [`POOR_FIT_PERCENT`]).
    pub converged: bool,
    /// The swarm stopped by its tolerance (not the iteration limit).
    pub stopped_by_tolerance: bool,
    /// Sum of squared errors at the swarm's best (on the search record).
    pub cost: f64,
    /// Bounds searched: `h` and `T` (and `k` if given).
    pub bounds: Bounds,
}

/// What the refinement did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RefineSummary {
    /// Levenberg–Marquardt iterations of the final refinement.
    pub iterations: usize,
    /// SSE of the global phase's best, on the full record, `k` and `y0` projected.
    pub cost_before: f64,
    /// SSE after.
    pub cost_after: f64,
    /// `100 (1 − after/before)`.
    pub improvement_pct: f64,
}

/// How the global optimum was established.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SearchSummary {
    /// The algorithm.
    pub method: &'static str,
    /// Samples of the search record (the full record, or its decimated copy).
    pub search_samples: usize,
    /// Decimation factor of the search record (1: none).
    pub decimation: usize,
    /// Delay grid points of the profile scan.
    pub scan_h_points: usize,
    /// Time-constant grid points of the profile scan.
    pub scan_t_points: usize,
    /// SSE of the best scan cell (search record).
    pub scan_best_cost: f64,
    /// Local minima of the scan refined.
    pub scan_candidates: usize,
    /// Best refined scan minimum (search record).
    pub scan_refined_cost: f64,
    /// The swarm's refined minimum (search record).
    pub swarm_refined_cost: f64,
    /// `100 (swarm_refined / best − 1)`: how far above the best the swarm alone ended \[%\].
    pub swarm_excess_percent: f64,
    /// Swarm restarts (0 or 1: a second swarm, seed `seed ^` [`RESTART_SALT`], runs when the
    /// first one's refined minimum is above the scan's).
    pub swarm_restarts: usize,
    /// The swarm's and the scan's refined minima agree (within [`AGREEMENT_TOL`]).
    pub agreement: bool,
    /// The optimum is established: scan and swarm agree, or the swarm found the lower one.
    pub optimum_established: bool,
    /// In words.
    pub established_by: String,
    /// Wall time of the global phase (scan, swarm, refinement on the search record) \[s\].
    pub global_time_s: f64,
    /// Wall time of the refinement on the full record \[s\] (0 without decimation).
    pub full_refine_time_s: f64,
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
    /// Root-mean-square output error \[output unit\].
    pub rmse: f64,
    /// Sum of squared errors at the optimum \[output unit²\].
    pub sse: f64,
    /// Standard errors (`None` where `JᵀJ` is singular).
    pub std_errors: Option<PerParameter<f64>>,
    /// 95 % intervals `[lo, hi]`, clipped to `h >= 0`, `T >= 0` (see `ci95_clipped`).
    pub ci95: Option<PerParameter<[f64; 2]>>,
    /// The covariance of `(k, h, T, y0)` behind `std_errors` (`None` where `JᵀJ` is
    /// singular). The interval of `h` may come from its profile instead (`ci95_h_method`).
    pub covariance: Option<Covariance>,
    /// Parameters whose interval was clipped at a physical limit or search bound (`h`, `T`).
    pub ci95_clipped: Vec<&'static str>,
    /// How the `h` interval was computed: `profile likelihood` (records up to
    /// [`PROFILE_MAX_SAMPLES`]) or `wald` (`± 1.96 σ`).
    pub ci95_h_method: &'static str,
    /// How the uncertainty was computed.
    pub uncertainty_method: &'static str,
    /// Residual statistics.
    pub residuals: ResidualStats,
    /// How the optimum was established.
    pub search: SearchSummary,
    /// Swarm summary.
    pub pso: PsoSummary,
    /// Refinement summary (`None` when disabled).
    pub refinement: Option<RefineSummary>,
    /// Warnings in words (estimate on a bound, poor fit, autocorrelated residuals, interval
    /// crossing a physical limit, optimum not established).
    pub warnings: Vec<String>,
    /// Machine-readable codes of `warnings`, same order: `on_bound`, `poor_fit`,
    /// `autocorrelated_residuals`, `interval_clipped`, `sign_undetermined`,
    /// `optimum_not_established`.
    pub warning_codes: Vec<&'static str>,
    /// Units of every quantity.
    pub units: UnitLabels,
    /// Samples used.
    pub samples: usize,
    /// Whether the time grid was uniform (fast path) or not (merged events).
    pub uniform_sampling: bool,
    /// Wall-clock time of the estimation \[s\].
    pub time_s: f64,
    /// Model output on the data's time grid (not serialised).
    #[serde(skip)]
    pub fitted: Vec<f64>,
}

/// `(k, y0, SSE)` for fixed `(h, T)`.
#[derive(Debug, Clone, Copy)]
struct Proj {
    k: f64,
    y0: f64,
    sse: f64,
}

/// A record prepared for the search: input deviation, output, grid.
struct Rec<'a> {
    t: Cow<'a, [f64]>,
    du: Cow<'a, [f64]>,
    y: Cow<'a, [f64]>,
    /// Sample period of a uniform grid.
    dt: Option<f64>,
    /// Mean sample interval.
    step: f64,
    ymean: f64,
    /// Centred output `y − ȳ`.
    yc: Vec<f64>,
    syy: f64,
    k_bounds: Option<(f64, f64)>,
}

thread_local! {
    static BUF: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

impl<'a> Rec<'a> {
    fn new(
        t: Cow<'a, [f64]>,
        du: Cow<'a, [f64]>,
        y: Cow<'a, [f64]>,
        uniform: bool,
        k_bounds: Option<(f64, f64)>,
    ) -> Self {
        let n = t.len();
        let step = (t[n - 1] - t[0]) / (n - 1) as f64;
        let ymean = y.iter().sum::<f64>() / n as f64;
        let yc: Vec<f64> = y.iter().map(|v| v - ymean).collect();
        let syy = yc.iter().map(|v| v * v).sum();
        Self {
            yc,
            dt: uniform.then_some(step),
            step,
            t,
            du,
            y,
            ymean,
            syy,
            k_bounds,
        }
    }

    fn n(&self) -> usize {
        self.t.len()
    }

    fn response(&self, h: f64, tc: f64, out: &mut Vec<f64>) {
        match self.dt {
            Some(dt) => ZohDelay::new(dt, h, tc).fill(&self.du, out),
            None => unit_response(&self.t, &self.du, h, tc, out),
        }
    }

    /// Variable projection: best `k`, `y0` and the SSE for `(h, T)`, in one pass.
    fn project(&self, h: f64, tc: f64) -> Proj {
        let sums = match self.dt {
            Some(dt) => ZohDelay::new(dt, h, tc).sums(&self.du, &self.yc),
            None => BUF.with(|b| {
                let mut b = b.borrow_mut();
                unit_response(&self.t, &self.du, h, tc, &mut b);
                b.iter()
                    .zip(self.yc.iter())
                    .fold((0.0, 0.0, 0.0), |(a, c, d), (&x, &w)| {
                        (a + x, c + x * x, d + x * w)
                    })
            }),
        };
        self.finish(sums)
    }

    /// Projected SSE of one delay and several time constants (four per pass on a uniform
    /// grid).
    fn project_row(&self, h: f64, ts: &[f64]) -> Vec<f64> {
        let Some(dt) = self.dt else {
            return ts.iter().map(|&tc| self.project(h, tc).sse).collect();
        };
        let mut out = Vec::with_capacity(ts.len());
        for c in ts.chunks(4) {
            if c.len() == 4 {
                let z: [ZohDelay; 4] = std::array::from_fn(|i| ZohDelay::new(dt, h, c[i]));
                for s in ZohDelay::sums4(&z, &self.du, &self.yc) {
                    out.push(self.finish(s).sse);
                }
            } else {
                out.extend(c.iter().map(|&tc| self.project(h, tc).sse));
            }
        }
        out
    }

    /// `(k, y0, SSE)` from the sums `(Σx, Σx², Σx (y − ȳ))`.
    fn finish(&self, (sx, sxx, sxy): (f64, f64, f64)) -> Proj {
        let ym = self.ymean;
        let n = self.n() as f64;
        let xbar = sx / n;
        let sxx_c = (sxx - sx * xbar).max(0.0);
        let mut k = if sxx_c > 1e-300 { sxy / sxx_c } else { 0.0 };
        if let Some((lo, hi)) = self.k_bounds {
            k = k.clamp(lo, hi);
        }
        let sse = (self.syy - 2.0 * k * sxy + k * k * sxx_c).max(0.0);
        Proj {
            k,
            y0: ym - k * xbar,
            sse,
        }
    }

    /// SSE of the full parameter vector `(k, h, T, y0)`, residual by residual.
    fn sse(&self, p: &[f64; 4], buf: &mut Vec<f64>) -> f64 {
        self.response(p[1], p[2], buf);
        buf.iter()
            .zip(self.y.iter())
            .map(|(x, y)| (p[3] + p[0] * x - y).powi(2))
            .sum()
    }

    /// `JᵀJ`, `Jᵀr` and SSE at `p`; `J` rows `[x, k ∂x/∂h, k ∂x/∂T, 1]` (central differences of
    /// the exact model in `h` and `T`, one-sided at the lower `h` bound).
    fn normal(
        &self,
        p: &[f64; 4],
        h_lo: f64,
        bufs: &mut [Vec<f64>; 5],
    ) -> (Matrix4<f64>, Vector4<f64>, f64) {
        let (k, h, tc, y0) = (p[0], p[1], p[2], p[3]);
        let dh = 1e-3 * self.step;
        let (ha, hb) = if h - dh < h_lo {
            (h, h + dh)
        } else {
            (h - dh, h + dh)
        };
        let dtc = 1e-5 * tc;
        let [x, xa, xb, xc, xd] = bufs;
        self.response(h, tc, x);
        self.response(ha, tc, xa);
        self.response(hb, tc, xb);
        self.response(h, tc - dtc, xc);
        self.response(h, tc + dtc, xd);
        // Upper triangle of JᵀJ (the last column of J is 1) and Jᵀr, in scalars.
        let mut a = [0.0f64; 10];
        let mut g = [0.0f64; 4];
        let mut sse = 0.0;
        let (ih, it) = (k / (hb - ha), k / (2.0 * dtc));
        for i in 0..x.len() {
            let (j0, j1, j2) = (x[i], ih * (xb[i] - xa[i]), it * (xd[i] - xc[i]));
            let r = y0 + k * j0 - self.y[i];
            a[0] += j0 * j0;
            a[1] += j0 * j1;
            a[2] += j0 * j2;
            a[3] += j0;
            a[4] += j1 * j1;
            a[5] += j1 * j2;
            a[6] += j1;
            a[7] += j2 * j2;
            a[8] += j2;
            g[0] += j0 * r;
            g[1] += j1 * r;
            g[2] += j2 * r;
            g[3] += r;
            sse += r * r;
        }
        a[9] = x.len() as f64;
        let jtj = Matrix4::new(
            a[0], a[1], a[2], a[3], a[1], a[4], a[5], a[6], a[2], a[5], a[7], a[8], a[3], a[6],
            a[8], a[9],
        );
        (jtj, Vector4::from(g), sse)
    }

    /// Decimated copy: every `m`-th sample of time and output, the input averaged over each
    /// block of `m` samples and held.
    fn decimate(&self, m: usize) -> Rec<'static> {
        let n = self.n();
        let nc = n.div_ceil(m);
        let t: Vec<f64> = (0..nc).map(|j| self.t[j * m]).collect();
        let y: Vec<f64> = (0..nc).map(|j| self.y[j * m]).collect();
        let du: Vec<f64> = (0..nc)
            .map(|j| {
                let s = &self.du[j * m..((j + 1) * m).min(n)];
                s.iter().sum::<f64>() / s.len() as f64
            })
            .collect();
        Rec::new(
            Cow::Owned(t),
            Cow::Owned(du),
            Cow::Owned(y),
            self.dt.is_some(),
            self.k_bounds,
        )
    }
}

/// Outcome of one Levenberg–Marquardt refinement.
#[derive(Debug, Clone, Copy)]
struct Fit {
    p: [f64; 4],
    sse: f64,
    iterations: usize,
    jtj: Matrix4<f64>,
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

/// The profile scan's delay grid: dense near zero, then log-spaced (see the module docs).
fn h_grid(h_b: (f64, f64), step: f64) -> Vec<f64> {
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
fn t_grid(t_b: (f64, f64)) -> Vec<f64> {
    let decades = (t_b.1 / t_b.0).log10();
    let m = ((8.0 * decades).ceil() as usize).clamp(16, 96);
    let (a, b) = (t_b.0.ln(), t_b.1.ln());
    (0..m)
        .map(|i| (a + (b - a) * i as f64 / (m - 1) as f64).exp())
        .collect()
}

/// Profile-likelihood 95 % interval of `h` (Venzon & Moolgavkar, *Appl. Stat.* 37, 1988):
/// the delays whose profile SSE, minimised over `k`, `y0` (projection) and `T` (golden
/// section in `ln T` within ±0.5 of the optimum), stays below `SSE (1 + χ²₁,₀.₉₅/(n − 4))`.
/// Each end is bracketed outward from `h0` by doubling steps and located by 24 bisections;
/// the profile is continuous but not smooth in `h`, which bisection does not need. Returns
/// the interval and whether each end stopped at a search bound.
fn profile_h(
    rec: &Rec,
    (h0, t0, sse0): (f64, f64, f64),
    h_b: (f64, f64),
    t_b: (f64, f64),
    sigma: f64,
) -> ([f64; 2], [bool; 2]) {
    let thr = sse0 * (1.0 + CHI2_1_95 / (rec.n() as f64 - 4.0));
    let (ulo, uhi) = (
        (t0.ln() - 0.5).max(t_b.0.ln()),
        (t0.ln() + 0.5).min(t_b.1.ln()),
    );
    let prof = |h: f64| {
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let f = |u: f64| rec.project(h, u.exp()).sse;
        let (mut a, mut b) = (ulo, uhi);
        let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
        let (mut fc, mut fd) = (f(c), f(d));
        for _ in 0..25 {
            if fc < fd {
                (b, d, fd) = (d, c, fc);
                c = b - g * (b - a);
                fc = f(c);
            } else {
                (a, c, fc) = (c, d, fd);
                d = a + g * (b - a);
                fd = f(d);
            }
        }
        fc.min(fd).min(f(t0.ln()))
    };
    let mut ends = [h0; 2];
    let mut at_bound = [false; 2];
    let first = if sigma.is_finite() && sigma > 0.0 {
        2.0 * sigma
    } else {
        0.25 * rec.step
    };
    for (side, dir) in [(0usize, -1.0f64), (1, 1.0)] {
        let bound = if side == 0 { h_b.0 } else { h_b.1 };
        let mut inside = h0;
        let mut step = first.max(1e-9 * rec.step);
        let mut outside = None;
        for _ in 0..40 {
            let mut cand = h0 + dir * step;
            let last = (cand - bound) * dir >= 0.0;
            if last {
                cand = bound;
            }
            if prof(cand) > thr {
                outside = Some(cand);
                break;
            }
            inside = cand;
            if last {
                break;
            }
            step *= 2.0;
        }
        match outside {
            Some(mut out) => {
                for _ in 0..24 {
                    let mid = 0.5 * (inside + out);
                    if prof(mid) > thr {
                        out = mid;
                    } else {
                        inside = mid;
                    }
                }
                ends[side] = inside;
            }
            None => {
                ends[side] = inside;
                at_bound[side] = true;
            }
        }
    }
    (ends, at_bound)
}

/// Check swarm settings against the caps; `search_samples` is the length of the record the
/// swarm will search.
pub fn check_swarm(pso: &PsoOptions, search_samples: usize) -> Result<(), IdentError> {
    if !(2..=MAX_SWARM).contains(&pso.swarm) {
        return Err(IdentError::SwarmSize {
            swarm: pso.swarm,
            max: MAX_SWARM,
        });
    }
    if !(1..=MAX_ITERATIONS).contains(&pso.iterations) {
        return Err(IdentError::Iterations {
            iterations: pso.iterations,
            max: MAX_ITERATIONS,
        });
    }
    let work = pso.swarm as f64 * (pso.iterations as f64 + 1.0) * search_samples as f64;
    if work > MAX_SWARM_WORK {
        return Err(IdentError::SwarmWork {
            work,
            samples: search_samples,
            max: MAX_SWARM_WORK,
        });
    }
    Ok(())
}

/// Identify `k, h, T` and the output offset from `data`. `progress(i, n)` is called once per
/// swarm iteration.
///
/// ```
/// use tandem_ident::synth::{synthesize, SynthSpec};
/// use tandem_ident::{identify, IdentOptions};
/// use tandem_plant::Fopdt;
/// let spec = SynthSpec { noise: 0.01, ..SynthSpec::step(Fopdt::seed_right()) };
/// let data = synthesize(&spec).unwrap();
/// let id = identify(&data, &IdentOptions::default(), |_, _| {}).unwrap();
/// approx::assert_abs_diff_eq!(id.plant.h(), 0.084, epsilon = 1e-3);
/// assert!(id.search.optimum_established && id.warnings.is_empty());
/// ```
pub fn identify(
    data: &Dataset,
    opts: &IdentOptions,
    progress: impl FnMut(usize, usize),
) -> Result<Identification, IdentError> {
    let start = Instant::now();
    let n = data.len();
    let decimation = n.div_ceil(SEARCH_SAMPLES);
    let search_n = n.div_ceil(decimation);
    check_swarm(&opts.pso, search_n)?;
    let span = data.span();
    let h_b = opts.bounds.h.unwrap_or((0.0, 0.5 * span));
    let t_b = opts
        .bounds
        .t
        .unwrap_or(((data.min_interval() / 10.0).max(1e-5 * span), 2.0 * span));
    let u0 = data.u()[0];
    let uniform = is_uniform(data.t());
    let full = Rec::new(
        Cow::Borrowed(data.t()),
        Cow::Owned(data.u().iter().map(|u| u - u0).collect()),
        Cow::Borrowed(data.y()),
        uniform,
        opts.bounds.k,
    );
    let coarse_owned = (decimation > 1).then(|| full.decimate(decimation));
    let search = coarse_owned.as_ref().unwrap_or(&full);
    let parallel = opts.pso.parallel && search.n() >= 500;

    // Profile scan.
    // The scan covers the bounds, but no delay beyond the record's span (no response at
    // all) and no time constant more than 100 times outside the default range (a step or an
    // integrator there): such cells carry no information and would thin the grid. The swarm
    // and the refinement still search the whole box.
    let scan_h = (h_b.0, h_b.1.min(h_b.0.max(span)));
    let t_def = ((data.min_interval() / 10.0).max(1e-5 * span), 2.0 * span);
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
    let scan_best_cost = minima.first().map_or(f64::INFINITY, |m| m.0);

    // Swarm.
    let pso_opts = PsoOptions {
        parallel,
        ..opts.pso
    };
    // The swarm searches `(ln(h − h_lo + Δ), ln T)`: like the scan, dense near the smallest
    // delays, where a linear coordinate would leave a few-sample delay almost unvisited.
    let hmap = |s: f64| (s.exp() - search.step + h_b.0).clamp(h_b.0, h_b.1);
    let s_b = (search.step.ln(), (h_b.1 - h_b.0 + search.step).ln());
    let run_swarm = |o: &PsoOptions, prog: &mut dyn FnMut(usize, usize)| {
        let mut sw = minimize(
            |p: &[f64]| search.project(hmap(p[0]), p[1].exp()).sse,
            &[s_b.0, t_b.0.ln()],
            &[s_b.1, t_b.1.ln()],
            o,
            prog,
        );
        sw.best[0] = hmap(sw.best[0]);
        sw
    };
    let mut progress = progress;
    let mut sw = run_swarm(&pso_opts, &mut progress);
    // Refinement of the candidates on the search record.
    let k_b = opts.bounds.k.unwrap_or((-f64::MAX, f64::MAX));
    let lo = [k_b.0, h_b.0, t_b.0, -f64::MAX];
    let hi = [k_b.1, h_b.1, t_b.1, f64::MAX];
    let start_point = |rec: &Rec, h: f64, tc: f64| {
        let pr = rec.project(h, tc);
        ([pr.k, h, tc, pr.y0], pr.sse)
    };
    let refine_on = |rec: &Rec, p: [f64; 4], sse: f64| -> Fit {
        if opts.refine {
            levenberg_marquardt(rec, p, &lo, &hi, 200)
        } else {
            Fit {
                p,
                sse,
                iterations: 0,
                jtj: Matrix4::zeros(),
            }
        }
    };
    let scan_starts: Vec<([f64; 4], f64)> = minima
        .iter()
        .map(|&(_, i, j)| start_point(search, hs[i], ts[j]))
        .collect();
    let refine_all = |starts: &[([f64; 4], f64)]| -> Vec<Fit> {
        if parallel {
            starts
                .par_iter()
                .map(|&(p, s)| refine_on(search, p, s))
                .collect()
        } else {
            starts
                .iter()
                .map(|&(p, s)| refine_on(search, p, s))
                .collect()
        }
    };
    let mut scan_fits = refine_all(&scan_starts);
    scan_fits.sort_by(|a, b| a.sse.total_cmp(&b.sse));
    let scan_refined_cost = scan_fits.first().map_or(f64::INFINITY, |f| f.sse);
    // Agreement of a refined swarm minimum with the scan's, and whether it is the lower.
    let compare = |f: &Fit| {
        let scale = scan_refined_cost
            .min(f.sse)
            .max(1e-300 * search.syy.max(1e-300));
        let same_point = scan_fits.first().is_some_and(|g| {
            (f.p[1] - g.p[1]).abs() <= 1e-9 * search.step && (f.p[2] / g.p[2] - 1.0).abs() <= 1e-9
        });
        let agree = (f.sse - scan_refined_cost).abs() <= AGREEMENT_TOL * scale || same_point;
        (agree, f.sse < scan_refined_cost && !agree, scale)
    };
    let (swp, sws) = start_point(search, sw.best[0], sw.best[1].exp());
    let mut swarm_fit = refine_on(search, swp, sws);
    let (mut agreement, mut swarm_lower, mut scale) = compare(&swarm_fit);
    let mut swarm_restarts = 0;
    if !agreement && !swarm_lower {
        // One restart with a derived seed: a second independent swarm.
        let again = run_swarm(
            &PsoOptions {
                seed: opts.pso.seed ^ RESTART_SALT,
                ..pso_opts
            },
            &mut |_, _| {},
        );
        swarm_restarts = 1;
        let (p, s) = start_point(search, again.best[0], again.best[1].exp());
        let fit2 = refine_on(search, p, s);
        let (a2, l2, sc2) = compare(&fit2);
        sw.evaluations += again.evaluations;
        if a2 || l2 || fit2.sse < swarm_fit.sse {
            swarm_fit = fit2;
            (agreement, swarm_lower, scale) = (a2, l2, sc2);
        }
    }
    let swarm_excess_percent = 100.0 * (swarm_fit.sse / scale - 1.0).max(0.0);
    let established_by = if agreement && swarm_restarts > 0 {
        "profile scan and swarm reach the same minimum (the swarm after one restart)".to_string()
    } else if agreement {
        "profile scan and swarm reach the same minimum".to_string()
    } else if swarm_lower {
        format!(
            "the swarm found a minimum {:.3e} % below the profile scan's; kept",
            100.0 * (1.0 - swarm_fit.sse / scan_refined_cost)
        )
    } else {
        format!(
            "the profile scan's minimum is kept; the swarm alone ended {swarm_excess_percent:.3e} % above it"
        )
    };
    // Candidates, best first.
    let mut cands: Vec<Fit> = scan_fits.clone();
    cands.push(swarm_fit);
    cands.sort_by(|a, b| a.sse.total_cmp(&b.sse));

    // Fine phase on the full record.
    let global_time_s = start.elapsed().as_secs_f64();
    let (best, cost_before) = if decimation > 1 {
        let mut distinct: Vec<Fit> = Vec::new();
        for c in &cands {
            // A second basin is refined on the full record only when the search record
            // cannot tell it from the best (within 1 %).
            if distinct.len() == 2 || (!distinct.is_empty() && c.sse > 1.01 * cands[0].sse) {
                break;
            }
            if distinct.iter().all(|d| {
                (d.p[1] - c.p[1]).abs() > search.step || (d.p[2] / c.p[2] - 1.0).abs() > 1e-3
            }) {
                distinct.push(*c);
            }
        }
        let fits: Vec<(Fit, f64)> = distinct
            .iter()
            .map(|c| {
                let (p, s) = start_point(&full, c.p[1], c.p[2]);
                (refine_on(&full, p, s), full.sse(&p, &mut Vec::new()))
            })
            .collect();
        fits.into_iter()
            .min_by(|a, b| a.0.sse.total_cmp(&b.0.sse))
            .map_or((cands[0], f64::NAN), |x| x)
    } else {
        // The global phase's best point before refinement, `k` and `y0` projected.
        let (h0, t0) = match minima.first() {
            Some(&(c, i, j)) if c <= sw.cost => (hs[i], ts[j]),
            _ => (sw.best[0], sw.best[1].exp()),
        };
        let (p0, _) = start_point(&full, h0, t0);
        (cands[0], full.sse(&p0, &mut Vec::new()))
    };
    let full_refine_time_s = if decimation > 1 {
        start.elapsed().as_secs_f64() - global_time_s
    } else {
        0.0
    };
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

    // Uncertainty at the optimum (the Jacobian of the final point on the full record).
    let jtj = if opts.refine && best.iterations > 0 {
        best.jtj
    } else {
        let mut bufs: [Vec<f64>; 5] = std::array::from_fn(|_| Vec::new());
        full.normal(&best.p, h_b.0, &mut bufs).0
    };
    let s2 = sse / (n as f64 - 4.0);
    let covariance = jtj.try_inverse().and_then(|c| {
        let matrix: [[f64; 4]; 4] = std::array::from_fn(|i| {
            // Symmetrised: the inverse of a symmetric matrix is symmetric up to rounding.
            std::array::from_fn(|j| 0.5 * (c[(i, j)] + c[(j, i)]) * s2)
        });
        matrix
            .iter()
            .flatten()
            .all(|x| x.is_finite())
            .then_some(Covariance {
                order: ["k", "h", "T", "y0"],
                matrix,
            })
    });
    let se = jtj.try_inverse().and_then(|c| {
        let v: Vec<f64> = (0..4).map(|i| (c[(i, i)] * s2).max(0.0).sqrt()).collect();
        v.iter().all(|x| x.is_finite()).then(|| PerParameter {
            k: v[0],
            h: v[1],
            t: v[2],
            y0: v[3],
        })
    });
    let mut warnings = Vec::new();
    let mut codes = Vec::new();
    let mut warn = |code: &'static str, msg: String| {
        codes.push(code);
        warnings.push(msg);
    };
    let mut clipped = Vec::new();
    let h_profile = (n <= PROFILE_MAX_SAMPLES && sse > 1e-20 * full.syy && opts.refine)
        .then(|| profile_h(&full, (h, tc, sse), h_b, t_b, se.map_or(f64::NAN, |s| s.h)));
    let ci95_h_method = if h_profile.is_some() {
        "profile likelihood"
    } else {
        "wald"
    };
    let ci = se.map(|s| {
        let w = |v: f64, s: f64| [v - 1.96 * s, v + 1.96 * s];
        let mut c = PerParameter {
            k: w(k, s.k),
            h: w(h, s.h),
            t: w(tc, s.t),
            y0: w(y0, s.y0),
        };
        if let Some((ends, at_bound)) = h_profile {
            c.h = ends;
            if at_bound[0] || at_bound[1] {
                clipped.push("h");
            }
        } else if c.h[0] < 0.0 {
            c.h[0] = 0.0;
            clipped.push("h");
        }
        if c.t[0] <= 0.0 {
            c.t[0] = 0.0;
            clipped.push("T");
        }
        c
    });
    let u = &opts.units;
    // On a bound: within 1e-6 of the bound width, the width capped by the parameter's own
    // scale (the span for h, one e-fold for ln T, |k| for k) so a huge box flags nothing.
    let on = |v: f64, b: (f64, f64), log: bool, scale: f64| {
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
    };
    for (name, v, b, log, scale, unit) in [
        ("h", h, Some(h_b), false, span, u.time.clone()),
        ("T", tc, Some(t_b), true, 1.0, u.time.clone()),
        ("k", k, opts.bounds.k, false, k.abs(), u.gain()),
    ] {
        if let Some((side, bound)) = b.and_then(|b| on(v, b, log, scale)) {
            let hint = if name == "h" && side == "lower" && bound == 0.0 {
                "the delay is zero or below what the record resolves"
            } else {
                "the least-squares optimum may lie beyond it; widen the bounds or check the record"
            };
            warn(
                "on_bound",
                format!("estimate on a bound: {name} = {v:.6e} {unit} is on its {side} search bound {bound:.6e} {unit}; {hint}"),
            );
        }
    }
    if fit_percent < POOR_FIT_PERCENT {
        warn(
            "poor_fit",
            format!("fit {fit_percent:.2} % is below {POOR_FIT_PERCENT} %: the model explains little of the output; do not trust the parameters"),
        );
    }
    // Residuals at rounding level (an exact fit) are not evidence of a bad model.
    let exact = (sse / n as f64).sqrt() <= 1e-9 * (yhi - ylo);
    if lag1 > AUTOCORRELATION_WARNING && !exact {
        warn(
            "autocorrelated_residuals",
            format!("strongly autocorrelated residuals (lag-1 {lag1:.3} > {AUTOCORRELATION_WARNING}): the model may be inadequate (unmodelled dynamics, a non-steady start, drift) and the intervals too narrow"),
        );
    }
    if let (Some(c), Some(s)) = (ci, se) {
        for &name in &clipped {
            let msg = match (name, h_profile) {
                ("h", Some((_, at))) => {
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
                    let (v, sd) = if name == "h" { (h, s.h) } else { (tc, s.t) };
                    format!(
                        "the 95 % interval of {name} ({v:.6e} +- {:.3e} {}) crosses the physical limit {name} {} 0 and is clipped there",
                        1.96 * sd,
                        u.time,
                        if name == "h" { ">=" } else { ">" }
                    )
                }
            };
            warn("interval_clipped", msg);
        }
        if c.k[0] < 0.0 && c.k[1] > 0.0 {
            warn(
                "sign_undetermined",
                format!("the 95 % interval of k [{:.4e}, {:.4e}] {} contains 0: the sign of the gain is not determined", c.k[0], c.k[1], u.gain()),
            );
        }
    }
    let optimum_established = agreement || swarm_lower;
    if !optimum_established {
        warn(
            "optimum_not_established",
            format!("the swarm and the profile scan disagree (swarm {swarm_excess_percent:.3e} % above); the scan's minimum is reported"),
        );
    }
    let refinement = opts.refine.then(|| RefineSummary {
        iterations: best.iterations,
        cost_before,
        cost_after: sse,
        improvement_pct: 100.0 * (1.0 - sse / cost_before.max(f64::MIN_POSITIVE)),
    });
    Ok(Identification {
        plant,
        offsets: Offsets { u0, y0 },
        fit_percent,
        rmse: (sse / n as f64).sqrt(),
        sse,
        std_errors: se,
        ci95: ci,
        covariance,
        ci95_clipped: clipped,
        ci95_h_method,
        uncertainty_method: if h_profile.is_some() {
            "h: profile likelihood, SSE_p(h) <= SSE (1 + 3.84/(n - 4)); k, T, y0: jacobian, cov = s^2 (J^T J)^-1, 95 % = +-1.96 sigma, T clipped at T > 0"
        } else {
            "jacobian: cov = s^2 (J^T J)^-1 at the optimum, 95 % = +-1.96 sigma, clipped at h >= 0 and T > 0"
        },
        residuals: ResidualStats {
            mean,
            std: var.sqrt(),
            max_abs,
            lag1_autocorrelation: lag1,
        },
        search: SearchSummary {
            method: "variable projection; profile scan over (h, ln T) dense near h = 0; PSO; Levenberg-Marquardt from the best scan minima and the swarm's best",
            search_samples: search.n(),
            decimation,
            scan_h_points: nh,
            scan_t_points: nt,
            scan_best_cost,
            scan_candidates: scan_fits.len(),
            scan_refined_cost,
            swarm_refined_cost: swarm_fit.sse,
            swarm_excess_percent,
            swarm_restarts,
            agreement,
            optimum_established,
            established_by,
            global_time_s,
            full_refine_time_s,
        },
        pso: PsoSummary {
            swarm: opts.pso.swarm,
            iterations: sw.iterations,
            evaluations: sw.evaluations,
            seed: opts.pso.seed,
            converged: sw.converged && optimum_established && fit_percent >= POOR_FIT_PERCENT,
            stopped_by_tolerance: sw.converged,
            cost: sw.cost,
            bounds: Bounds {
                k: opts.bounds.k,
                h: Some(h_b),
                t: Some(t_b),
            },
        },
        refinement,
        warnings,
        warning_codes: codes,
        units: u.labels(),
        samples: n,
        uniform_sampling: uniform,
        time_s: start.elapsed().as_secs_f64(),
        fitted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(u: impl Fn(usize) -> f64, y: impl FnMut(usize) -> f64) -> Dataset {
        let t = (0..200).map(|i| i as f64 * 0.01).collect();
        Dataset::new(t, (0..200).map(u).collect(), (0..200).map(y).collect(), "d").unwrap()
    }

    #[test]
    fn regression_issue8_no_response_refused() {
        // The input changes only at the last sample: no model response exists at all.
        let d = data(
            |i| f64::from(u8::from(i == 199)),
            |i| (i as f64 * 0.3).sin(),
        );
        let e = identify(&d, &IdentOptions::default(), |_, _| {}).unwrap_err();
        assert!(matches!(e, IdentError::NoResponse { .. }), "{e}");
        // The output is noise unrelated to the input: refused, not a "fit".
        let mut s = 7u64;
        let d = data(
            |i| f64::from(u8::from(i >= 20)),
            |_| {
                s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                ((s >> 33) as f64 / (1u64 << 31) as f64) - 0.5
            },
        );
        let e = identify(&d, &IdentOptions::default(), |_, _| {}).unwrap_err();
        assert!(matches!(e, IdentError::NoFit { .. }), "{e}");
    }

    #[test]
    fn bounds_parse_refuses_repeats_and_names_the_part() {
        assert_eq!(
            Bounds::parse("k=1:2,k=2:3").unwrap_err(),
            BoundsError::Repeated { name: "k" }
        );
        let b = Bounds::parse(" h=0:0.5 , T=0.01:2 ").unwrap();
        assert_eq!((b.h, b.t, b.k), (Some((0.0, 0.5)), Some((0.01, 2.0)), None));
        assert!(matches!(
            Bounds::parse("T=0:1").unwrap_err(),
            BoundsError::NonPositiveT { .. }
        ));
    }

    #[test]
    fn swarm_caps_are_enforced() {
        let o = |swarm, iterations| PsoOptions {
            swarm,
            iterations,
            ..PsoOptions::default()
        };
        assert!(check_swarm(&o(32, 120), 1500).is_ok());
        assert_eq!(
            check_swarm(&o(1, 120), 1500).unwrap_err(),
            IdentError::SwarmSize {
                swarm: 1,
                max: MAX_SWARM
            }
        );
        assert!(matches!(
            check_swarm(&o(32, MAX_ITERATIONS + 1), 1500),
            Err(IdentError::Iterations { .. })
        ));
        assert!(matches!(
            check_swarm(&o(MAX_SWARM, MAX_ITERATIONS), 1500),
            Err(IdentError::SwarmWork { .. })
        ));
    }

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
