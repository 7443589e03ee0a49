//! Full, exact-delay analysis of one PI design: roots, step and disturbance responses, margins,
//! position in the stability region.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;
use tandem_pi::PiGains;
use tandem_plant::{
    continuous_response, digital_response, Accuracy, Convergence, DisturbanceMetrics, Fopdt,
    LoopResponse, LoopSpec, PlantBox, ResponseSpec, StepMetrics,
};
use tandem_spectrum::Root;

use crate::closed_loop::closed_loop_spectrum;
use crate::region::{stability_region, StabilityRegion};
use crate::rules::{pi_sigma, tune_until, Method, MethodName, SigmaDesign};
use crate::{margins, Margins, TuningError};

/// Simulation settings for the responses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalysisOptions {
    /// Simulated time \[s\]; default `20 (h + |T|)`.
    pub duration: Option<f64>,
    /// Period of the recorded responses \[s\]; default `(h + |T|)/2000`. The metrics do not
    /// depend on it: they come from the converged solution between samples.
    pub dt: Option<f64>,
    /// Settling band as a fraction (default 0.02 = 2 %).
    pub settling_band: f64,
    /// Analyse the digital PI at this control period \[s\] instead of the continuous PI.
    pub control_period: Option<f64>,
    /// Keep the sampled responses (for CSV and plots); metrics never need them.
    pub record: bool,
    /// Accuracy the metrics are refined to.
    pub accuracy: Accuracy,
    /// Report the decay cost of rounding the gains to this many significant digits.
    pub round_digits: Option<u32>,
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        Self {
            duration: None,
            dt: None,
            settling_band: 0.02,
            control_period: None,
            record: true,
            accuracy: Accuracy::default(),
            round_digits: None,
        }
    }
}

impl AnalysisOptions {
    /// `(duration, record period)` actually used for `plant`.
    #[must_use]
    pub fn effective(&self, plant: &Fopdt) -> (f64, f64) {
        let (d, dt) = LoopSpec::default_for(plant);
        (self.duration.unwrap_or(d), self.dt.unwrap_or(dt))
    }
}

/// Which PI the responses simulate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Controller {
    /// The continuous PI of the analysis, `C(s) = Kp + Ki/s`.
    Continuous,
    /// The sampled PI with a zero-order hold at a control period.
    Digital,
}

impl Controller {
    /// `Digital` when a control period is given.
    #[must_use]
    pub fn for_period(control_period: Option<f64>) -> Self {
        if control_period.is_some() {
            Self::Digital
        } else {
            Self::Continuous
        }
    }
}

/// Which loop the metrics describe, and how their accuracy was established.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Numerics {
    /// `"continuous"` (the PI of the analysis) or `"digital"` (sampled PI, zero-order hold).
    pub controller: Controller,
    /// Control period of the digital PI \[s\].
    pub control_period_s: Option<f64>,
    /// Simulated horizon \[s\].
    pub duration_s: f64,
    /// Refinement of the reference-step response.
    pub step: Convergence,
    /// Refinement of the disturbance response.
    pub disturbance: Convergence,
}

/// Where a design sits relative to the stability region and the PI-sigma optimum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RegionPosition {
    /// Inside the σ = 0 stability region (D-partition polygon).
    pub inside_stability_region: bool,
    /// Euclidean distance to the σ = 0 boundary in the (Kp, Ki) plane.
    pub distance_to_boundary: f64,
    /// Decay rate achieved as a fraction of the PI-sigma optimum σ* (1 = the optimum).
    pub decay_fraction_of_optimum: Option<f64>,
}

/// Everything tandem reports about one design; field names are a JSON contract.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignReport {
    /// Method name.
    pub method: MethodName,
    /// Proportional gain \[V/(rad/s)\].
    pub kp: f64,
    /// Integral gain \[V/rad\].
    pub ki: f64,
    /// Integral time `Kp/Ki` \[s\].
    pub ti: Option<f64>,
    /// Standard-form gain `Kc = Kp`.
    pub kc: f64,
    /// Rule parameters (e.g. `lambda_s`, `tau_c_s`).
    pub parameters: BTreeMap<String, f64>,
    /// Largest real part of the closed-loop roots \[1/s\].
    pub spectral_abscissa: Option<f64>,
    /// `−spectral_abscissa`, the exponential decay rate \[1/s\].
    pub decay_rate: Option<f64>,
    /// All closed-loop roots have negative real part.
    pub stable: bool,
    /// The classification behind `stable` (stable, marginal, unstable, unverifiable).
    pub stability: crate::closed_loop::Stability,
    /// Rightmost roots (up to 8), conjugate pairs both listed.
    pub dominant_roots: Vec<Root>,
    /// The root list was verified complete by the argument principle.
    pub roots_verified: bool,
    /// Unit reference step metrics; `None` for an unstable loop.
    pub step: Option<StepMetrics>,
    /// Unit load-disturbance (input) step metrics; `None` for an unstable loop.
    pub disturbance: Option<DisturbanceMetrics>,
    /// Frequency-domain margins.
    pub margins: Margins,
    /// Position relative to the stability region.
    pub region: Option<RegionPosition>,
    /// PI-sigma details (sigma method only).
    pub sigma: Option<SigmaDesign>,
    /// How the step metrics were computed (`None` for an unstable loop).
    pub numerics: Option<Numerics>,
    /// How the `fastest` design was found and verified (fastest method only).
    pub fastest: Option<crate::fastest::FastestInfo>,
    /// Worst case over a plant uncertainty box, when one was given.
    pub robust: Option<crate::robust::RobustReport>,
    /// PI-sigma under an Ms limit (sigma with a limit only).
    pub sigma_ms: Option<crate::rules::SigmaMsDesign>,
    /// Decay lost by rounding the gains, when asked.
    pub rounding: Option<crate::rules::Rounding>,
}

/// A report with the simulated responses behind it.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The report.
    pub report: DesignReport,
    /// Reference step response (empty when unstable).
    pub servo: LoopResponse,
    /// Load disturbance response (empty when unstable).
    pub regulator: LoopResponse,
}

/// Shared per-plant context so several designs reuse one region and one σ*.
#[derive(Debug, Clone)]
pub struct PlantContext {
    /// The plant.
    pub plant: Fopdt,
    /// The σ = 0 stability region (None if h = 0 or empty).
    pub region: Option<StabilityRegion>,
    /// The PI-sigma optimum σ* \[1/s\], when it exists.
    pub sigma_star: Option<f64>,
    /// The PI-sigma design σ* comes from: [`analyse`] takes it for [`Method::Sigma`] rather
    /// than designing it again (a quarter of a `tandem step --methods sigma`).
    pub sigma: Option<SigmaDesign>,
}

impl PlantContext {
    /// Compute the context (σ = 0 region and σ*; failures there are not errors).
    pub fn new(plant: &Fopdt) -> Self {
        let sigma = pi_sigma(plant).ok();
        Self {
            plant: *plant,
            region: stability_region(plant, 0.0).ok().flatten(),
            sigma_star: sigma.map(|d| d.sigma_star),
            sigma,
        }
    }
}

/// Tune with `method` and analyse the result.
///
/// ```
/// use tandem_plant::Fopdt;
/// use tandem_tuning::analysis::{analyse, AnalysisOptions, PlantContext};
/// use tandem_tuning::Method;
///
/// let ctx = PlantContext::new(&Fopdt::seed_right());
/// let a = analyse(&ctx, &Method::Sigma, &AnalysisOptions::default()).unwrap();
/// // PI-sigma on the paper's right wheel: Kp = 0.2384 V/(rad/s), no overshoot.
/// assert!((a.report.kp - 0.2384).abs() < 1e-4);
/// assert!(a.report.step.unwrap().overshoot_pct < 0.01);
/// ```
pub fn analyse(
    ctx: &PlantContext,
    method: &Method,
    opts: &AnalysisOptions,
) -> Result<Analysis, TuningError> {
    analyse_until(ctx, method, opts, &AtomicBool::new(false))
}

/// [`analyse`] whose design stops with [`TuningError::Cancelled`] soon after `stop` is set
/// ([`crate::rules::tune_until`]).
pub fn analyse_until(
    ctx: &PlantContext,
    method: &Method,
    opts: &AnalysisOptions,
    stop: &AtomicBool,
) -> Result<Analysis, TuningError> {
    if let (Method::Fastest(spec), Some(ts)) = (method, opts.control_period) {
        return sampled_fastest(ctx, spec, ts, opts, stop);
    }
    let design = match (method, ctx.sigma) {
        // The same design as tune_until's (pi_sigma of the same plant), already made.
        (Method::Sigma, Some(s)) => crate::rules::Design::of_sigma(s),
        _ => tune_until(&ctx.plant, method, stop)?,
    };
    let mut a = analyse_gains(ctx, &design.gains, design.method, opts)?;
    if let Some((name, v)) = design.parameter {
        a.report.parameters.insert(name, v);
    }
    a.report.sigma = design.sigma;
    a.report.fastest = design.fastest;
    a.report.sigma_ms = design.sigma_ms;
    if let Some(digits) = opts.round_digits {
        a.report.rounding = Some(crate::rules::rounding_cost(
            &ctx.plant,
            &design.gains,
            a.report.decay_rate,
            digits,
        )?);
    }
    Ok(a)
}

/// Delays a `fastest` design for a sampled PI tries, in control periods: the zero-order
/// hold's mean delay `Ts/2` first (Åström & Wittenmark, *Computer-Controlled Systems*, 3rd
/// ed., §7.2: a loop sampled every `Ts` with its output held behaves like the continuous one
/// with `e^{−s Ts/2}` added), then more while the digital loop still overshoots.
pub const SAMPLING_DELAYS: [f64; 3] = [0.5, 0.75, 1.0];

/// How far the digital loop may exceed the `fastest` overshoot limit before the next delay
/// of [`SAMPLING_DELAYS`] is tried \[percentage points\].
pub const SAMPLED_OVERSHOOT_SLACK_PP: f64 = 0.1;

/// `fastest` for a PI sampled every `ts`: designed for the plant (and box) with a delay of
/// [`SAMPLING_DELAYS`] added to `h`, analysed as the digital loop on the plant itself; the
/// first design whose digital step keeps the overshoot limit within
/// [`SAMPLED_OVERSHOOT_SLACK_PP`] and settles is taken; when none does, the period is refused
/// ([`TuningError::Infeasible`], naming the overshoot found). The delay added is reported as
/// the parameter `sampling_delay_s`; the design's `fastest` record is of the shifted plant and
/// box (the pipeline's `robust` report is over the box as given). The continuous design analysed digitally
/// overshoots: 2.76 % and 3.09 % on the paper's plants at `Ts = 10 ms`.
fn sampled_fastest(
    ctx: &PlantContext,
    spec: &crate::fastest::FastestSpec,
    ts: f64,
    opts: &AnalysisOptions,
    stop: &AtomicBool,
) -> Result<Analysis, TuningError> {
    let p = &ctx.plant;
    for (i, frac) in SAMPLING_DELAYS.into_iter().enumerate() {
        let extra = frac * ts;
        let plant = Fopdt::new(p.k(), p.h() + extra, p.t())?;
        let uncertainty = spec
            .uncertainty
            .map(|b| PlantBox::new(b.k, [b.h[0] + extra, b.h[1] + extra], b.t))
            .transpose()?;
        let shifted = Method::Fastest(crate::fastest::FastestSpec {
            uncertainty,
            ..*spec
        });
        let design = tune_until(&plant, &shifted, stop)?;
        let mut a = analyse_gains(ctx, &design.gains, design.method, opts)?;
        if let Some((name, v)) = design.parameter {
            a.report.parameters.insert(name, v);
        }
        a.report
            .parameters
            .insert("sampling_delay_s".to_string(), extra);
        a.report.fastest = design.fastest;
        if let Some(digits) = opts.round_digits {
            a.report.rounding = Some(crate::rules::rounding_cost(
                p,
                &design.gains,
                a.report.decay_rate,
                digits,
            )?);
        }
        let within = a.report.step.as_ref().is_some_and(|s| {
            s.settling_time_s.is_some()
                && s.overshoot_pct <= spec.max_overshoot_pct + SAMPLED_OVERSHOOT_SLACK_PP
        });
        if a.report.stable && within {
            return Ok(a);
        }
        if i + 1 == SAMPLING_DELAYS.len() {
            let what = match (&a.report.step, a.report.stable) {
                (Some(s), true) if s.settling_time_s.is_some() => {
                    format!("overshoots {:.3} %", s.overshoot_pct)
                }
                (_, true) => "does not settle".to_string(),
                _ => "is not stable".to_string(),
            };
            return Err(TuningError::Infeasible {
                constraint: "--max-overshoot",
                detail: format!(
                    "sampled every {ts} s, the fastest design for {extra} s more delay still {what} \
                     (limit {} % + {SAMPLED_OVERSHOOT_SLACK_PP} point): shorten --control-period",
                    spec.max_overshoot_pct
                ),
            });
        }
    }
    Err(TuningError::Infeasible {
        constraint: "--control-period",
        detail: "no sampling delay to design with".into(),
    })
}

/// Analyse given gains (labelled `method`).
pub fn analyse_gains(
    ctx: &PlantContext,
    gains: &PiGains,
    method: MethodName,
    opts: &AnalysisOptions,
) -> Result<Analysis, TuningError> {
    let plant = &ctx.plant;
    let h = plant.h();
    let mut sp = closed_loop_spectrum(plant, gains, None)?;
    if sp.roots.is_empty() && h > 0.0 {
        sp = closed_loop_spectrum(plant, gains, Some(-20.0 / h))?;
    }
    let sa = sp.spectral_abscissa;
    let stability = crate::closed_loop::classify(plant, gains, &sp);
    let stable = stability.is_stable();
    let (mut servo, mut regulator) = (LoopResponse::default(), LoopResponse::default());
    let (mut step, mut disturbance, mut numerics) = (None, None, None);
    if stable {
        let r = responses(plant, gains, opts)?;
        (servo, regulator) = (r.servo, r.regulator);
        (step, disturbance, numerics) = (r.step, r.disturbance, Some(r.numerics));
    }
    let region = ctx.region.as_ref().map(|r| RegionPosition {
        inside_stability_region: r.contains(gains.kp(), gains.ki()),
        distance_to_boundary: r.distance_to_boundary(gains.kp(), gains.ki()),
        decay_fraction_of_optimum: match (sa, ctx.sigma_star) {
            (Some(s), Some(star)) if stable && s < 0.0 => Some(-s / star),
            _ => None,
        },
    });
    let report = DesignReport {
        method,
        kp: gains.kp(),
        ki: gains.ki(),
        ti: gains.ti(),
        kc: gains.kc(),
        parameters: BTreeMap::new(),
        spectral_abscissa: sa,
        decay_rate: if stable { sa.map(|s| -s) } else { None },
        stable,
        stability,
        dominant_roots: sp.roots.iter().take(8).copied().collect(),
        roots_verified: sp.is_verified(),
        step,
        disturbance,
        margins: margins(plant, gains)?,
        region,
        sigma: None,
        numerics,
        fastest: None,
        robust: None,
        sigma_ms: None,
        rounding: None,
    };
    Ok(Analysis {
        report,
        servo,
        regulator,
    })
}

/// Converged servo and regulator responses of one loop.
#[derive(Debug, Clone)]
pub struct Responses {
    /// Reference-step metrics.
    pub step: Option<StepMetrics>,
    /// Disturbance metrics.
    pub disturbance: Option<DisturbanceMetrics>,
    /// Recorded reference-step response (empty unless `opts.record`).
    pub servo: LoopResponse,
    /// Recorded disturbance response (empty unless `opts.record`).
    pub regulator: LoopResponse,
    /// How they were computed.
    pub numerics: Numerics,
}

/// Unit reference step and unit load step of the loop `gains` around `plant`, continuous PI
/// (or digital at `opts.control_period`), refined to `opts.accuracy`.
pub fn responses(
    plant: &Fopdt,
    gains: &PiGains,
    opts: &AnalysisOptions,
) -> Result<Responses, TuningError> {
    let (duration, dt) = opts.effective(plant);
    let spec = |reference: f64, disturbance: f64| ResponseSpec {
        duration,
        reference,
        disturbance,
        band: opts.settling_band,
        record_period: opts.record.then_some(dt),
    };
    let run = |s: ResponseSpec| match opts.control_period {
        Some(tc) => digital_response(plant, gains, tc, &s, &opts.accuracy),
        None => continuous_response(plant, gains, &s, &opts.accuracy),
    };
    let (sv, csv) = run(spec(1.0, 0.0))?;
    let (rg, crg) = run(spec(0.0, 1.0))?;
    Ok(Responses {
        step: sv.step,
        disturbance: rg.disturbance,
        servo: sv.response,
        regulator: rg.response,
        numerics: Numerics {
            controller: Controller::for_period(opts.control_period),
            control_period_s: opts.control_period,
            duration_s: duration,
            step: csv,
            disturbance: crg,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The context's PI-sigma design, which `analyse` reuses, is the one `tune` makes, for
    /// plants where it exists; where it does not, `analyse` reports tune's error.
    #[test]
    fn sigma_from_the_context_is_the_tuned_one() {
        for p in [
            Fopdt::seed_right(),
            Fopdt::seed_left(),
            Fopdt::new(2.0, 0.3, 0.05).unwrap(),
            Fopdt::new(0.5, 0.01, 4.0).unwrap(),
        ] {
            let ctx = PlantContext::new(&p);
            let a = analyse(&ctx, &Method::Sigma, &AnalysisOptions::default()).unwrap();
            let d = crate::rules::tune(&p, &Method::Sigma).unwrap();
            assert_eq!((a.report.kp, a.report.ki), (d.gains.kp(), d.gains.ki()));
            assert_eq!(a.report.sigma, d.sigma);
            assert_eq!(ctx.sigma, d.sigma);
        }
        let no_delay = Fopdt::new(1.0, 0.0, 0.1).unwrap();
        let ctx = PlantContext::new(&no_delay);
        assert!(ctx.sigma.is_none());
        let e = analyse(&ctx, &Method::Sigma, &AnalysisOptions::default()).unwrap_err();
        let t = crate::rules::tune(&no_delay, &Method::Sigma).unwrap_err();
        assert_eq!(e.to_string(), t.to_string());
    }

    /// Overshoot [%] of the unit step of `tandem_pi::DigitalPi` (gains `g`, period `ts`)
    /// around the exact-delay stepper `tandem_plant::sim::DelayedFopdt` on a 0.1 ms grid: a
    /// route to the digital loop that shares no code with `digital_response`'s.
    fn stepped_overshoot(p: &Fopdt, g: &PiGains, ts: f64) -> f64 {
        let dt = 1e-4;
        let mut sim = tandem_plant::sim::DelayedFopdt::new(p, dt, 0.0, 0.0).unwrap();
        let mut pi = tandem_pi::DigitalPi::new(tandem_pi::PiConfig::new(*g, ts).unwrap());
        let per = (ts / dt).round() as usize;
        let (mut y, mut u, mut peak) = (0.0, 0.0, 0.0f64);
        for i in 0..(20.0 * (p.h() + p.t()) / dt) as usize {
            if i % per == 0 {
                u = pi.update(1.0, y);
            }
            y = sim.step(u);
            peak = peak.max(y);
        }
        100.0 * (peak - 1.0).max(0.0)
    }

    #[test]
    fn fastest_at_a_control_period_is_designed_for_the_sampled_loop() {
        let ts = 0.01;
        let digital = AnalysisOptions {
            control_period: Some(ts),
            ..Default::default()
        };
        let fastest = Method::Fastest(crate::fastest::FastestSpec::default());
        for name in ["seed-right", "seed-left"] {
            let p = Fopdt::builtin(name).unwrap();
            let ctx = PlantContext::new(&p);
            let a = analyse(&ctx, &fastest, &digital).unwrap();
            // Ts/2 overshoots 0.40 % and 0.62 % (above the slack): 3Ts/4 is taken for both.
            let extra = a.report.parameters["sampling_delay_s"];
            assert!((extra - 0.75 * ts).abs() < 1e-15, "{name}: {extra}");
            let os = a.report.step.unwrap().overshoot_pct;
            assert!(os <= SAMPLED_OVERSHOOT_SLACK_PP, "{name}: {os}");
            // The second route agrees (the fine grid resolves the peak to ~1e-3 pp).
            let g = PiGains::new(a.report.kp, a.report.ki).unwrap();
            let stepped = stepped_overshoot(&p, &g, ts);
            assert!((stepped - os).abs() < 0.01, "{name}: {stepped} vs {os}");
            // The continuous design, sampled, overshoots (2.76 % and 3.09 % measured).
            let c = analyse(&ctx, &fastest, &AnalysisOptions::default()).unwrap();
            let gc = PiGains::new(c.report.kp, c.report.ki).unwrap();
            assert!(stepped_overshoot(&p, &gc, ts) > 2.0, "{name}");
        }
        // A period longer than the plant's delay: refused, naming the overshoot found.
        let p = Fopdt::builtin("seed-left").unwrap();
        let e = analyse(
            &PlantContext::new(&p),
            &fastest,
            &AnalysisOptions {
                control_period: Some(0.2),
                ..Default::default()
            },
        )
        .map(|_| ())
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("--max-overshoot") && e.contains("sampled every 0.2 s"),
            "{e}"
        );
    }

    #[test]
    fn sigma_is_fastest_without_overshoot_on_seed_plants() {
        // The paper's section 5 claim, measured: PI-sigma has the largest decay rate of all
        // rules, and its step response has no overshoot beyond the sampling noise.
        for p in [Fopdt::seed_right(), Fopdt::seed_left()] {
            let ctx = PlantContext::new(&p);
            let opts = AnalysisOptions::default();
            let reports: Vec<DesignReport> = Method::all_rules()
                .iter()
                .map(|m| analyse(&ctx, m, &opts).unwrap().report)
                .collect();
            let sigma = &reports[0];
            for r in &reports[1..] {
                assert!(
                    sigma.decay_rate.unwrap() > r.decay_rate.unwrap(),
                    "{} vs {}",
                    sigma.method,
                    r.method
                );
            }
            assert!(sigma.step.unwrap().overshoot_pct < 1.0, "{:?}", sigma.step);
            assert!((sigma.region.unwrap().decay_fraction_of_optimum.unwrap() - 1.0).abs() < 1e-6);
            assert!(reports.iter().all(|r| r.stable && r.roots_verified));
        }
    }

    #[test]
    fn unstable_manual_gains_are_reported_not_simulated() {
        let p = Fopdt::seed_right();
        let ctx = PlantContext::new(&p);
        let a = analyse(
            &ctx,
            &Method::Manual { kp: 5.0, ki: 50.0 },
            &AnalysisOptions::default(),
        )
        .unwrap();
        assert!(!a.report.stable);
        assert!(a.report.step.is_none());
        assert!(!a.report.region.unwrap().inside_stability_region);
    }
}
