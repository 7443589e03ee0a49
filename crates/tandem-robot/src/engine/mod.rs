//! The one formation engine: a checked [`FormationConfig`] simulated at a fixed
//! integration step, for every law and every robot kind.
//!
//! Per control period: the robots' poses → the [`FormationController`] (law, optional
//! safety filter, each robot's body twist) → each robot's [`Actuators`] (references, digital
//! PIs, limits) → every integration step the FOPDT plants (exact in the delay) and the poses
//! (exact arcs). The [`Evaluator`] measures the run at every control instant and gives the
//! [`Summary`] and its verdict; recorded rows stream to a [`SampleSink`].
//!
//! **Timing.** Everything outside the plants and the kinematics runs every `control_period`,
//! an integer multiple of `step`; its outputs are held (zero-order hold) in between. The
//! plants advance exactly over each step; a pose advances along the exact arc of the body
//! rates averaged over the step (trapezoidal in the actuator outputs, second order in
//! `step`).
//!
//! The paper's two-robot system is this engine with [`Law::Pair`] and two differential
//! robots; its numbers are those of the paper's cascade (Fig. 4) and did not change when
//! the pair and the fleets became one engine (checked to 1e-12 against recorded outputs).

mod evaluation;
mod validate;

pub use evaluation::{
    Check, CheckCode, ErrorStats, Evaluator, FormationErrors, LawErrors, PairErrors, QpCounts,
    RobotStats, SafetyStats, ShapeErrors, StallStats, Summary, Verdict,
};
pub use validate::{
    check_work, ValidFormation, MAX_ROBOTS, MAX_ROBOT_STEPS, MAX_ROWS, MAX_STEPS, SINGULAR_DISTANCE,
};

use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};
use tandem_plant::noise::SplitMix64;

use crate::actuator::Actuators;
use crate::controller::{FormationController, PairState};
use crate::error::RobotError;
use crate::kinds::RobotSetup;
use crate::law::Law;
use crate::safety::SafetyFilter;
use crate::trajectory::PlanarPath;

/// How the actuators respond to their references.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InnerLoop {
    /// Each actuator's digital PI drives its FOPDT plant (the paper's cascade).
    Pi,
    /// Outputs equal their references instantly (no actuator dynamics and no speed or
    /// voltage limits; a steered robot keeps its steering limits), to show what the
    /// velocity loops cost.
    Ideal,
}

/// The verdict's limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    /// Pair law: max |error| of x_C and y_C after settling \[m\].
    pub max_position_error: Option<f64>,
    /// Pair law: max |error| of D after settling; coordinates law: of every `D_i` \[m\].
    pub max_distance_error: Option<f64>,
    /// Pair law: max |error| of Φ_C; coordinates law: of every `Φ_i` \[rad\].
    pub max_bearing_error: Option<f64>,
    /// Max fraction of control periods with some actuator's voltage limited, in \[0, 1\].
    pub max_saturation_fraction: Option<f64>,
    /// Every law: max `|P_i − P_i,d|` of every robot after settling \[m\] (the formation
    /// was reached).
    pub max_tracking_error: f64,
    /// Every law: max fraction of control periods with one robot's limits active (its
    /// voltage or steering limited, or its speed scaled), in (0, 1].
    pub max_limits_fraction: f64,
    /// A robot held by the safety filter that makes no progress towards its slot for this
    /// long has stalled \[s\], > 0.
    pub stall_time: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            max_position_error: None,
            max_distance_error: None,
            max_bearing_error: None,
            max_saturation_fraction: None,
            max_tracking_error: 0.05,
            max_limits_fraction: 0.5,
            stall_time: 5.0,
        }
    }
}

/// Everything a formation run needs.
#[derive(Debug, Clone, PartialEq)]
pub struct FormationConfig {
    /// Simulated time \[s\].
    pub duration: f64,
    /// Integration step \[s\].
    pub step: f64,
    /// Control period \[s\], a whole multiple of `step`.
    pub control_period: f64,
    /// Period of the recorded samples \[s\], a whole multiple of `step`.
    pub sample_period: f64,
    /// Actuator model.
    pub inner_loop: InnerLoop,
    /// Desired path `p_d(t)`.
    pub trajectory: PlanarPath,
    /// The law.
    pub law: Law,
    /// The robots.
    pub robots: Vec<RobotSetup>,
    /// The safety filter, when enabled.
    pub safety: Option<SafetyFilter>,
    /// Errors are also summarised from this time on \[s\].
    pub settling_time: f64,
    /// Seed of the measurement noise.
    pub seed: u64,
    /// Verdict limits.
    pub thresholds: Thresholds,
}

/// One robot in a recorded row.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RobotSample {
    /// Point P x \[m\].
    pub x: f64,
    /// Point P y \[m\].
    pub y: f64,
    /// Heading \[rad\] (continuous, not wrapped).
    pub phi: f64,
    /// Speed of the kinematic centre (axle midpoint, rear axle) \[m/s\].
    pub v: f64,
    /// Turn rate \[rad/s\].
    pub w: f64,
    /// Desired point x \[m\].
    pub x_d: f64,
    /// Desired point y \[m\].
    pub y_d: f64,
    /// Actuator references: (ω_R, ω_L) \[rad/s\] or (ω_drive \[rad/s\], δ \[rad\]).
    pub refs: [f64; 2],
    /// Actuator outputs, in the same units.
    pub outputs: [f64; 2],
    /// Actuator voltages: (u_R, u_L) or (u_drive, u_steer) \[V\].
    pub inputs: [f64; 2],
    /// A limit was active at the last control update.
    pub saturated: bool,
}

impl RobotSample {
    fn is_finite(&self) -> bool {
        [
            self.x,
            self.y,
            self.phi,
            self.v,
            self.w,
            self.x_d,
            self.y_d,
            self.refs[0],
            self.refs[1],
            self.outputs[0],
            self.outputs[1],
            self.inputs[0],
            self.inputs[1],
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// One recorded row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<'a> {
    /// Time \[s\].
    pub t: f64,
    /// Centroid of the points P \[m\].
    pub centroid: [f64; 2],
    /// Desired centroid \[m\].
    pub centroid_d: [f64; 2],
    /// The robots, in configuration order.
    pub robots: &'a [RobotSample],
    /// The pair law's formation variables (`None` for the N-robot laws).
    pub pair: Option<PairState>,
}

impl Sample<'_> {
    /// Every value is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        let f = |s: &crate::FormationState| {
            s.xc.is_finite() && s.yc.is_finite() && s.distance.is_finite() && s.bearing.is_finite()
        };
        self.t.is_finite()
            && self
                .centroid
                .iter()
                .chain(&self.centroid_d)
                .all(|v| v.is_finite())
            && self.robots.iter().all(RobotSample::is_finite)
            && self.pair.is_none_or(|p| {
                f(&p.desired) && f(&p.actual) && p.error.iter().all(|v| v.is_finite())
            })
    }

    /// An owned copy.
    #[must_use]
    pub fn to_owned(&self) -> OwnedSample {
        OwnedSample {
            t: self.t,
            centroid: self.centroid,
            centroid_d: self.centroid_d,
            robots: self.robots.to_vec(),
            pair: self.pair,
        }
    }
}

/// A recorded row that owns its robots (for tests, plots and short runs).
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedSample {
    /// Time \[s\].
    pub t: f64,
    /// Centroid of the points P \[m\].
    pub centroid: [f64; 2],
    /// Desired centroid \[m\].
    pub centroid_d: [f64; 2],
    /// The robots.
    pub robots: Vec<RobotSample>,
    /// The pair law's formation variables.
    pub pair: Option<PairState>,
}

impl OwnedSample {
    /// Borrowed as a [`Sample`].
    #[must_use]
    pub fn as_sample(&self) -> Sample<'_> {
        Sample {
            t: self.t,
            centroid: self.centroid,
            centroid_d: self.centroid_d,
            robots: &self.robots,
            pair: self.pair,
        }
    }
}

/// Receives every recorded [`Sample`] of a run as it is produced, so a run of any length
/// needs no memory for its rows: a CSV writer, a decimating plot buffer, a network stream.
pub trait SampleSink {
    /// Take one sample. An error stops the run.
    fn record(&mut self, sample: &Sample<'_>) -> Result<(), RobotError>;

    /// Whether this sink looks at the samples at all (a summary-only run skips building
    /// them).
    fn wants_samples(&self) -> bool {
        true
    }
}

/// Keeps every sample (for tests and short runs: memory grows with the run).
impl SampleSink for Vec<OwnedSample> {
    fn record(&mut self, sample: &Sample<'_>) -> Result<(), RobotError> {
        self.push(sample.to_owned());
        Ok(())
    }
}

/// Discards every sample (when only the [`Summary`] is wanted).
#[derive(Debug, Clone, Copy, Default)]
pub struct Discard;

impl SampleSink for Discard {
    fn record(&mut self, _: &Sample<'_>) -> Result<(), RobotError> {
        Ok(())
    }

    fn wants_samples(&self) -> bool {
        false
    }
}

/// Sends each sample to two sinks in turn.
#[derive(Debug)]
pub struct Tee<'a, A: ?Sized, B: ?Sized>(pub &'a mut A, pub &'a mut B);

impl<A: SampleSink + ?Sized, B: SampleSink + ?Sized> SampleSink for Tee<'_, A, B> {
    fn record(&mut self, sample: &Sample<'_>) -> Result<(), RobotError> {
        self.0.record(sample)?;
        self.1.record(sample)
    }

    fn wants_samples(&self) -> bool {
        self.0.wants_samples() || self.1.wants_samples()
    }
}

/// `n % period == 0` for `n = 0, 1, 2, …` without a division in the step loop: call
/// [`Every::hit`] once per step.
pub(crate) struct Every {
    period: usize,
    left: usize,
}

impl Every {
    /// A counter that hits at the first call, then every `period` calls (`period >= 1`).
    pub(crate) fn new(period: usize) -> Self {
        Self {
            period: period.max(1),
            left: 0,
        }
    }

    /// Whether this step is a multiple of the period.
    #[inline(always)]
    pub(crate) fn hit(&mut self) -> bool {
        if self.left == 0 {
            self.left = self.period - 1;
            true
        } else {
            self.left -= 1;
            false
        }
    }
}

/// The actuators of every robot of a checked configuration, at rest at their start poses.
pub fn actuators(valid: &ValidFormation) -> Result<Vec<Actuators>, RobotError> {
    let cfg = valid.config();
    cfg.robots
        .iter()
        .map(|r| Actuators::new(r, cfg.inner_loop, cfg.step, cfg.control_period, None))
        .collect()
}

/// A recorded row of the robots as they are, with the controller's desired formation.
pub(crate) fn fill_rows(
    ctl: &FormationController<'_>,
    acts: &[Actuators],
    rows: &mut [RobotSample],
) -> ([f64; 2], [f64; 2]) {
    let n = rows.len() as f64;
    let (mut cx, mut cy, mut dx, mut dy) = (0.0, 0.0, 0.0, 0.0);
    for (((row, a), p), d) in rows
        .iter_mut()
        .zip(acts)
        .zip(ctl.points())
        .zip(ctl.desired())
    {
        let s = a.sample();
        *row = RobotSample {
            x: p[0],
            y: p[1],
            phi: a.pose().pose.phi,
            v: s.v,
            w: s.w,
            x_d: d[0],
            y_d: d[1],
            refs: s.refs,
            outputs: s.outputs,
            inputs: s.inputs,
            saturated: s.saturated,
        };
        cx += p[0] / n;
        cy += p[1] / n;
        dx += d[0] / n;
        dy += d[1] / n;
    }
    ([cx, cy], [dx, dy])
}

/// A recorded row of robots measured from outside (a live run): each robot's measured pose
/// and body twist `(v, ω)`, with the controller's desired points and last commands (as
/// actuator references; the outputs are the measured twist's, the voltages unknown, 0).
pub fn live_rows(
    ctl: &FormationController<'_>,
    poses: &[crate::kinematics::CachedPose],
    twists: &[(f64, f64)],
    rows: &mut [RobotSample],
) -> ([f64; 2], [f64; 2]) {
    let n = rows.len() as f64;
    let (mut cx, mut cy, mut dx, mut dy) = (0.0, 0.0, 0.0, 0.0);
    for (i, row) in rows.iter_mut().enumerate() {
        let (p, d, k) = (ctl.points()[i], ctl.desired()[i], &ctl.kinematics()[i]);
        let c = ctl.commands()[i];
        let (v, w) = twists[i];
        *row = RobotSample {
            x: p[0],
            y: p[1],
            phi: poses[i].pose.phi,
            v,
            w,
            x_d: d[0],
            y_d: d[1],
            refs: k.signals(c.v, c.w, ctl.steering(i)),
            outputs: k.signals(v, w, None),
            inputs: [0.0; 2],
            saturated: false,
        };
        cx += p[0] / n;
        cy += p[1] / n;
        dx += d[0] / n;
        dy += d[1] / n;
    }
    ([cx, cy], [dx, dy])
}

/// Run a checked configuration, sending each recorded row to `sink`. `progress(t)` is
/// called about a hundred times. Memory is fixed by the number of robots, not by the run's
/// length.
///
/// Returns [`RobotError::Diverged`] if the state stops being finite, so no NaN ever reaches
/// a sink or the summary.
pub fn simulate(
    valid: &ValidFormation,
    sink: &mut (impl SampleSink + ?Sized),
    progress: impl FnMut(f64),
) -> Result<Summary, RobotError> {
    simulate_until(valid, sink, progress, &AtomicBool::new(false))
}

/// [`simulate`] that stops with [`RobotError::Cancelled`] soon after `stop` is set (it is
/// read about a thousand times a run, and at least every 10,000 steps): a server cancels
/// the run of a client that went away, or one over its time budget.
#[allow(clippy::needless_range_loop)]
pub fn simulate_until(
    valid: &ValidFormation,
    sink: &mut (impl SampleSink + ?Sized),
    mut progress: impl FnMut(f64),
    stop: &AtomicBool,
) -> Result<Summary, RobotError> {
    let cfg = valid.config();
    let (steps, nc, ns) = (
        valid.steps(),
        valid.steps_per_control(),
        valid.steps_per_sample(),
    );
    let mut acts = actuators(valid)?;
    let n = acts.len();
    let mut ctl = FormationController::new(valid);
    let mut eval = Evaluator::new(valid);
    let mut rng = SplitMix64::new(cfg.seed);
    let mut poses: Vec<crate::kinematics::CachedPose> = acts.iter().map(|a| *a.pose()).collect();
    let mut twists = vec![(0.0, 0.0); n];
    let predict = cfg.safety.is_some();
    let mut rows = vec![RobotSample::default(); n];
    let mut flags = vec![(false, false); n];
    let every = (steps / 100).max(1);
    let rows_wanted = sink.wants_samples();
    let (mut control_tick, mut sample_tick, mut progress_tick, mut stop_tick) = (
        Every::new(nc),
        Every::new(ns),
        Every::new(every),
        Every::new((steps / 1000).clamp(1, 10_000)),
    );
    for step_n in 0..=steps {
        let t = step_n as f64 * cfg.step;
        let control = control_tick.hit();
        let sample = sample_tick.hit() && rows_wanted;
        // Index loops: over a handful of robots, iterator adapters cost more than the work.
        if control || sample {
            let (poses, acts) = (&mut poses[..n], &acts[..n]);
            for i in 0..n {
                poses[i] = *acts[i].pose();
            }
        }
        if control {
            if predict {
                for i in 0..n {
                    twists[i] = acts[i].twist();
                }
            }
            ctl.update_step(step_n as u64, &poses, &twists)?;
            eval.record(t, &ctl, &poses);
            if step_n < steps {
                let (commands, acts, flags) =
                    (&ctl.commands()[..n], &mut acts[..n], &mut flags[..n]);
                for i in 0..n {
                    let (a, c) = (&mut acts[i], commands[i]);
                    a.command(c.v, c.w);
                    a.control(&mut rng);
                    flags[i] = a.limits();
                }
                eval.commanded(&ctl, flags);
            }
        }
        if sample {
            if !control {
                ctl.observe_step(step_n as u64, &poses)?;
            }
            let (centroid, centroid_d) = fill_rows(&ctl, &acts, &mut rows);
            let s = Sample {
                t,
                centroid,
                centroid_d,
                robots: &rows,
                pair: ctl.pair_state(),
            };
            if !s.is_finite() {
                return Err(RobotError::Diverged {
                    time: t,
                    what: "a recorded value",
                });
            }
            sink.record(&s)?;
        }
        if step_n == steps {
            break;
        }
        for a in &mut acts {
            a.advance(cfg.step);
        }
        if progress_tick.hit() {
            progress(t);
        }
        if stop_tick.hit() && stop.load(Ordering::Relaxed) {
            return Err(RobotError::Cancelled { time: t });
        }
    }
    progress(cfg.duration);
    Ok(eval.finish(steps))
}
