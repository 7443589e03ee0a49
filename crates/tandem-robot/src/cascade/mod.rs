//! The full cascade of the paper's Fig. 4, simulated at a fixed integration step:
//!
//! formation law (eq. (7)) → each robot's inverse kinematics (eq. (1)) → wheel-speed
//! references → each wheel's [`DigitalPi`] → voltage limit → FOPDT wheel plant, exact in the
//! delay ([`DelayedFopdt`]) → wheel speeds → robot kinematics (exact arcs).
//!
//! **Timing.** Everything outside the plants and the kinematics runs every `control_period`,
//! an integer multiple of `step`; its outputs are held (zero-order hold) in between. The wheel
//! plants advance exactly over each step; the robot pose advances along the exact arc of the
//! body rates averaged over the step (trapezoidal in the wheel speeds, second order in `step`).
//!
//! **Saturation and curvature.** A robot's curvature is `ω/v = (ω_R − ω_L)/(l (ω_R + ω_L))`,
//! so it is kept when both wheels are scaled by the same factor. Two places do that:
//! 1. wheel-speed references: when one exceeds the reachable steady-state speed
//!    `|k| V_max` of its (design) plant, both references of the robot are scaled by the same
//!    factor, so the robot slows down along the commanded curve instead of turning wrongly;
//! 2. voltages: when a PI output exceeds `V_max`, both voltages of the robot are scaled by
//!    `V_max / max(|u_R|, |u_L|)`. Each [`DigitalPi`] is then told the voltage actually applied
//!    ([`DigitalPi::commit`]), so its anti-windup (conditional integration by default) stops
//!    integrating in the direction that pushes further into the limit. A wheel whose voltage
//!    was scaled down only because its partner saturated is treated by the same rule: it
//!    stops integrating whenever integrating would raise its (reduced) output further, which
//!    keeps the two integrators from drifting apart.

pub mod fleet;
mod summary;
mod validate;

pub use summary::{Check, ErrorStats, FormationErrors, Summary, SummaryBuilder};
pub(crate) use validate::{check_robot, run_checks};
pub use validate::{ValidCascade, MAX_ROWS, MAX_STEPS, SINGULAR_DISTANCE};

use serde::{Deserialize, Serialize};
use tandem_pi::{AntiWindup, DigitalPi, PiConfig, PiGains};
use tandem_plant::noise::SplitMix64;
use tandem_plant::{DelayedFopdt, Fopdt};

use crate::error::RobotError;
use crate::formation::{
    control_law, geometry, tracking_error, BearingError, FormationGains, FormationState,
};
use crate::kinematics::{CachedPose, DiffDrive};
use crate::trajectory::{PathStepper, PlanarPath, Scalar};

/// How the wheel speeds respond to their references.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InnerLoop {
    /// Each wheel's digital PI drives its FOPDT plant (the paper's cascade).
    Pi,
    /// Wheel speeds equal their references instantly (no wheel dynamics and no speed or
    /// voltage limits), to show what the velocity loops cost.
    Ideal,
}

/// One wheel: the plant the PI was designed on, the plant simulated, and the PI gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSetup {
    /// Plant the controller was designed on (also sets the reachable speed `|k| V_max`).
    pub design: Fopdt,
    /// Plant simulated (differs from `design` for a plant-mismatch study).
    pub actual: Fopdt,
    /// PI gains.
    pub gains: PiGains,
    /// Anti-windup of this wheel's PI.
    pub anti_windup: AntiWindup,
}

/// One robot of the formation.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSetup {
    /// Name, for messages and plots.
    pub name: String,
    /// Initial position of the controlled point P \[m\].
    pub point: [f64; 2],
    /// Initial heading \[rad\].
    pub heading: f64,
    /// Geometry.
    pub drive: DiffDrive,
    /// Motor voltage limit `V_max` \[V\] (symmetric).
    pub voltage_limit: f64,
    /// Body radius for the collision check \[m\] (a disc centred on the axle midpoint).
    pub radius: f64,
    /// Right wheel.
    pub right: WheelSetup,
    /// Left wheel.
    pub left: WheelSetup,
    /// Standard deviation of white noise on each measured wheel speed \[rad/s\].
    pub speed_noise: f64,
}

/// Pass/fail thresholds on the settled run (each optional).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Thresholds {
    /// Max |error| of x_C and y_C after settling \[m\].
    pub max_position_error: Option<f64>,
    /// Max |error| of D after settling \[m\].
    pub max_distance_error: Option<f64>,
    /// Max |error| of Φ_C after settling \[rad\].
    pub max_bearing_error: Option<f64>,
    /// Max fraction of control periods with a saturated wheel, in \[0, 1\].
    pub max_saturation_fraction: Option<f64>,
}

/// Everything the cascade needs.
#[derive(Debug, Clone, PartialEq)]
pub struct CascadeConfig {
    /// Simulated time \[s\].
    pub duration: f64,
    /// Integration step \[s\].
    pub step: f64,
    /// Control period \[s\], an integer multiple of `step`.
    pub control_period: f64,
    /// Period of the recorded samples \[s\], an integer multiple of `step`.
    pub sample_period: f64,
    /// Wheel model.
    pub inner_loop: InnerLoop,
    /// Desired path of the formation centre.
    pub trajectory: PlanarPath,
    /// Desired distance D \[m\].
    pub distance: Scalar,
    /// Desired bearing Φ_C \[rad\].
    pub bearing: Scalar,
    /// The diagonal of K.
    pub gains: FormationGains,
    /// The two robots.
    pub robots: [RobotSetup; 2],
    /// Errors are also summarised from this time on \[s\].
    pub settling_time: f64,
    /// Seed of the measurement noise.
    pub seed: u64,
    /// Verdict thresholds.
    pub thresholds: Thresholds,
}

/// Per-robot values in a recorded sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RobotSample {
    /// Point P x \[m\].
    pub x: f64,
    /// Point P y \[m\].
    pub y: f64,
    /// Heading \[rad\] (continuous, not wrapped).
    pub phi: f64,
    /// Axle-midpoint speed \[m/s\] (from the actual wheel speeds).
    pub v: f64,
    /// Turn rate \[rad/s\].
    pub w: f64,
    /// Right wheel speed reference \[rad/s\].
    pub wr_ref: f64,
    /// Left wheel speed reference \[rad/s\].
    pub wl_ref: f64,
    /// Right wheel speed \[rad/s\].
    pub wr: f64,
    /// Left wheel speed \[rad/s\].
    pub wl: f64,
    /// Right motor voltage \[V\] (0 with the ideal inner loop).
    pub ur: f64,
    /// Left motor voltage \[V\] (0 with the ideal inner loop).
    pub ul: f64,
    /// A voltage limit was active at the last control update.
    pub saturated: bool,
}

/// One recorded row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Time \[s\].
    pub t: f64,
    /// Actual formation variables.
    pub actual: FormationState,
    /// Desired formation variables.
    pub desired: FormationState,
    /// Tracking error `p_d − p` (bearing wrapped).
    pub error: [f64; 4],
    /// The robots.
    pub robots: [RobotSample; 2],
}

/// Receives every recorded [`Sample`] of a run as it is produced, so a run of any length
/// needs no memory for its rows: a CSV writer, a decimating plot buffer, a network stream.
pub trait SampleSink {
    /// Take one sample. An error stops the run with [`RobotError::Sink`].
    fn record(&mut self, sample: &Sample) -> Result<(), RobotError>;
}

/// Keeps every sample (for tests and short runs: memory grows with the run).
impl SampleSink for Vec<Sample> {
    fn record(&mut self, sample: &Sample) -> Result<(), RobotError> {
        self.push(*sample);
        Ok(())
    }
}

/// Discards every sample (when only the [`Summary`] is wanted).
#[derive(Debug, Clone, Copy, Default)]
pub struct Discard;

impl SampleSink for Discard {
    fn record(&mut self, _: &Sample) -> Result<(), RobotError> {
        Ok(())
    }
}

/// Sends each sample to two sinks in turn.
#[derive(Debug)]
pub struct Tee<'a, A: ?Sized, B: ?Sized>(pub &'a mut A, pub &'a mut B);

impl<A: SampleSink + ?Sized, B: SampleSink + ?Sized> SampleSink for Tee<'_, A, B> {
    fn record(&mut self, sample: &Sample) -> Result<(), RobotError> {
        self.0.record(sample)?;
        self.1.record(sample)
    }
}

pub(crate) struct Wheel {
    pi: DigitalPi,
    plant: DelayedFopdt,
    inv_max_speed: f64,
    speed: f64,
    reference: f64,
    voltage: f64,
}

pub(crate) struct Robot {
    drive: DiffDrive,
    pose: CachedPose,
    right: Wheel,
    left: Wheel,
    v_limit: f64,
    noise: f64,
    saturated: bool,
}

impl Wheel {
    pub(crate) fn new(
        w: &WheelSetup,
        voltage_limit: f64,
        step: f64,
        control_period: f64,
    ) -> Result<Self, RobotError> {
        let pc = PiConfig::new(w.gains, control_period)?
            .with_limits(-voltage_limit, voltage_limit)?
            .with_anti_windup(w.anti_windup)?;
        Ok(Wheel {
            pi: DigitalPi::new(pc),
            plant: DelayedFopdt::new(&w.actual, step, 0.0, 0.0)?,
            inv_max_speed: 1.0 / (w.design.k().abs() * voltage_limit),
            speed: 0.0,
            reference: 0.0,
            voltage: 0.0,
        })
    }
}

impl Robot {
    fn new(s: &RobotSetup, cfg: &CascadeConfig) -> Result<Self, RobotError> {
        Self::with_periods(s, cfg.step, cfg.control_period)
    }

    pub(crate) fn with_periods(
        s: &RobotSetup,
        step: f64,
        control_period: f64,
    ) -> Result<Self, RobotError> {
        let wheel = |w: &WheelSetup| Wheel::new(w, s.voltage_limit, step, control_period);
        Ok(Self {
            drive: s.drive,
            pose: CachedPose::new(s.drive.pose_from_point(s.point[0], s.point[1], s.heading)),
            right: wheel(&s.right)?,
            left: wheel(&s.left)?,
            v_limit: s.voltage_limit,
            noise: s.speed_noise,
            saturated: false,
        })
    }

    #[inline]
    fn point(&self) -> (f64, f64) {
        let a = self.drive.point_offset();
        (
            self.pose.pose.x + a * self.pose.c,
            self.pose.pose.y + a * self.pose.s,
        )
    }

    /// New wheel references from a point velocity; returns whether they were scaled.
    #[inline]
    fn set_references(&mut self, xd: f64, yd: f64, limit: bool) -> bool {
        let (v, w) = self.drive.inverse_sc(self.pose.s, self.pose.c, xd, yd);
        let (mut wr, mut wl) = self.drive.wheel_speeds(v, w);
        let f = (wr.abs() * self.right.inv_max_speed).max(wl.abs() * self.left.inv_max_speed);
        let scaled = f > 1.0 && limit;
        if scaled {
            wr /= f;
            wl /= f;
        }
        self.right.reference = wr;
        self.left.reference = wl;
        scaled
    }

    #[inline]
    fn control(&mut self, mode: InnerLoop, rng: &mut SplitMix64) {
        match mode {
            InnerLoop::Ideal => {
                self.right.speed = self.right.reference;
                self.left.speed = self.left.reference;
                self.saturated = false;
            }
            InnerLoop::Pi => {
                let (nr, nl) = if self.noise > 0.0 {
                    (self.noise * rng.normal(), self.noise * rng.normal())
                } else {
                    (0.0, 0.0)
                };
                let er = self.right.reference - (self.right.speed + nr);
                let el = self.left.reference - (self.left.speed + nl);
                let ur = self.right.pi.compute(er);
                let ul = self.left.pi.compute(el);
                let m = ur.abs().max(ul.abs());
                let (ar, al) = if m > self.v_limit {
                    let f = self.v_limit / m;
                    (ur * f, ul * f)
                } else {
                    (ur, ul)
                };
                self.saturated = m > self.v_limit;
                self.right.pi.commit(er, ur, ar);
                self.left.pi.commit(el, ul, al);
                self.right.voltage = ar;
                self.left.voltage = al;
            }
        }
    }

    #[inline(always)]
    fn advance(&mut self, mode: InnerLoop, dt: f64) {
        let (r0, l0) = (self.right.speed, self.left.speed);
        if mode == InnerLoop::Pi {
            self.right.speed = self.right.plant.step(self.right.voltage);
            self.left.speed = self.left.plant.step(self.left.voltage);
        }
        let (v, w) = self
            .drive
            .body_rates(0.5 * (r0 + self.right.speed), 0.5 * (l0 + self.left.speed));
        self.pose.advance(v, w, dt);
    }

    fn sample(&self) -> RobotSample {
        let (x, y) = self.point();
        let (v, w) = self.drive.body_rates(self.right.speed, self.left.speed);
        RobotSample {
            x,
            y,
            phi: self.pose.pose.phi,
            v,
            w,
            wr_ref: self.right.reference,
            wl_ref: self.left.reference,
            wr: self.right.speed,
            wl: self.left.speed,
            ur: self.right.voltage,
            ul: self.left.voltage,
            saturated: self.saturated,
        }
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

#[inline(always)]
fn desired(cfg: &CascadeConfig, path: &mut PathStepper, n: usize) -> (FormationState, [f64; 4]) {
    let t = n as f64 * cfg.step;
    let (c, cd) = path.at(n as u64);
    let (d, dd) = cfg.distance.eval(t);
    let (b, bd) = cfg.bearing.eval(t);
    (
        FormationState {
            xc: c[0],
            yc: c[1],
            distance: d,
            bearing: b,
        },
        [cd[0], cd[1], dd, bd],
    )
}

/// Run the cascade of a checked configuration, sending each recorded row to `sink`.
/// `progress(t)` is called about a hundred times. Memory does not grow with the run.
///
/// Returns [`RobotError::Diverged`] if the state stops being finite, so no NaN ever reaches
/// a sink or the summary.
///
/// ```no_run
/// # fn config() -> tandem_robot::CascadeConfig { unimplemented!() }
/// use tandem_robot::cascade::Discard;
/// // A configuration built in code (or by `tandem_scenario::Scenario::validate`).
/// let valid = config().validate()?;
/// let mut rows = Vec::new(); // any SampleSink: a Vec keeps every row
/// let summary = tandem_robot::simulate(&valid, &mut rows, |_| {})?;
/// assert_eq!(rows.len(), valid.rows());
/// let again = tandem_robot::simulate(&valid, &mut Discard, |_| {})?; // summary only
/// assert_eq!(summary, again);
/// # Ok::<(), tandem_robot::RobotError>(())
/// ```
pub fn simulate(
    valid: &ValidCascade,
    sink: &mut (impl SampleSink + ?Sized),
    mut progress: impl FnMut(f64),
) -> Result<Summary, RobotError> {
    let cfg = valid.config();
    let (steps, nc, ns) = (
        valid.steps(),
        valid.steps_per_control(),
        valid.steps_per_sample(),
    );
    let mut robots = [
        Robot::new(&cfg.robots[0], cfg)?,
        Robot::new(&cfg.robots[1], cfg)?,
    ];
    let mut rng = SplitMix64::new(cfg.seed);
    let mut path = PathStepper::new(&cfg.trajectory, cfg.step);
    let mut m = summary::Measurements::default();
    let every = (steps / 100).max(1);
    // (desired, points, error) at the latest control update, reused by a row recorded then.
    let zero = FormationState {
        xc: 0.0,
        yc: 0.0,
        distance: 0.0,
        bearing: 0.0,
    };
    let mut last = (zero, [0.0; 4], [0.0; 4]);
    let mut bearing_error = BearingError::default();

    let (mut control_tick, mut sample_tick, mut progress_tick) =
        (Every::new(nc), Every::new(ns), Every::new(every));
    for n in 0..=steps {
        let t = n as f64 * cfg.step;
        let control = control_tick.hit();
        if control {
            let (x1, y1) = robots[0].point();
            let (x2, y2) = robots[1].point();
            let q = [x1, y1, x2, y2];
            if !q.iter().all(|v| v.is_finite()) {
                return Err(RobotError::Diverged {
                    time: t,
                    what: "a robot's position",
                });
            }
            // The error of eq. (7) without `geometry`'s atan2: the bearing error comes from
            // the desired direction's cached sine and cosine (`BearingError`); the full
            // actual state (with its bearing) is formed only for a recorded row.
            let (dx, dy) = (x2 - x1, y2 - y1);
            let distance = (dx * dx + dy * dy).sqrt();
            let (pd, pd_dot) = desired(cfg, &mut path, n);
            let e = [
                pd.xc - 0.5 * (x1 + x2),
                pd.yc - 0.5 * (y1 + y2),
                pd.distance - distance,
                bearing_error.of(pd.bearing, dx, dy),
            ];
            if !(e.iter().all(|v| v.is_finite()) && pd_dot.iter().all(|v| v.is_finite())) {
                return Err(RobotError::Diverged {
                    time: t,
                    what: "the desired formation or its error",
                });
            }
            let settled = t >= cfg.settling_time;
            for (a, &ei) in m.acc.iter_mut().zip(&e) {
                a.add(ei, settled);
            }
            let (bx, by) = (
                robots[0].pose.pose.x - robots[1].pose.pose.x,
                robots[0].pose.pose.y - robots[1].pose.pose.y,
            );
            let body2 = bx * bx + by * by;
            if body2 < m.min_body2 {
                m.min_body2 = body2;
                m.min_body_t = t;
            }
            m.min_point = m.min_point.min(distance);
            if distance < SINGULAR_DISTANCE && m.singular.is_none() {
                m.singular = Some(t);
            }
            if n < steps {
                let qd = control_law(&q, &e, &pd_dot, &cfg.gains);
                let mut scaled = false;
                let mut sat = false;
                for (r, (xd, yd)) in robots.iter_mut().zip([(qd[0], qd[1]), (qd[2], qd[3])]) {
                    scaled |= r.set_references(xd, yd, cfg.inner_loop == InnerLoop::Pi);
                    r.control(cfg.inner_loop, &mut rng);
                    sat |= r.saturated;
                }
                m.n_ctl += 1;
                m.n_sat += usize::from(sat);
                m.n_scaled += usize::from(scaled);
            }
            last = (pd, q, e);
        }
        if sample_tick.hit() {
            let (pd, p, e) = if control {
                let (pd, q, e) = last;
                (pd, geometry(&q), e)
            } else {
                let (pd, _) = desired(cfg, &mut path, n);
                let (x1, y1) = robots[0].point();
                let (x2, y2) = robots[1].point();
                let p = geometry(&[x1, y1, x2, y2]);
                (pd, p, tracking_error(&pd, &p))
            };
            let sample = Sample {
                t,
                actual: p,
                desired: pd,
                error: e,
                robots: [robots[0].sample(), robots[1].sample()],
            };
            if !sample.is_finite() {
                return Err(RobotError::Diverged {
                    time: t,
                    what: "a recorded value",
                });
            }
            sink.record(&sample)?;
        }
        if n == steps {
            break;
        }
        for r in &mut robots {
            r.advance(cfg.inner_loop, cfg.step);
        }
        if progress_tick.hit() {
            progress(t);
        }
    }
    progress(cfg.duration);
    Ok(m.summary(cfg, steps))
}

impl Sample {
    /// Every value is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        let f = |s: &FormationState| {
            s.xc.is_finite() && s.yc.is_finite() && s.distance.is_finite() && s.bearing.is_finite()
        };
        f(&self.actual)
            && f(&self.desired)
            && self.error.iter().all(|v| v.is_finite())
            && self.robots.iter().all(|r| {
                [
                    r.x, r.y, r.phi, r.v, r.w, r.wr_ref, r.wl_ref, r.wr, r.wl, r.ur, r.ul,
                ]
                .iter()
                .all(|v| v.is_finite())
            })
    }
}
