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
//!    8 % up to the bound — times `T` on a log grid (8 points per decade, 16 to 96 points).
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
//! The stages live in private modules of the crate, one file each, called in this order by
//! [`identify()`]: `record.rs` (the record, variable projection, decimation), `scan.rs` (the
//! profile scan), `search.rs` (swarm, restart, refinement of the candidates, agreement),
//! `fine.rs` (the refinement on the full record), `residuals.rs` (the fit and its checks),
//! `uncertainty.rs` (covariance, profile likelihood, intervals), `diagnostics.rs` (warnings)
//! and `report.rs` (this module's [`Identification`]); `lm.rs` holds the one
//! Levenberg–Marquardt.
//!
//! Memory: the record (24 bytes per sample) plus about 64 bytes per sample of working buffers
//! (input deviation and five response buffers for the Jacobian), plus the search record.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use tandem_plant::{BoxSpread, Fopdt, RelativeGaussian, Uncertainty, UncertaintySpec};

use crate::data::{quote, Dataset};
use crate::diagnostics::{self, DiagnosticsInput};
use crate::error::BoundsError;
use crate::fine::{self, FineInput};
use crate::lm::Refiner;
use crate::pso::PsoOptions;
use crate::record;
use crate::report::{self, ReportInput};
use crate::residuals::{self, FinalFitInput};
use crate::scan::{self, ScanInput};
use crate::search::{self, SearchInput};
use crate::uncertainty::{self, UncertaintyInput};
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
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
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

    /// The unit of every quantity of the report.
    pub(crate) fn labels(&self) -> UnitLabels {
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
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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

/// One of the four estimated parameters; serialised as its symbol, `"k"`, `"h"`, `"T"`,
/// `"y0"` (a JSON contract).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Parameter {
    /// Gain `k`.
    #[serde(rename = "k")]
    K,
    /// Dead time `h`.
    #[serde(rename = "h")]
    H,
    /// Time constant `T`.
    #[serde(rename = "T")]
    T,
    /// Output offset `y0`.
    #[serde(rename = "y0")]
    Y0,
}

impl Parameter {
    /// All four, in the order of the parameter vector `(k, h, T, y0)`.
    pub const ALL: [Parameter; 4] = [Parameter::K, Parameter::H, Parameter::T, Parameter::Y0];

    /// The symbol, as serialised: `k`, `h`, `T` or `y0`.
    #[must_use]
    pub fn symbol(&self) -> &'static str {
        match self {
            Parameter::K => "k",
            Parameter::H => "h",
            Parameter::T => "T",
            Parameter::Y0 => "y0",
        }
    }
}

impl std::fmt::Display for Parameter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.symbol())
    }
}

/// How the 95 % interval of `h` was computed; serialised as `"profile likelihood"` or
/// `"wald"` (a JSON contract).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum IntervalMethod {
    /// The profile-likelihood interval (Venzon & Moolgavkar 1988), records up to
    /// [`PROFILE_MAX_SAMPLES`] with refinement.
    #[serde(rename = "profile likelihood")]
    ProfileLikelihood,
    /// The Wald interval `± 1.96 σ`, clipped at `h >= 0`.
    #[serde(rename = "wald")]
    Wald,
}

impl IntervalMethod {
    /// The name, as serialised: `profile likelihood` or `wald`.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            IntervalMethod::ProfileLikelihood => "profile likelihood",
            IntervalMethod::Wald => "wald",
        }
    }
}

impl std::fmt::Display for IntervalMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The machine-readable code of a warning of the report; serialised as the snake-case
/// [`WarningCode::code`] (a JSON contract checked by external tools).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningCode {
    /// `on_bound`: an estimate lies on a search bound.
    OnBound,
    /// `poor_fit`: the fit is below [`POOR_FIT_PERCENT`].
    PoorFit,
    /// `autocorrelated_residuals`: the lag-1 residual autocorrelation is above
    /// [`AUTOCORRELATION_WARNING`].
    AutocorrelatedResiduals,
    /// `interval_clipped`: a 95 % interval was cut at a physical limit or search bound.
    IntervalClipped,
    /// `sign_undetermined`: the 95 % interval of `k` contains 0.
    SignUndetermined,
    /// `optimum_not_established`: the swarm and the profile scan disagree.
    OptimumNotEstablished,
}

impl WarningCode {
    /// Every code.
    pub const ALL: [WarningCode; 6] = [
        WarningCode::OnBound,
        WarningCode::PoorFit,
        WarningCode::AutocorrelatedResiduals,
        WarningCode::IntervalClipped,
        WarningCode::SignUndetermined,
        WarningCode::OptimumNotEstablished,
    ];

    /// The code, as serialised: `on_bound`, `poor_fit`, `autocorrelated_residuals`,
    /// `interval_clipped`, `sign_undetermined` or `optimum_not_established`.
    #[must_use]
    pub fn code(&self) -> &'static str {
        match self {
            WarningCode::OnBound => "on_bound",
            WarningCode::PoorFit => "poor_fit",
            WarningCode::AutocorrelatedResiduals => "autocorrelated_residuals",
            WarningCode::IntervalClipped => "interval_clipped",
            WarningCode::SignUndetermined => "sign_undetermined",
            WarningCode::OptimumNotEstablished => "optimum_not_established",
        }
    }
}

impl std::fmt::Display for WarningCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.code())
    }
}

/// The asymptotic covariance `s² (JᵀJ)⁻¹` of the estimates at the optimum, `s² = SSE/(n − 4)`
/// (Seber & Wild, *Nonlinear Regression*, §2.1): what a Monte Carlo over the identified plant
/// draws from (`tandem simulate --monte-carlo N --uncertainty cov --from ident.json`).
/// Units are the products of the parameters' units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Covariance {
    /// The order of the rows and columns: [`Parameter::ALL`], `["k", "h", "T", "y0"]`.
    pub order: [Parameter; 4],
    /// The symmetric matrix.
    pub matrix: [[f64; 4]; 4],
}

/// Residual statistics `e = y − ŷ` \[output unit\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Offsets {
    /// Input operating point, the first input sample \[input unit\].
    pub u0: f64,
    /// Output offset estimated with the plant \[output unit\].
    pub y0: f64,
}

/// What the swarm did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchSummary {
    /// The algorithm, in words.
    pub method: String,
    /// Samples of the search record (the full record, or its decimated copy).
    pub search_samples: usize,
    /// Decimation factor of the search record (1: none).
    pub decimation: usize,
    /// Delay grid points of the profile scan.
    pub scan_h_points: usize,
    /// Time-constant grid points of the profile scan.
    pub scan_t_points: usize,
    /// SSE of the best scan cell (search record).
    #[serde(with = "tandem_json::unbounded")]
    pub scan_best_cost: f64,
    /// Local minima of the scan refined.
    pub scan_candidates: usize,
    /// Best refined scan minimum (search record).
    #[serde(with = "tandem_json::unbounded")]
    pub scan_refined_cost: f64,
    /// The swarm's refined minimum (search record).
    #[serde(with = "tandem_json::unbounded")]
    pub swarm_refined_cost: f64,
    /// `100 (swarm_refined / best − 1)`: how far above the best the swarm alone ended \[%\].
    #[serde(with = "tandem_json::unbounded")]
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

tandem_json::schema!(
    /// The schema tag of an [`Identification`], `tandem.identification/1`.
    pub IdentificationSchema = "tandem.identification/1"
);

/// An identified plant with everything needed to trust it. Field names are a JSON contract.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Identification {
    /// `"tandem.identification/1"`; a report without it reads as version 1, one with another
    /// tag is refused.
    #[serde(default)]
    pub schema: tandem_json::Schema<IdentificationSchema>,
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
    pub ci95_clipped: Vec<Parameter>,
    /// How the `h` interval was computed: `profile likelihood` (records up to
    /// [`PROFILE_MAX_SAMPLES`]) or `wald` (`± 1.96 σ`).
    pub ci95_h_method: IntervalMethod,
    /// How the uncertainty was computed, in words.
    pub uncertainty_method: String,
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
    pub warning_codes: Vec<WarningCode>,
    /// Units of every quantity.
    pub units: UnitLabels,
    /// Samples used.
    pub samples: usize,
    /// Whether the time grid was uniform (fast path) or not (merged events).
    pub uniform_sampling: bool,
    /// Wall-clock time of the estimation \[s\].
    pub time_s: f64,
    /// Model output on the data's time grid (not serialised: empty after reading a report).
    #[serde(skip)]
    pub fitted: Vec<f64>,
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
    identify_until(data, opts, progress, &AtomicBool::new(false))
}

/// [`identify`] that stops with [`IdentError::Cancelled`] when `stop` is set: it is read
/// between the stages (record preparation, profile scan, global search, fine phase, final
/// fit), each of which takes a fraction of a second on records of up to 10^6 samples
/// (Ctrl-C in Python, a server's time budget).
pub fn identify_until(
    data: &Dataset,
    opts: &IdentOptions,
    progress: impl FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<Identification, IdentError> {
    let check = |stage: &'static str| {
        if stop.load(Ordering::Relaxed) {
            Err(IdentError::Cancelled { stage })
        } else {
            Ok(())
        }
    };
    let start = Instant::now();
    check("record preparation")?;
    let problem = record::prepare(data, opts)?;
    check("profile scan")?;
    let (full, search_rec, bounds) = (&problem.full, problem.search_record(), &problem.bounds);
    let refiner = Refiner::new(opts.refine, bounds);
    let scan = scan::profile_scan(&ScanInput {
        rec: search_rec,
        bounds,
        parallel: problem.parallel,
    });
    check("global search")?;
    let global = search::global_search(
        &SearchInput {
            rec: search_rec,
            bounds,
            scan: &scan,
            pso: &opts.pso,
            parallel: problem.parallel,
            refiner: &refiner,
        },
        progress,
    );
    check("fine phase")?;
    let global_time_s = start.elapsed().as_secs_f64();
    let fine = fine::fine_phase(&FineInput {
        full,
        search_step: search_rec.step,
        decimation: problem.decimation,
        global: &global,
        refiner: &refiner,
    });
    let full_refine_time_s = if problem.decimation > 1 {
        start.elapsed().as_secs_f64() - global_time_s
    } else {
        0.0
    };
    check("final fit")?;
    let fit = residuals::final_fit(&FinalFitInput {
        data,
        full,
        best: &fine.best,
    })?;
    let uncertainty = uncertainty::uncertainty(&UncertaintyInput {
        full,
        best: &fine.best,
        fit: &fit,
        bounds,
        refine: opts.refine,
    });
    let diagnostics = diagnostics::diagnose(&DiagnosticsInput {
        fit: &fit,
        uncertainty: &uncertainty,
        bounds,
        units: &opts.units,
        optimum_established: global.optimum_established,
        swarm_excess_percent: global.swarm_excess_percent,
    });
    Ok(report::report(ReportInput {
        opts,
        problem: &problem,
        scan: &scan,
        global,
        fine: &fine,
        fit,
        uncertainty,
        diagnostics,
        global_time_s,
        full_refine_time_s,
        start,
    }))
}

impl Identification {
    /// The uncertainty model this identification stands for (see
    /// [`tandem_plant::uncertainty`]): `ci95` is the box of its 95 % intervals as ratios to
    /// the estimate ([`BoxSpread::from_intervals`]), `cov` the truncated Gaussian of its
    /// covariance ([`RelativeGaussian::from_covariance`]); a box spec is the box itself.
    pub fn uncertainty(&self, spec: &UncertaintySpec) -> Result<Uncertainty, IdentError> {
        match spec {
            UncertaintySpec::Box(b) => Ok((*b).into()),
            UncertaintySpec::Ci95 => {
                let Some(c) = self.ci95 else {
                    return Err(IdentError::NoUncertainty {
                        what: "95 % intervals (ci95)",
                        why: "J^T J is singular at the optimum; use a box, e.g. k=10%,h=20%,T=20%",
                    });
                };
                Ok(BoxSpread::from_intervals(&self.plant, [c.k, c.h, c.t])?.into())
            }
            UncertaintySpec::Covariance => {
                let Some(c) = self.covariance.filter(|c| c.order == Parameter::ALL) else {
                    return Err(IdentError::NoUncertainty {
                        what: "covariance (covariance, rows and columns k, h, T, y0)",
                        why: "J^T J is singular at the optimum, or the file is not a tandem \
                              identification; use a box, e.g. k=10%,h=20%,T=20%",
                    });
                };
                Ok(RelativeGaussian::from_covariance(&self.plant, &c.matrix)?.into())
            }
        }
    }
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
    fn identify_until_stops_between_stages_when_asked() {
        // A step of 1 V at t = 0.2 s into k = 2, h = 0.05 s, T = 0.1 s, in closed form.
        let y = |i: usize| {
            let t = i as f64 * 0.01 - 0.25;
            if t > 0.0 {
                2.0 * (1.0 - (-t / 0.1).exp())
            } else {
                0.0
            }
        };
        let d = data(|i| f64::from(u8::from(i >= 20)), y);
        let o = IdentOptions::default();
        let e = identify_until(&d, &o, |_, _| {}, &AtomicBool::new(true)).unwrap_err();
        assert_eq!(
            e,
            IdentError::Cancelled {
                stage: "record preparation"
            }
        );
        // Set during the swarm: the global search ends, and nothing after it runs.
        let stop = AtomicBool::new(false);
        let e =
            identify_until(&d, &o, |_, _| stop.store(true, Ordering::Relaxed), &stop).unwrap_err();
        assert_eq!(
            e,
            IdentError::Cancelled {
                stage: "fine phase"
            }
        );
        // Never set: the same plant as identify.
        let a = identify_until(&d, &o, |_, _| {}, &AtomicBool::new(false)).unwrap();
        let b = identify(&d, &o, |_, _| {}).unwrap();
        assert_eq!(a.plant, b.plant);
        assert!((a.plant.k() - 2.0).abs() < 1e-6 && (a.plant.h() - 0.05).abs() < 1e-6);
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
    fn report_round_trips_through_json_and_refuses_another_schema() {
        use crate::synth::{synthesize, Signal, SynthSpec};
        let p = Fopdt::seed_right();
        let plain = SynthSpec {
            noise: 0.01,
            u0: 2.0,
            y0: 0.5,
            ..SynthSpec::step(p)
        };
        // A record whose report has warnings and a clipped interval, so the enums are read too.
        let warned = SynthSpec {
            signal: Signal::Steps,
            noise: 0.01,
            ..SynthSpec::step(p)
        };
        let bounded = IdentOptions {
            bounds: Bounds::parse("k=0.5:1.2,h=0:0.05").unwrap(),
            ..IdentOptions::default()
        };
        for (spec, opts) in [(plain, IdentOptions::default()), (warned, bounded.clone())] {
            let id = identify(&synthesize(&spec).unwrap(), &opts, |_, _| {}).unwrap();
            let text = tandem_json::to_text(&id).unwrap();
            assert!(
                text.contains("\"schema\": \"tandem.identification/1\""),
                "{text}"
            );
            let back: Identification = tandem_json::from_text(&text).unwrap();
            assert!(back.fitted.is_empty());
            assert_eq!(tandem_json::to_text(&back).unwrap(), text);
            assert_eq!(
                Identification {
                    fitted: id.fitted.clone(),
                    ..back
                },
                id
            );
        }
        let id = identify(&synthesize(&warned).unwrap(), &bounded, |_, _| {}).unwrap();
        assert!(
            !id.warning_codes.is_empty() && !id.ci95_clipped.is_empty(),
            "{id:?}"
        );

        let text = tandem_json::to_text(&id).unwrap();
        let other = text.replace("tandem.identification/1", "tandem.tune/1");
        let e = tandem_json::from_text::<Identification>(&other)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("\"tandem.tune/1\"") && e.contains("\"tandem.identification/1\""),
            "{e}"
        );
        // A report written before schema tags reads as version 1.
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v.as_object_mut().unwrap().remove("schema");
        let old: Identification = tandem_json::from_text(&v.to_string()).unwrap();
        assert_eq!(tandem_json::to_text(&old).unwrap(), text);
    }

    #[test]
    fn enum_strings_are_the_json_contract() {
        // External tools match these exact strings: change them only with a new schema.
        fn check<T>(value: T, text: &str, shown: &str)
        where
            T: Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug,
        {
            let json = format!("\"{text}\"");
            assert_eq!(serde_json::to_string(&value).unwrap(), json);
            assert_eq!(serde_json::from_str::<T>(&json).unwrap(), value);
            assert_eq!(shown, text);
        }
        for (c, text) in WarningCode::ALL.into_iter().zip([
            "on_bound",
            "poor_fit",
            "autocorrelated_residuals",
            "interval_clipped",
            "sign_undetermined",
            "optimum_not_established",
        ]) {
            check(c, text, c.code());
            assert_eq!(c.to_string(), text);
        }
        for (p, text) in Parameter::ALL.into_iter().zip(["k", "h", "T", "y0"]) {
            check(p, text, p.symbol());
            assert_eq!(p.to_string(), text);
        }
        for (m, text) in [
            (IntervalMethod::ProfileLikelihood, "profile likelihood"),
            (IntervalMethod::Wald, "wald"),
        ] {
            check(m, text, m.name());
            assert_eq!(m.to_string(), text);
        }
        assert!(serde_json::from_str::<WarningCode>("\"OnBound\"").is_err());
    }
}
