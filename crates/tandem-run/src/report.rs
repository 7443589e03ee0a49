//! The run itself and its typed result, `summary.json`: one report for every law.

use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tandem_robot::engine::{Sample, SampleSink};
use tandem_robot::{InnerLoop, RobotError, Summary};
use tandem_scenario::{ValidScenario, WheelDesign};

use crate::RunError;

tandem_json::schema!(
    /// The schema tag of a [`RunReport`] (`summary.json`).
    pub RunSchema = "tandem.run/1"
);

/// Everything `summary.json` holds: the engine's [`Summary`] (flattened: `law`, `robots`,
/// the law's `errors`, `min_distance_m`, `collision`, `safety`, `stall`, `checks`,
/// `verdict`, ...), what was run and how long it took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// `"tandem.run/1"`.
    #[serde(default)]
    pub schema: tandem_json::Schema<RunSchema>,
    /// What the engine measured, and the verdict.
    #[serde(flatten)]
    pub summary: Summary,
    /// Where the scenario came from (a path, "built-in default", and any overrides).
    pub scenario: String,
    /// Actuator model of the run.
    pub inner_loop: InnerLoop,
    /// Simulated time \[s\].
    pub duration_s: f64,
    /// Integration step \[s\].
    pub step_s: f64,
    /// Control period \[s\].
    pub control_period_s: f64,
    /// Period of the recorded rows \[s\].
    pub sample_period_s: f64,
    /// Rows recorded.
    pub rows: usize,
    /// Diagonal of the formation gain K \[1/s\] (pair: `(x_C, y_C, D, Φ_C)`).
    pub formation_gains: Vec<f64>,
    /// Each actuator's PI design.
    pub wheel_designs: Vec<WheelDesign>,
    /// Wall time of the simulation, without the time spent in the sinks \[s\] (varies from
    /// run to run).
    pub compute_time_s: f64,
    /// Wall time spent in the sinks: formatting and writing the rows \[s\].
    pub sink_time_s: f64,
}

impl RunReport {
    /// `"pass"` or `"fail"`.
    #[must_use]
    pub fn verdict(&self) -> &'static str {
        self.summary.verdict.name()
    }

    /// The robots' names, in scenario order.
    #[must_use]
    pub fn robot_names(&self) -> Vec<&str> {
        self.summary
            .robots
            .iter()
            .map(|r| r.name.as_str())
            .collect()
    }
}

/// A sink that measures the time spent in another.
struct Timed<'a, S: ?Sized> {
    inner: &'a mut S,
    spent: Duration,
}

impl<S: SampleSink + ?Sized> SampleSink for Timed<'_, S> {
    fn record(&mut self, sample: &Sample<'_>) -> Result<(), RobotError> {
        let t0 = Instant::now();
        let r = self.inner.record(sample);
        self.spent += t0.elapsed();
        r
    }
}

/// Simulate a validated scenario (any law, any robot kinds), streaming every recorded row to
/// `sink`; `progress(t)` is called about a hundred times. Memory does not grow with the
/// run's length.
///
/// ```
/// use tandem_scenario::Scenario;
/// use tandem_robot::engine::Discard;
///
/// let scn = Scenario::parse_with_overrides(
///     tandem_scenario::DEFAULT_TOML,
///     &["simulation.duration=20".into(), "evaluation.settling_time=5".into()],
/// )?;
/// let report = tandem_run::run(&scn.validate()?, "doc example", &mut Discard, |_| {})?;
/// assert!(!report.summary.collision);
/// assert_eq!(report.rows, 2001); // 20 s at the default 0.01 s sample period
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run(
    valid: &ValidScenario,
    source: &str,
    sink: &mut (impl SampleSink + ?Sized),
    progress: impl FnMut(f64),
) -> Result<RunReport, RunError> {
    run_until(valid, source, sink, progress, &AtomicBool::new(false))
}

/// [`run`] that stops with [`tandem_robot::RobotError::Cancelled`] soon after `stop` is set
/// ([`tandem_robot::simulate_until`]).
pub fn run_until(
    valid: &ValidScenario,
    source: &str,
    sink: &mut (impl SampleSink + ?Sized),
    progress: impl FnMut(f64),
    stop: &AtomicBool,
) -> Result<RunReport, RunError> {
    let f = valid.formation();
    let cfg = f.config();
    let mut timed = Timed {
        inner: sink,
        spent: Duration::ZERO,
    };
    let start = Instant::now();
    let summary = tandem_robot::simulate_until(f, &mut timed, progress, stop)?;
    let total = start.elapsed();
    let sink_time_s = timed.spent.as_secs_f64();
    let compute_time_s = total.saturating_sub(timed.spent).as_secs_f64();
    Ok(RunReport {
        schema: tandem_json::Schema::default(),
        summary,
        scenario: source.to_string(),
        inner_loop: cfg.inner_loop,
        duration_s: cfg.duration,
        step_s: cfg.step,
        control_period_s: cfg.control_period,
        sample_period_s: cfg.sample_period,
        rows: f.rows(),
        formation_gains: cfg.law.gains(),
        wheel_designs: valid.designs().to_vec(),
        compute_time_s,
        sink_time_s,
    })
}

/// The inner loop in words, for reports.
#[must_use]
pub fn inner_loop_words(l: InnerLoop) -> &'static str {
    match l {
        InnerLoop::Pi => "pi (digital PI on FOPDT wheels)",
        InnerLoop::Ideal => "ideal (wheel speeds = references)",
    }
}
