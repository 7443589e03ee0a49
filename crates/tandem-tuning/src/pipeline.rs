//! Several designs at once, as library calls: analyse a list of methods, pick the fastest design
//! without overshoot, write the responses as CSV. The CLI, a web server or a ROS 2 node call
//! these and only parse and print.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};
use tandem_plant::{DisturbanceMetrics, Fopdt, StepMetrics};

use crate::analysis::{
    analyse_until, Analysis, AnalysisOptions, Controller, DesignReport, Numerics, PlantContext,
};
use crate::region::{largest_feasible_sigma, stability_region_with, RegionOptions};
use crate::robust::{worst_case, PlantBox, RobustReport};
use crate::rules::MethodName;
use crate::rules::{pi_sigma, tune_until};
use crate::{Method, StabilityRegion, TuningError};
use tandem_json::Schema;

tandem_json::schema!(
    /// The schema tag of a [`TuneReport`].
    pub TuneSchema = "tandem.tune/1"
);
tandem_json::schema!(
    /// The schema tag of a [`StepReport`].
    pub StepSchema = "tandem.step/1"
);
tandem_json::schema!(
    /// The schema tag of a [`RootsReport`].
    pub RootsSchema = "tandem.roots/1"
);
tandem_json::schema!(
    /// The schema tag of a [`RegionReport`].
    pub RegionSchema = "tandem.region/1"
);

/// A method that could not be applied to this plant, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    /// Method name.
    pub method: MethodName,
    /// The reason, as the library put it.
    pub reason: String,
}

/// The analysed designs and the methods that could not be applied.
#[derive(Debug, Clone)]
pub struct MethodsAnalysis {
    /// One analysis per applicable method, in the order given.
    pub analyses: Vec<Analysis>,
    /// Methods skipped, with their reason.
    pub skipped: Vec<Skipped>,
}

/// Analyse each method. A single method that fails is an error ([`TuningError::Method`]); in a
/// list, failures are skipped with their reason (e.g. lambda on an unstable plant) unless all
/// fail ([`TuningError::NoMethodApplies`]). With `uncertainty`, every design also gets its
/// worst case over the box (`report.robust`).
pub fn analyse_methods(
    ctx: &PlantContext,
    methods: &[Method],
    opts: &AnalysisOptions,
    uncertainty: Option<&PlantBox>,
) -> Result<MethodsAnalysis, TuningError> {
    analyse_methods_until(ctx, methods, opts, uncertainty, &AtomicBool::new(false))
}

/// [`analyse_methods`] that stops with [`TuningError::Cancelled`] soon after `stop` is set:
/// between methods and inside a `fastest` search. A cancellation is never skipped as one
/// method's failure.
pub fn analyse_methods_until(
    ctx: &PlantContext,
    methods: &[Method],
    opts: &AnalysisOptions,
    uncertainty: Option<&PlantBox>,
    stop: &AtomicBool,
) -> Result<MethodsAnalysis, TuningError> {
    let mut analyses = Vec::new();
    let mut skipped = Vec::new();
    for m in methods {
        if stop.load(Ordering::Relaxed) {
            return Err(cancelled());
        }
        let res = analyse_until(ctx, m, opts, stop).and_then(|mut a| {
            if let Some(b) = uncertainty {
                // A sampled design's own verification is over the shifted box: the
                // report's worst case is over the box as given.
                let sampled = a.report.parameters.contains_key("sampling_delay_s");
                let done = a
                    .report
                    .fastest
                    .as_ref()
                    .filter(|_| !sampled)
                    .and_then(|f| f.box_verification.clone());
                a.report.robust = match done {
                    Some(r) => Some(r),
                    None => {
                        let g = tandem_pi::PiGains::new(a.report.kp, a.report.ki)?;
                        Some(worst_case(&g, b, opts.settling_band, 32)?)
                    }
                };
            }
            Ok(a)
        });
        match res {
            Ok(a) => analyses.push(a),
            Err(e @ TuningError::Cancelled { .. }) => return Err(e),
            Err(e) if methods.len() > 1 => skipped.push(Skipped {
                method: m.name(),
                reason: e.to_string(),
            }),
            Err(e) => {
                return Err(TuningError::Method {
                    method: m.name().name(),
                    source: Box::new(e),
                })
            }
        }
    }
    if analyses.is_empty() {
        return Err(TuningError::NoMethodApplies {
            reasons: no_method_reasons(&skipped),
        });
    }
    Ok(MethodsAnalysis { analyses, skipped })
}

fn cancelled() -> TuningError {
    TuningError::Cancelled {
        what: "the analysis",
    }
}

/// The reasons of a failed list, said once when every method failed for the same one.
fn no_method_reasons(skipped: &[Skipped]) -> String {
    match skipped.first() {
        Some(first) if skipped.iter().all(|s| s.reason == first.reason) => {
            format!("{} (every method)", first.reason)
        }
        _ => skipped
            .iter()
            .map(|s| format!("{}: {}", s.method, s.reason))
            .collect::<Vec<_>>()
            .join("; "),
    }
}

/// The design that settles fastest among those with overshoot at most `tol_pct` percent.
#[must_use]
pub fn fastest_without_overshoot(analyses: &[Analysis], tol_pct: f64) -> Option<&Analysis> {
    let key = |x: &Analysis| {
        x.report
            .step
            .and_then(|s| s.settling_time_s)
            .unwrap_or(f64::INFINITY)
    };
    analyses
        .iter()
        .filter(|a| {
            a.report
                .step
                .is_some_and(|s| s.overshoot_pct <= tol_pct && s.settling_time_s.is_some())
        })
        .min_by(|a, b| key(a).total_cmp(&key(b)))
}

/// Write the recorded responses of several designs as CSV to `out`: columns
/// `t, r, y_<m>, u_<m>, …` for the reference step, then `yd_<m>, ud_<m>, …` for the unit load
/// disturbance. Unstable designs have no columns. `period` \[s\] keeps one row per period (the
/// nearest recorded samples); `None` keeps all. Rows stream to `out`.
pub fn responses_csv<W: Write>(
    analyses: &[Analysis],
    period: Option<f64>,
    out: W,
) -> Result<(), TuningError> {
    let stable: Vec<&Analysis> = analyses.iter().filter(|a| !a.servo.t.is_empty()).collect();
    let Some(first) = stable.first() else {
        return Err(TuningError::NothingToWrite);
    };
    let csv_err = |e: csv::Error| TuningError::Io(e.to_string());
    let mut w = csv::Writer::from_writer(out);
    let mut header = vec!["t".to_string(), "r".to_string()];
    for a in &stable {
        header.push(format!("y_{}", a.report.method));
        header.push(format!("u_{}", a.report.method));
    }
    for a in &stable {
        header.push(format!("yd_{}", a.report.method));
        header.push(format!("ud_{}", a.report.method));
    }
    w.write_record(&header).map_err(csv_err)?;
    let n = stable
        .iter()
        .map(|a| a.servo.t.len().min(a.regulator.t.len()))
        .min()
        .unwrap_or(0);
    let dt = if n > 1 {
        first.servo.t[1] - first.servo.t[0]
    } else {
        1.0
    };
    let stride = match period {
        Some(p) if p.is_finite() && p > 0.0 => ((p / dt).round() as usize).max(1),
        Some(p) => {
            return Err(TuningError::BadParameter {
                name: "csv period",
                value: p,
                accepted: "a finite number of seconds > 0",
            })
        }
        None => 1,
    };
    let f = |v: f64| format!("{v:.9e}");
    for i in (0..n).step_by(stride) {
        let mut rec = vec![f(first.servo.t[i]), f(first.servo.r[i])];
        for a in &stable {
            rec.push(f(a.servo.y[i]));
            rec.push(f(a.servo.u[i]));
        }
        for a in &stable {
            rec.push(f(a.regulator.y[i]));
            rec.push(f(a.regulator.u[i]));
        }
        w.write_record(&rec).map_err(csv_err)?;
    }
    w.flush().map_err(|e| TuningError::Io(e.to_string()))
}

/// The plant as the JSON reports name it: `{name, k, h, T}` (k in (rad/s)/V, h and T in s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantInfo {
    /// Display name: a built-in plant's name, `custom`, or where it came from.
    pub name: String,
    /// Static gain k \[(rad/s)/V\].
    pub k: f64,
    /// Dead time h \[s\].
    pub h: f64,
    /// Time constant T \[s\].
    #[serde(rename = "T")]
    pub t: f64,
}

impl PlantInfo {
    /// The named plant.
    #[must_use]
    pub fn new(name: &str, plant: &Fopdt) -> Self {
        Self {
            name: name.to_string(),
            k: plant.k(),
            h: plant.h(),
            t: plant.t(),
        }
    }
}

/// How the responses of a [`TuneReport`] were simulated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulationInfo {
    /// Simulated horizon \[s\].
    pub duration_s: f64,
    /// Period of the recorded responses \[s\].
    pub dt_s: f64,
    /// Settling band, a fraction of the step.
    pub settling_band: f64,
    /// `"continuous"` or `"digital"` (sampled PI, zero-order hold).
    pub controller: Controller,
    /// Control period of the digital PI \[s\].
    pub control_period_s: Option<f64>,
}

/// Two independent routes to the PI-sigma optimum σ*.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SigmaChecks {
    /// σ* from the triple-root formula \[1/s\].
    pub sigma_star_formula: Option<f64>,
    /// σ* as the largest decay level with a non-empty D-partition region \[1/s\] (computed
    /// only when a design is PI-sigma).
    pub sigma_star_d_partition: Option<f64>,
}

/// What `tandem tune --json` prints and `POST /api/tune` returns; field names are a JSON
/// contract.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneReport {
    /// `"tandem.tune/1"`.
    #[serde(default)]
    pub schema: Schema<TuneSchema>,
    /// The plant.
    pub plant: PlantInfo,
    /// One report per applicable method, in the order given.
    pub designs: Vec<DesignReport>,
    /// Methods that could not be applied, with their reason.
    pub skipped: Vec<Skipped>,
    /// How the responses were simulated.
    pub simulation: SimulationInfo,
    /// σ* by two routes.
    pub checks: SigmaChecks,
}

/// Relative tolerance of the D-partition route to σ* in [`TuneReport::new`].
pub const D_PARTITION_REL_TOL: f64 = 1e-7;

impl TuneReport {
    /// The report of analysed designs `m` of the plant of `ctx` (named `name`), simulated with
    /// `opts`. The D-partition check of σ* is computed when a design is PI-sigma.
    pub fn new(
        name: &str,
        ctx: &PlantContext,
        m: &MethodsAnalysis,
        opts: &AnalysisOptions,
    ) -> Result<Self, TuningError> {
        let plant = &ctx.plant;
        let d_partition = if m.analyses.iter().any(|x| x.report.sigma.is_some()) {
            largest_feasible_sigma(plant, D_PARTITION_REL_TOL)?
        } else {
            None
        };
        let (duration_s, dt_s) = opts.effective(plant);
        Ok(Self {
            schema: Schema::default(),
            plant: PlantInfo::new(name, plant),
            designs: m.analyses.iter().map(|x| x.report.clone()).collect(),
            skipped: m.skipped.clone(),
            simulation: SimulationInfo {
                duration_s,
                dt_s,
                settling_band: opts.settling_band,
                controller: Controller::for_period(opts.control_period),
                control_period_s: opts.control_period,
            },
            checks: SigmaChecks {
                sigma_star_formula: ctx.sigma_star,
                sigma_star_d_partition: d_partition,
            },
        })
    }
}

/// The metrics of one design in a [`StepReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRow {
    /// Method name.
    pub method: MethodName,
    /// Proportional gain \[V/(rad/s)\].
    pub kp: f64,
    /// Integral gain \[V/rad\].
    pub ki: f64,
    /// Unit reference step metrics; `None` for an unstable loop.
    pub step: Option<StepMetrics>,
    /// Unit load-disturbance metrics; `None` for an unstable loop.
    pub disturbance: Option<DisturbanceMetrics>,
    /// How the metrics were computed.
    pub numerics: Option<Numerics>,
    /// Worst case over a plant uncertainty box, when one was given.
    pub robust: Option<RobustReport>,
}

/// What `tandem step --json` prints (and the metrics part of `POST /api/step`); field names
/// are a JSON contract.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepReport {
    /// `"tandem.step/1"`.
    #[serde(default)]
    pub schema: Schema<StepSchema>,
    /// The plant.
    pub plant: PlantInfo,
    /// One row per applicable method.
    pub responses: Vec<StepRow>,
    /// Methods that could not be applied, with their reason.
    pub skipped: Vec<Skipped>,
}

impl StepReport {
    /// The metrics of analysed designs `m` of `plant` (named `name`).
    #[must_use]
    pub fn new(name: &str, plant: &Fopdt, m: &MethodsAnalysis) -> Self {
        Self {
            schema: Schema::default(),
            plant: PlantInfo::new(name, plant),
            responses: m
                .analyses
                .iter()
                .map(|x| StepRow {
                    method: x.report.method,
                    kp: x.report.kp,
                    ki: x.report.ki,
                    step: x.report.step,
                    disturbance: x.report.disturbance,
                    numerics: x.report.numerics,
                    robust: x.report.robust.clone(),
                })
                .collect(),
            skipped: m.skipped.clone(),
        }
    }
}

/// What `tandem roots --json` prints: the rightmost closed-loop roots of given gains and what
/// they say about stability; field names are a JSON contract.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RootsReport {
    /// `"tandem.roots/1"`.
    #[serde(default)]
    pub schema: Schema<RootsSchema>,
    /// The plant.
    pub plant: PlantInfo,
    /// Proportional gain \[V/(rad/s)\].
    pub kp: f64,
    /// Integral gain \[V/rad\].
    pub ki: f64,
    /// Asymptotically stable (`stability` is `stable` or `stable_beyond`).
    pub stable: bool,
    /// The classification of [`crate::closed_loop::classify`].
    pub stability: crate::closed_loop::Stability,
    /// The roots right of `spectrum.re_min`, verified complete or not.
    pub spectrum: tandem_spectrum::Spectrum,
}

impl RootsReport {
    /// The roots of `1 + C(s) G(s) = 0` for `gains` around `plant` (named `name`) right of
    /// `re_min` \[1/s\] (`None`: `-2/h`, see [`crate::closed_loop::closed_loop_spectrum`]).
    pub fn new(
        name: &str,
        plant: &Fopdt,
        gains: &tandem_pi::PiGains,
        re_min: Option<f64>,
    ) -> Result<Self, TuningError> {
        if let Some(r) = re_min.filter(|r| !r.is_finite()) {
            return Err(TuningError::BadParameter {
                name: "re_min",
                value: r,
                accepted: "a finite real part [1/s]",
            });
        }
        let spectrum = crate::closed_loop::closed_loop_spectrum(plant, gains, re_min)?;
        let stability = crate::closed_loop::classify(plant, gains, &spectrum);
        Ok(Self {
            schema: Schema::default(),
            plant: PlantInfo::new(name, plant),
            kp: gains.kp(),
            ki: gains.ki(),
            stable: stability.is_stable(),
            stability,
            spectrum,
        })
    }
}

/// Fewest and most points on each boundary arc of a [`RegionReport`] (the most bounds the
/// memory: each level then holds at most 1.6 MB of polygon).
pub const REGION_POINTS: std::ops::RangeInclusive<usize> = 8..=100_000;

/// One decay level of a [`RegionReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionLevel {
    /// Decay level σ \[1/s\].
    pub sigma: f64,
    /// The σ-stable region, `None` where no PI achieves σ.
    pub region: Option<StabilityRegion>,
}

/// A design marked in a [`RegionReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionDesign {
    /// Method name.
    pub method: MethodName,
    /// Proportional gain \[V/(rad/s)\].
    pub kp: f64,
    /// Integral gain \[V/rad\].
    pub ki: f64,
    /// The levels σ \[1/s\] whose (non-empty) region contains the design.
    pub inside_levels: Vec<f64>,
}

/// What `tandem region --json` prints and `POST /api/region` returns; field names are a JSON
/// contract.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionReport {
    /// `"tandem.region/1"`.
    #[serde(default)]
    pub schema: Schema<RegionSchema>,
    /// The plant.
    pub plant: PlantInfo,
    /// The PI-sigma optimum σ* \[1/s\], when it exists.
    pub sigma_star: Option<f64>,
    /// The regions, one per level asked.
    pub levels: Vec<RegionLevel>,
    /// The designs marked.
    pub designs: Vec<RegionDesign>,
}

/// The default decay levels of a region plot: 0, 25, 50, 75 and 95 % of σ* \[1/s\] (only 0
/// when there is no PI-sigma design).
#[must_use]
pub fn default_region_levels(plant: &Fopdt) -> Vec<f64> {
    match pi_sigma(plant) {
        Ok(d) => [0.0, 0.25, 0.5, 0.75, 0.95]
            .iter()
            .map(|f| f * d.sigma_star)
            .collect(),
        Err(_) => vec![0.0],
    }
}

impl RegionReport {
    /// The regions of `plant` (named `name`) for decay `levels` \[1/s\] with `points` on each
    /// boundary arc (in [`REGION_POINTS`]), and the designs of `methods` marked. A method that
    /// fails is skipped, unless `strict` (then its error is returned).
    pub fn new(
        name: &str,
        plant: &Fopdt,
        levels: &[f64],
        points: usize,
        methods: &[Method],
        strict: bool,
    ) -> Result<Self, TuningError> {
        Self::new_until(
            name,
            plant,
            levels,
            points,
            methods,
            strict,
            &AtomicBool::new(false),
        )
    }

    /// [`RegionReport::new`] that stops with [`TuningError::Cancelled`] soon after `stop` is
    /// set: between levels, between designs and inside a `fastest` search (a cancellation is
    /// returned even when not `strict`).
    pub fn new_until(
        name: &str,
        plant: &Fopdt,
        levels: &[f64],
        points: usize,
        methods: &[Method],
        strict: bool,
        stop: &AtomicBool,
    ) -> Result<Self, TuningError> {
        let check = || {
            if stop.load(Ordering::Relaxed) {
                Err(cancelled())
            } else {
                Ok(())
            }
        };
        if !REGION_POINTS.contains(&points) {
            return Err(TuningError::BadParameter {
                name: "points",
                value: points as f64,
                accepted: "8 to 100000 points per arc (memory bound)",
            });
        }
        let opts = RegionOptions {
            arc_points: points,
            ..RegionOptions::default()
        };
        let levels = levels
            .iter()
            .map(|&sigma| {
                check()?;
                Ok(RegionLevel {
                    sigma,
                    region: stability_region_with(plant, sigma, &opts)?,
                })
            })
            .collect::<Result<Vec<_>, TuningError>>()?;
        let mut designs = Vec::new();
        for m in methods {
            check()?;
            match tune_until(plant, m, stop) {
                Ok(d) => {
                    let (kp, ki) = (d.gains.kp(), d.gains.ki());
                    designs.push(RegionDesign {
                        method: d.method,
                        kp,
                        ki,
                        inside_levels: levels
                            .iter()
                            .filter_map(|l| l.region.as_ref())
                            .filter(|r| r.contains(kp, ki))
                            .map(|r| r.sigma)
                            .collect(),
                    });
                }
                Err(e @ TuningError::Cancelled { .. }) => return Err(e),
                Err(e) if strict => {
                    return Err(TuningError::Method {
                        method: m.name().name(),
                        source: Box::new(e),
                    })
                }
                Err(_) => {}
            }
        }
        Ok(Self {
            schema: Schema::default(),
            plant: PlantInfo::new(name, plant),
            sigma_star: pi_sigma(plant).ok().map(|d| d.sigma_star),
            levels,
            designs,
        })
    }

    /// The non-empty regions, in level order.
    pub fn regions(&self) -> impl Iterator<Item = &StabilityRegion> {
        self.levels.iter().filter_map(|l| l.region.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_plant::Fopdt;

    #[test]
    fn a_cancellation_is_returned_not_skipped() {
        let p = Fopdt::seed_right();
        let ctx = PlantContext::new(&p);
        let stop = AtomicBool::new(true);
        let methods = [Method::Sigma, Method::Fastest(Default::default())];
        let r = analyse_methods_until(&ctx, &methods, &AnalysisOptions::default(), None, &stop);
        assert!(matches!(r, Err(TuningError::Cancelled { .. })), "{r:?}");
        let r = RegionReport::new_until("p", &p, &[0.0], 64, &methods, false, &stop);
        assert!(matches!(r, Err(TuningError::Cancelled { .. })), "{r:?}");
        // Unset: the list is analysed as before.
        let m = analyse_methods_until(
            &ctx,
            &methods[..1],
            &AnalysisOptions::default(),
            None,
            &AtomicBool::new(false),
        )
        .unwrap();
        assert_eq!(m.analyses.len(), 1);
    }

    #[test]
    fn one_reason_said_once() {
        let s = |m| Skipped {
            method: m,
            reason: "same".into(),
        };
        assert_eq!(
            no_method_reasons(&[s(MethodName::Sigma), s(MethodName::Lambda)]),
            "same (every method)"
        );
    }

    #[test]
    fn csv_has_the_contract_columns_and_rows_per_period() {
        let p = Fopdt::seed_right();
        let ctx = PlantContext::new(&p);
        let opts = AnalysisOptions {
            duration: Some(1.0),
            dt: Some(1e-3),
            ..AnalysisOptions::default()
        };
        let m = analyse_methods(&ctx, &[Method::Sigma, Method::Haalman], &opts, None).unwrap();
        let mut buf = Vec::new();
        responses_csv(&m.analyses, Some(1e-2), &mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            "t,r,y_sigma,u_sigma,y_haalman,u_haalman,yd_sigma,ud_sigma,yd_haalman,ud_haalman"
        );
        // 1 s at 1 ms is 1001 samples; one row every 10: 101 rows.
        assert_eq!(lines.count(), 101);
        let best = fastest_without_overshoot(&m.analyses, 0.5).unwrap();
        assert_eq!(best.report.method, "sigma");
    }
}
