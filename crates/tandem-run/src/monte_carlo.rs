//! Monte Carlo of a formation over actuator-plant uncertainty: every run draws each
//! actuator's *actual* plant (both wheels of a differential robot; the traction and the
//! steering servo of a car-like one) uniformly from a box around its design plant
//! (`k (1 ± δk)`, `h (1 ± δh)`, `T (1 ± δT)`), keeps the PIs designed on the nominal plants,
//! and runs the whole formation; the result is the distribution of the errors, the closest
//! approach and the pass rate.
//!
//! Runs go in parallel (rayon); run `i` draws from its own generator seeded by
//! `(seed, i)`, so the result for a seed is the same whatever the number of threads.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tandem_plant::noise::SplitMix64;
use tandem_plant::uncertainty::RelativeWidths;
use tandem_plant::Uncertainty;
use tandem_report::{line_plot_svg, LinePlot, ReportError, Series};
use tandem_robot::engine::Discard;
use tandem_robot::{FormationConfig, Summary, WheelSetup};
use tandem_scenario::{Scenario, ValidScenario};

use crate::RunError;

/// Most runs of one Monte Carlo study.
pub const MAX_RUNS: usize = 100_000;

/// Robot-steps (runs × robots × integration steps) a study may take unless the user insists
/// (`--force`): about 75 s for the default pair on 2 cores (1000 runs, 4e8 robot-steps, take
/// 15 s; see the README's speed section).
pub const BUDGET_ROBOT_STEPS: f64 = 2e9;

/// A number of runs in `1..=`[`MAX_RUNS`].
pub fn check_runs(runs: usize) -> Result<(), RunError> {
    if runs == 0 || runs > MAX_RUNS {
        return Err(RunError::MonteCarlo(format!(
            "{runs} runs is out of range: accepted 1..={MAX_RUNS}"
        )));
    }
    Ok(())
}

/// The cost of a study of `runs` runs of `valid`, in robot-steps (compare with
/// [`BUDGET_ROBOT_STEPS`]).
#[must_use]
pub fn study_cost(valid: &tandem_scenario::ValidScenario, runs: usize) -> f64 {
    runs as f64 * valid.config().robots.len() as f64 * valid.steps() as f64
}

/// One run of the study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct McRun {
    /// Run index.
    pub run: usize,
    /// Max position error after settling \[m\]: of `x_C, y_C` for a pair, of every robot's
    /// `|P_i − P_i,d|` for a shape.
    pub max_position_error_m: f64,
    /// Max |e_D| after settling \[m\] (pair; the largest `D_i` error for the coordinates
    /// law; `null` for the slot law, which has no distances).
    pub max_distance_error_m: Option<f64>,
    /// Max |e_Φ| after settling \[rad\] (`null` for the slot law).
    pub max_bearing_error_rad: Option<f64>,
    /// Max `|P_i − P_i,d|` of every robot after settling \[m\].
    pub max_tracking_error_m: f64,
    /// Minimum distance between body centres \[m\].
    pub min_distance_m: f64,
    /// Bodies overlapped.
    pub collision: bool,
    /// The verdict passed.
    pub passed: bool,
}

/// p50, p95 and the maximum of one metric (nearest-rank percentiles).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

impl Percentiles {
    fn of(mut v: Vec<f64>) -> Self {
        v.sort_by(f64::total_cmp);
        let at = |p: f64| {
            let rank = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len());
            v[rank - 1]
        };
        Self {
            p50: at(0.5),
            p95: at(0.95),
            max: v.last().copied().unwrap_or(f64::NAN),
        }
    }
}

tandem_json::schema!(
    /// The schema tag of a [`MonteCarloReport`] (`monte_carlo.json`).
    pub MonteCarloSchema = "tandem.monte_carlo/1"
);

/// `monte_carlo.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MonteCarloReport {
    /// `"tandem.monte_carlo/1"`.
    #[serde(default)]
    pub schema: tandem_json::Schema<MonteCarloSchema>,
    /// Runs made.
    pub runs: usize,
    /// The study's seed.
    pub seed: u64,
    /// The relative half-widths of the box around the first actuator's design plant, or the
    /// relative standard deviations of a Gaussian spread.
    pub uncertainty: RelativeWidths,
    /// How the plants were drawn (`kind`: `uniform_box` or `gaussian`, with its parameters;
    /// see [`tandem_plant::uncertainty`]).
    pub distribution: Uncertainty,
    /// Gaussian draws rejected for leaving the physical plants (0 for a box).
    pub redrawn: usize,
    /// Fraction of runs whose verdict passed.
    pub pass_rate: f64,
    /// Fraction of runs with a collision.
    pub collision_rate: f64,
    /// Percentiles of `max_position_error_m`.
    pub max_position_error_m: Percentiles,
    /// Percentiles of `max_distance_error_m` (`null` for the slot law).
    pub max_distance_error_m: Option<Percentiles>,
    /// Percentiles of `max_bearing_error_rad` (`null` for the slot law).
    pub max_bearing_error_rad: Option<Percentiles>,
    /// Percentiles of `max_tracking_error_m`.
    pub max_tracking_error_m: Percentiles,
    /// Percentiles of `min_distance_m` (p50, p95 of the distances, and the largest; the
    /// smallest is [`MonteCarloReport::closest_m`]).
    pub min_distance_m: Percentiles,
    /// The smallest `min_distance_m` of all runs \[m\].
    pub closest_m: f64,
    /// Wall time \[s\].
    pub compute_time_s: f64,
    /// Every run, in index order.
    pub per_run: Vec<McRun>,
}

/// The generator of run `i` of the study `seed` (SplitMix64 of a mix of both).
fn run_rng(seed: u64, i: usize) -> SplitMix64 {
    SplitMix64::new(
        seed ^ (i as u64)
            .wrapping_add(1)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15),
    )
}

/// Every actuator of a formation, in robot order: a differential robot's right then left
/// wheel, a steered robot's drive then steering servo.
fn actuators(cfg: &mut FormationConfig) -> impl Iterator<Item = &mut WheelSetup> {
    cfg.robots.iter_mut().flat_map(|r| r.actuators_mut())
}

/// The metrics of one run from its summary.
fn metrics(run: usize, s: &Summary) -> McRun {
    let (pos, dist, bear) = match (s.pair(), s.shape()) {
        (Some(p), _) => (
            p.errors
                .xc
                .max_abs_after_settling
                .max(p.errors.yc.max_abs_after_settling),
            Some(p.errors.distance.max_abs_after_settling),
            Some(p.errors.bearing.max_abs_after_settling),
        ),
        (None, Some(sh)) => {
            let worst = |parity: usize| {
                let c = &sh.coordinate_max_after_settling;
                (c.len() > 2).then(|| {
                    c.iter()
                        .enumerate()
                        .filter(|(j, _)| *j >= 2 && j % 2 == parity)
                        .map(|(_, v)| *v)
                        .fold(0.0, f64::max)
                })
            };
            (s.worst_tracking_m(), worst(0), worst(1))
        }
        (None, None) => (s.worst_tracking_m(), None, None),
    };
    McRun {
        run,
        max_position_error_m: pos,
        max_distance_error_m: dist,
        max_bearing_error_rad: bear,
        max_tracking_error_m: s.worst_tracking_m(),
        min_distance_m: s.min_distance_m,
        collision: s.collision,
        passed: s.passed,
    }
}

/// Run `runs` perturbed copies of `scenario` (which must validate as it is). `progress(done)`
/// is called after each run, from any thread.
pub fn monte_carlo(
    scenario: &Scenario,
    runs: usize,
    seed: u64,
    spread: impl Into<Uncertainty>,
    progress: impl Fn(usize) + Sync,
) -> Result<MonteCarloReport, RunError> {
    monte_carlo_until(
        scenario,
        runs,
        seed,
        spread,
        progress,
        &AtomicBool::new(false),
    )
}

/// [`monte_carlo`] that stops with [`tandem_robot::RobotError::Cancelled`] soon after `stop`
/// is set: no run starts after it, and the runs under way stop within milliseconds (Ctrl-C
/// in Python, a server's time budget).
pub fn monte_carlo_until(
    scenario: &Scenario,
    runs: usize,
    seed: u64,
    spread: impl Into<Uncertainty>,
    progress: impl Fn(usize) + Sync,
    stop: &AtomicBool,
) -> Result<MonteCarloReport, RunError> {
    let spread: Uncertainty = spread.into();
    check_runs(runs)?;
    // Validated (and so tuned) once: every run keeps the nominal design and only swaps the
    // plants it simulates.
    let nominal = scenario.validate()?;
    let start = Instant::now();
    let shard = shard_of(&nominal, 0..runs, seed, &spread, progress, stop)?;
    assemble(
        &nominal,
        runs,
        seed,
        spread,
        vec![shard],
        start.elapsed().as_secs_f64(),
    )
}

/// The runs `range` of a study of `runs` runs: what [`monte_carlo`] computes for those
/// indices, the same whichever shard they fall in (run `i` draws from `(seed, i)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct McShard {
    /// One entry per run of the range, in index order.
    pub per_run: Vec<McRun>,
    /// Draws rejected and redrawn in the range (unstable or invalid plants).
    pub redrawn: usize,
}

/// Run the indices `range` (within `0..runs`) of a study, for studies split over processes
/// or machines; [`assemble`] joins the shards into the report [`monte_carlo`] gives.
pub fn monte_carlo_shard(
    scenario: &Scenario,
    range: std::ops::Range<usize>,
    runs: usize,
    seed: u64,
    spread: &Uncertainty,
    progress: impl Fn(usize) + Sync,
) -> Result<McShard, RunError> {
    monte_carlo_shard_until(
        scenario,
        range,
        runs,
        seed,
        spread,
        progress,
        &AtomicBool::new(false),
    )
}

/// [`monte_carlo_shard`] that stops soon after `stop` is set (as [`monte_carlo_until`]).
pub fn monte_carlo_shard_until(
    scenario: &Scenario,
    range: std::ops::Range<usize>,
    runs: usize,
    seed: u64,
    spread: &Uncertainty,
    progress: impl Fn(usize) + Sync,
    stop: &AtomicBool,
) -> Result<McShard, RunError> {
    check_runs(runs)?;
    if range.start > range.end || range.end > runs {
        return Err(RunError::MonteCarlo(format!(
            "shard {}..{} is not within the study's 0..{runs} runs",
            range.start, range.end
        )));
    }
    shard_of(&scenario.validate()?, range, seed, spread, progress, stop)
}

/// The runs `range` of the validated nominal scenario.
fn shard_of(
    nominal: &ValidScenario,
    range: std::ops::Range<usize>,
    seed: u64,
    spread: &Uncertainty,
    progress: impl Fn(usize) + Sync,
    stop: &AtomicBool,
) -> Result<McShard, RunError> {
    let redrawn = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let per_run = range
        .into_par_iter()
        .map(|i| {
            if stop.load(Ordering::Relaxed) {
                return Err(tandem_robot::RobotError::Cancelled { time: 0.0 }.into());
            }
            let mut rng = run_rng(seed, i);
            let mut perturb = |w: &mut WheelSetup| -> Result<(), RunError> {
                let (q, rejected) = spread
                    .draw(&w.design, &mut rng)
                    .map_err(|e| RunError::MonteCarlo(format!("a drawn plant: {e}")))?;
                w.actual = q;
                redrawn.fetch_add(rejected, Ordering::Relaxed);
                Ok(())
            };
            let mut failed = None;
            let valid = nominal.formation().with_actual_plants(|cfg| {
                for w in actuators(cfg) {
                    if let Err(e) = perturb(w) {
                        failed.get_or_insert(e);
                    }
                }
            })?;
            if let Some(e) = failed {
                return Err(e);
            }
            let s = tandem_robot::simulate_until(&valid, &mut Discard, |_| {}, stop)?;
            let run = metrics(i, &s);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            Ok(run)
        })
        .collect::<Result<Vec<McRun>, RunError>>()?;
    Ok(McShard {
        per_run,
        redrawn: redrawn.into_inner(),
    })
}

/// The report of a study of `runs` runs of `nominal` (the scenario validated as it is) from
/// shards that together hold every index `0..runs` once (in any order); `compute_time_s` is
/// what the caller measured.
pub fn assemble(
    nominal: &ValidScenario,
    runs: usize,
    seed: u64,
    spread: Uncertainty,
    shards: Vec<McShard>,
    compute_time_s: f64,
) -> Result<MonteCarloReport, RunError> {
    check_runs(runs)?;
    let reference = nominal
        .config()
        .robots
        .first()
        .map(|r| r.actuators()[0].design);
    let redrawn = shards.iter().map(|s| s.redrawn).sum();
    let mut per_run: Vec<McRun> = shards.into_iter().flat_map(|s| s.per_run).collect();
    per_run.sort_by_key(|r| r.run);
    if per_run.len() != runs || per_run.iter().enumerate().any(|(i, r)| r.run != i) {
        return Err(RunError::MonteCarlo(format!(
            "the shards hold {} runs, not each of the study's 0..{runs} once",
            per_run.len()
        )));
    }
    let frac =
        |f: &dyn Fn(&McRun) -> bool| per_run.iter().filter(|r| f(r)).count() as f64 / runs as f64;
    let col = |f: fn(&McRun) -> f64| Percentiles::of(per_run.iter().map(f).collect());
    let opt = |f: fn(&McRun) -> Option<f64>| {
        per_run
            .iter()
            .map(f)
            .collect::<Option<Vec<f64>>>()
            .map(Percentiles::of)
    };
    let min_distance = col(|r| r.min_distance_m);
    Ok(MonteCarloReport {
        schema: tandem_json::Schema::default(),
        runs,
        seed,
        uncertainty: match reference {
            Some(p) => spread.widths(&p),
            None => spread.widths(&tandem_plant::Fopdt::seed_right()),
        },
        distribution: spread,
        redrawn,
        pass_rate: frac(&|r| r.passed),
        collision_rate: frac(&|r| r.collision),
        max_position_error_m: col(|r| r.max_position_error_m),
        max_distance_error_m: opt(|r| r.max_distance_error_m),
        max_bearing_error_rad: opt(|r| r.max_bearing_error_rad),
        max_tracking_error_m: col(|r| r.max_tracking_error_m),
        min_distance_m: min_distance,
        closest_m: per_run
            .iter()
            .map(|r| r.min_distance_m)
            .fold(f64::INFINITY, f64::min),
        compute_time_s,
        per_run,
    })
}

/// The study as a report section: the box, the pass rate, the percentiles, the histogram.
pub fn html_section(html: &mut tandem_report::HtmlReport, r: &MonteCarloReport, histogram: &str) {
    html.heading(2, "Monte Carlo over the wheel plants");
    html.paragraph(&format!(
        "{} runs (seed {}), each actuator's simulated plant {} around its design plant, the PIs \
         designed on the design plants. Pass rate {:.1} %, collisions in {:.1} % of the runs, \
         closest approach {:.4} m. {:.2} s of compute.",
        r.runs,
        r.seed,
        r.distribution.describe(),
        100.0 * r.pass_rate,
        100.0 * r.collision_rate,
        r.closest_m,
        r.compute_time_s
    ));
    let row = |name: &str, p: &Percentiles| {
        vec![
            name.to_string(),
            format!("{:.3e}", p.p50),
            format!("{:.3e}", p.p95),
            format!("{:.3e}", p.max),
        ]
    };
    html.table(
        &["metric (after settling)", "p50", "p95", "max"],
        &metric_rows(r)
            .iter()
            .map(|(name, p)| row(name, p))
            .collect::<Vec<_>>(),
    );
    html.figure(
        histogram,
        "Distribution of the runs' max position error after settling.",
        Some("monte_carlo.svg"),
    );
}

/// The study's metrics with their percentiles, in report order (the distance and bearing
/// rows only where the law has them).
#[must_use]
pub fn metric_rows(r: &MonteCarloReport) -> Vec<(&'static str, Percentiles)> {
    let mut v = vec![("max position error [m]", r.max_position_error_m)];
    if let Some(p) = r.max_distance_error_m {
        v.push(("max distance error [m]", p));
    }
    if let Some(p) = r.max_bearing_error_rad {
        v.push(("max bearing error [rad]", p));
    }
    v.push((
        "max tracking error, every robot [m]",
        r.max_tracking_error_m,
    ));
    v.push(("min body distance [m]", r.min_distance_m));
    v
}

/// A histogram of the runs' max position error after settling, as an SVG step plot.
pub fn histogram_svg(r: &MonteCarloReport) -> Result<String, ReportError> {
    let v: Vec<f64> = r.per_run.iter().map(|x| x.max_position_error_m).collect();
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let bins = 30usize;
    let width = if hi > lo {
        (hi - lo) / bins as f64
    } else {
        1e-9
    };
    let mut counts = vec![0usize; bins];
    for x in &v {
        let b = (((x - lo) / width) as usize).min(bins - 1);
        counts[b] += 1;
    }
    let mut pts = vec![(lo, 0.0)];
    for (b, &c) in counts.iter().enumerate() {
        let (x0, x1) = (lo + b as f64 * width, lo + (b + 1) as f64 * width);
        pts.push((x0, c as f64));
        pts.push((x1, c as f64));
    }
    pts.push((lo + bins as f64 * width, 0.0));
    let u = r.uncertainty;
    let spread = match r.distribution {
        Uncertainty::UniformBox(_) => format!(
            "k +-{:.0} %, h +-{:.0} %, T +-{:.0} %",
            100.0 * u.k,
            100.0 * u.h,
            100.0 * u.t
        ),
        Uncertainty::Gaussian(_) => format!(
            "identified covariance, 1 sd k {:.1} %, h {:.1} %, T {:.1} %",
            100.0 * u.k,
            100.0 * u.h,
            100.0 * u.t
        ),
    };
    let mut p = LinePlot::new(
        format!(
            "Max position error after settling over {} runs ({spread})",
            r.runs
        ),
        "max position error after settling [m]",
        "runs",
    );
    p.series.push(Series::new("runs per bin", pts).color(0));
    line_plot_svg(&p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_plant::{BoxSpread, Fopdt, RelativeGaussian};

    fn boxed(k: f64, h: f64, t: f64) -> Uncertainty {
        BoxSpread::relative(k, h, t).unwrap().into()
    }

    #[test]
    fn percentiles_are_nearest_rank() {
        let p = Percentiles::of((1..=100).map(f64::from).collect());
        assert_eq!((p.p50, p.p95, p.max), (50.0, 95.0, 100.0));
        let p = Percentiles::of(vec![3.0]);
        assert_eq!((p.p50, p.p95, p.max), (3.0, 3.0, 3.0));
    }

    fn short() -> Scenario {
        Scenario::parse_with_overrides(
            tandem_scenario::DEFAULT_TOML,
            &[
                "simulation.duration=20".into(),
                "evaluation.settling_time=10".into(),
            ],
        )
        .unwrap()
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let u = boxed(0.1, 0.2, 0.2);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| monte_carlo(&short(), 12, 7, u, |_| {}).unwrap());
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
            .install(|| monte_carlo(&short(), 12, 7, u, |_| {}).unwrap());
        assert_eq!(one.per_run, two.per_run);
        // Different runs draw different plants, and another seed gives other results.
        assert_ne!(
            one.per_run[0].max_position_error_m,
            one.per_run[1].max_position_error_m
        );
        let other = monte_carlo(&short(), 12, 8, u, |_| {}).unwrap();
        assert_ne!(one.per_run, other.per_run);
    }

    #[test]
    fn progress_is_reported_once_per_run_up_to_the_total() {
        // The library reports progress through the callback (the CLI draws the bar).
        let seen = std::sync::Mutex::new(Vec::new());
        let r = monte_carlo(&short(), 6, 3, boxed(0.1, 0.2, 0.2), |done| {
            seen.lock().unwrap().push(done);
        })
        .unwrap();
        let mut seen = seen.into_inner().unwrap();
        seen.sort_unstable();
        assert_eq!(seen, (1..=6).collect::<Vec<_>>());
        assert_eq!(r.runs, 6);
    }

    #[test]
    fn the_drawn_plants_stay_in_the_box() {
        let u = boxed(0.1, 0.2, 0.3);
        let p = Fopdt::seed_right();
        let mut rng = run_rng(1, 0);
        let (mut kmin, mut kmax) = (f64::INFINITY, 0.0f64);
        for _ in 0..2000 {
            let (q, _) = u.draw(&p, &mut rng).unwrap();
            assert!((q.k() / p.k() - 1.0).abs() <= 0.1);
            assert!((q.h() / p.h() - 1.0).abs() <= 0.2);
            assert!((q.t() / p.t() - 1.0).abs() <= 0.3);
            kmin = kmin.min(q.k() / p.k());
            kmax = kmax.max(q.k() / p.k());
        }
        // The draws fill the box (uniform: 2000 draws come within 1 % of both ends).
        assert!(kmin < 0.901 && kmax > 1.099, "{kmin} {kmax}");
        assert!(BoxSpread::relative(0.0, 0.0, 0.0).is_err());
        assert!(BoxSpread::relative(1.0, 0.0, 0.0).is_err());
        assert!(BoxSpread::relative(-0.1, 0.0, 0.0).is_err());
    }

    #[test]
    fn a_vanishing_box_reproduces_the_nominal_run() {
        // An independent route to run 0: the nominal scenario simulated on its own.
        let scn = short();
        let u = boxed(1e-12, 1e-12, 1e-12);
        let mc = monte_carlo(&scn, 1, 3, u, |_| {}).unwrap();
        let v = scn.validate().unwrap();
        let s = tandem_robot::simulate(v.formation(), &mut Discard, |_| {}).unwrap();
        let r = mc.per_run[0];
        let e = &s.pair().expect("the default scenario is a pair").errors;
        let want = e.xc.max_abs_after_settling.max(e.yc.max_abs_after_settling);
        // A 1e-12 relative change of the plants moves the errors by far less than 1e-6.
        assert!((r.max_position_error_m / want - 1.0).abs() < 1e-6);
        assert!((r.min_distance_m / s.min_distance_m - 1.0).abs() < 1e-9);
        assert_eq!(r.passed, s.passed);
    }

    #[test]
    fn car_like_actuators_are_perturbed_too() {
        let text = include_str!("../../../scenarios/mixed3.toml");
        let valid = Scenario::parse_with_overrides(text, &[])
            .unwrap()
            .validate()
            .unwrap();
        let mut cfg = valid.config().clone();
        let kinds: Vec<&str> = cfg.robots.iter().map(|r| r.kind().name()).collect();
        assert!(kinds.contains(&"ackermann"), "{kinds:?}");
        let n = actuators(&mut cfg).count();
        assert_eq!(n, 2 * cfg.robots.len());
        let u = boxed(0.1, 0.2, 0.2);
        let mut rng = run_rng(4, 0);
        for w in actuators(&mut cfg) {
            w.actual = u.draw(&w.design, &mut rng).unwrap().0;
        }
        for r in &cfg.robots {
            for w in r.actuators() {
                assert_ne!(w.actual, w.design);
                assert!((w.actual.t() / w.design.t() - 1.0).abs() <= 0.2);
            }
        }
        // And the whole study runs on the mixed fleet.
        let scn = Scenario::parse_with_overrides(
            text,
            &[
                "simulation.duration=30".into(),
                "evaluation.settling_time=20".into(),
            ],
        )
        .unwrap();
        let mc = monte_carlo(&scn, 3, 11, u, |_| {}).unwrap();
        assert!(mc
            .per_run
            .iter()
            .all(|r| r.max_position_error_m.is_finite()));
    }

    /// A covariance of `(k, h, T, y0)` with relative standard deviations `sd` and
    /// correlations `r` of (k,h), (k,T), (h,T), at plant `p`.
    fn covariance(p: &Fopdt, sd: [f64; 3], r: [f64; 3]) -> [[f64; 4]; 4] {
        let v = [p.k(), p.h(), p.t()];
        let corr = [[1.0, r[0], r[1]], [r[0], 1.0, r[2]], [r[1], r[2], 1.0]];
        let mut c = [[0.0; 4]; 4];
        for i in 0..3 {
            for j in 0..3 {
                c[i][j] = corr[i][j] * sd[i] * v[i] * sd[j] * v[j];
            }
        }
        c[3][3] = 1e-6;
        c
    }

    #[test]
    fn gaussian_draws_have_the_identified_covariance() {
        let p = Fopdt::seed_right();
        let (sd, r) = ([0.02, 0.05, 0.04], [-0.3, 0.5, -0.6]);
        let g: Uncertainty = RelativeGaussian::from_covariance(&p, &covariance(&p, sd, r))
            .unwrap()
            .into();
        // The design plant of a draw need not be the identified one: the spread is relative.
        let design = Fopdt::seed_left();
        let mut rng = run_rng(9, 0);
        let n = 20_000;
        let e: Vec<[f64; 3]> = (0..n)
            .map(|_| {
                let (q, _) = g.draw(&design, &mut rng).unwrap();
                [
                    q.k() / design.k() - 1.0,
                    q.h() / design.h() - 1.0,
                    q.t() / design.t() - 1.0,
                ]
            })
            .collect();
        let nf = n as f64;
        let mean = |i: usize| e.iter().map(|x| x[i]).sum::<f64>() / nf;
        let m = [mean(0), mean(1), mean(2)];
        let cov = |i: usize, j: usize| {
            e.iter().map(|x| (x[i] - m[i]) * (x[j] - m[j])).sum::<f64>() / (nf - 1.0)
        };
        // Standard errors with 20 000 draws: a mean 0.7 % of its sd, a variance 1 %, a
        // correlation 0.007; asserted at about 5 standard errors.
        for i in 0..3 {
            assert!(m[i].abs() < 0.035 * sd[i], "mean {i}: {}", m[i]);
            assert!((cov(i, i).sqrt() / sd[i] - 1.0).abs() < 0.03, "sd {i}");
        }
        for (c, (i, j)) in [(0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
            let rho = cov(i, j) / (cov(i, i) * cov(j, j)).sqrt();
            assert!(
                (rho - r[c]).abs() < 0.035,
                "corr({i},{j}) = {rho}, want {}",
                r[c]
            );
        }
    }

    #[test]
    fn wide_gaussians_are_truncated_to_physical_plants() {
        let p = Fopdt::seed_right();
        let g: Uncertainty =
            RelativeGaussian::from_covariance(&p, &covariance(&p, [0.1, 0.6, 0.1], [0.0; 3]))
                .unwrap()
                .into();
        let mut rng = run_rng(2, 0);
        let mut rejected = 0;
        for _ in 0..2000 {
            let (q, r) = g.draw(&p, &mut rng).unwrap();
            assert!(q.h() >= 0.0 && q.t() > 0.0 && q.k() > 0.0);
            rejected += r;
        }
        // P(1 + ε_h <= 0) = P(z <= -1/0.6) = 4.8 %: about 100 of 2000 draws are redrawn.
        assert!((50..200).contains(&rejected), "{rejected}");
    }

    #[test]
    fn unusable_covariances_are_refused_with_a_reason() {
        let p = Fopdt::seed_right();
        let mut c = covariance(&p, [0.02, 0.05, 0.04], [0.0; 3]);
        c[0][1] = 10.0 * (c[0][0] * c[1][1]).sqrt(); // |correlation| > 1
        c[1][0] = c[0][1];
        let e = RelativeGaussian::from_covariance(&p, &c).unwrap_err();
        assert!(e.to_string().contains("positive definite"), "{e}");
        let e = RelativeGaussian::from_covariance(&p, &covariance(&p, [0.02, 1.5, 0.04], [0.0; 3]))
            .unwrap_err();
        assert!(e.to_string().contains("of h"), "{e}");
        let no_delay = Fopdt::new(1.0, 0.0, 0.05).unwrap();
        let e = RelativeGaussian::from_covariance(
            &no_delay,
            &covariance(&p, [0.02, 0.05, 0.04], [0.0; 3]),
        )
        .unwrap_err();
        assert!(e.to_string().contains("the estimate is 0"), "{e}");
    }

    #[test]
    fn gaussian_studies_do_not_depend_on_the_thread_count() {
        let p = Fopdt::seed_right();
        let g = RelativeGaussian::from_covariance(
            &p,
            &covariance(&p, [0.05, 0.1, 0.1], [0.2, 0.0, -0.4]),
        )
        .unwrap();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| monte_carlo(&short(), 8, 7, g, |_| {}).unwrap())
        };
        let (one, two) = (run(1), run(2));
        assert_eq!(one.per_run, two.per_run);
        assert_eq!(one.redrawn, two.redrawn);
        let json = serde_json::to_value(&one).unwrap();
        assert_eq!(json["distribution"]["kind"], "gaussian");
        assert!((json["uncertainty"]["h"].as_f64().unwrap() - 0.1).abs() < 1e-12);
    }
}
