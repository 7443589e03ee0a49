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

use serde::Serialize;
use tandem_pi::{AntiWindup, DigitalPi, PiConfig, PiGains};
use tandem_plant::noise::SplitMix64;
use tandem_plant::{DelayedFopdt, Fopdt};

use crate::error::{finite, positive, RobotError};
use crate::formation::{control_law, geometry, tracking_error, FormationGains, FormationState};
use crate::kinematics::{CachedPose, DiffDrive};
use crate::trajectory::{PathStepper, PlanarPath, Scalar};

/// How the wheel speeds respond to their references.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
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

/// Most rows a run records (about 0.6 GB in memory, 1.3 GB of CSV).
pub const MAX_ROWS: usize = 2_000_000;

/// Distance of the two points below which the bearing is undefined \[m\].
pub const SINGULAR_DISTANCE: f64 = 1e-3;

/// Steps per period, when `period` is a whole multiple of `step`.
fn multiple(name: &str, period: f64, step: f64) -> Result<usize, RobotError> {
    positive(name, period)?;
    let n = (period / step).round();
    if n < 1.0 || (n * step - period).abs() > 1e-9 * period.max(step) {
        return Err(RobotError::Invalid {
            name: name.to_string(),
            reason: format!(
                "must be a whole multiple of simulation.step = {step} s, got {period} s"
            ),
        });
    }
    Ok(n as usize)
}

impl CascadeConfig {
    /// Check every field; returns `(steps, steps per control period, steps per sample)`.
    pub fn validate(&self) -> Result<(usize, usize, usize), RobotError> {
        positive("simulation.duration", self.duration)?;
        positive("simulation.step", self.step)?;
        let steps = (self.duration / self.step).round();
        if steps > 1e9 {
            return Err(RobotError::Invalid {
                name: "simulation.step".into(),
                reason: format!("duration / step = {steps:.3e} steps; at most 1e9 are supported"),
            });
        }
        if (steps * self.step - self.duration).abs() > 1e-9 * self.duration {
            return Err(RobotError::Invalid {
                name: "simulation.duration".into(),
                reason: format!(
                    "must be a whole multiple of simulation.step = {} s, got {} s",
                    self.step, self.duration
                ),
            });
        }
        let nc = multiple("simulation.control_period", self.control_period, self.step)?;
        // Sampled every Tc with the rates held, eq. (7) gives e[n+1] ≈ (1 − k Tc) e[n]: Theorem 1
        // (continuous time) holds for the sampled law only while k Tc < 2.
        for (i, k) in self.gains.diagonal().iter().enumerate() {
            if k * self.control_period >= 2.0 {
                return Err(RobotError::OutOfRange {
                    name: format!("formation.gains[{i}]"),
                    value: *k,
                    accepted: format!(
                        "< 2 / control_period = {:.4} 1/s: sampled every {} s, the error \
                         e[n+1] = (1 - k Tc) e[n] diverges for k Tc >= 2 (k Tc < 1 avoids \
                         oscillation)",
                        2.0 / self.control_period,
                        self.control_period
                    ),
                });
            }
        }
        let ns = multiple("output.sample_period", self.sample_period, self.step)?;
        let rows = steps as usize / ns + 1;
        if rows > MAX_ROWS {
            return Err(RobotError::Invalid {
                name: "output.sample_period".into(),
                reason: format!(
                    "{rows} recorded rows would not fit in memory (at most {MAX_ROWS}); use a \
                     sample period of at least {:.3e} s",
                    self.duration / MAX_ROWS as f64
                ),
            });
        }
        self.trajectory.validate()?;
        self.distance.validate("formation.distance")?;
        // A desired distance that reaches 0 asks for a singular formation: refuse it up front
        // (checked on a 1000-point grid of the run for time functions).
        let (t_min, d_min) = (0..=1000)
            .map(|i| {
                let t = self.duration * f64::from(i) / 1000.0;
                (t, self.distance.eval(t).0)
            })
            .fold((0.0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        if d_min <= 0.0 {
            return Err(RobotError::OutOfRange {
                name: "formation.distance".into(),
                value: d_min,
                accepted: format!(
                    "> 0 m at every time (it reaches {d_min} m at t = {t_min} s; the bearing \
                     of two coincident points is undefined)"
                ),
            });
        }
        self.bearing.validate("formation.bearing")?;
        finite("evaluation.settling_time", self.settling_time)?;
        if !(0.0..=self.duration).contains(&self.settling_time) {
            return Err(RobotError::OutOfRange {
                name: "evaluation.settling_time".into(),
                value: self.settling_time,
                accepted: format!("[0, duration = {}] s", self.duration),
            });
        }
        for (i, r) in self.robots.iter().enumerate() {
            let n = format!("robots[{i}] ({})", r.name);
            finite(&format!("{n}.pose x"), r.point[0])?;
            finite(&format!("{n}.pose y"), r.point[1])?;
            finite(&format!("{n}.pose heading"), r.heading)?;
            positive(&format!("{n}.voltage_limit"), r.voltage_limit)?;
            positive(&format!("{n}.radius"), r.radius)?;
            if finite(&format!("{n}.speed_noise"), r.speed_noise)? < 0.0 {
                return Err(RobotError::OutOfRange {
                    name: format!("{n}.speed_noise"),
                    value: r.speed_noise,
                    accepted: ">= 0 rad/s".into(),
                });
            }
            for (w, s) in [("right_wheel", &r.right), ("left_wheel", &r.left)] {
                if s.actual.is_unstable() || s.design.is_unstable() {
                    return Err(RobotError::Invalid {
                        name: format!("{n}.{w}"),
                        reason: "wheel plants must be stable (T > 0)".into(),
                    });
                }
            }
        }
        let [a, b] = &self.robots;
        let d = (a.point[0] - b.point[0]).hypot(a.point[1] - b.point[1]);
        if d < SINGULAR_DISTANCE {
            return Err(RobotError::Invalid {
                name: "robots".into(),
                reason: format!(
                    "{} and {} start at the same point ({:.3e} m apart; the bearing is \
                     undefined below {SINGULAR_DISTANCE} m)",
                    a.name, b.name, d
                ),
            });
        }
        if let Some(f) = self.thresholds.max_saturation_fraction {
            if !(0.0..=1.0).contains(&f) {
                return Err(RobotError::OutOfRange {
                    name: "evaluation.max_saturation_fraction".into(),
                    value: f,
                    accepted: "[0, 1]".into(),
                });
            }
        }
        for (name, v) in [
            (
                "evaluation.max_position_error",
                self.thresholds.max_position_error,
            ),
            (
                "evaluation.max_distance_error",
                self.thresholds.max_distance_error,
            ),
            (
                "evaluation.max_bearing_error",
                self.thresholds.max_bearing_error,
            ),
        ] {
            if let Some(v) = v {
                positive(name, v)?;
            }
        }
        Ok((steps as usize, nc, ns))
    }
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

/// RMS and max |error| of one formation variable.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ErrorStats {
    /// RMS over the whole run.
    pub rms: f64,
    /// Max |error| over the whole run.
    pub max_abs: f64,
    /// RMS from the settling time on.
    pub rms_after_settling: f64,
    /// Max |error| from the settling time on.
    pub max_abs_after_settling: f64,
}

/// The four formation variables' error statistics.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FormationErrors {
    /// x_C \[m\].
    pub xc: ErrorStats,
    /// y_C \[m\].
    pub yc: ErrorStats,
    /// D \[m\].
    pub distance: ErrorStats,
    /// Φ_C \[rad\].
    pub bearing: ErrorStats,
}

/// One verdict check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// What is checked.
    pub name: String,
    /// Measured value.
    pub value: f64,
    /// Limit (the check passes when `value <= limit`, or `value > limit` for distances).
    pub limit: f64,
    /// Outcome.
    pub pass: bool,
}

/// What a run measured, evaluated at every control update.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Minimum distance between the two robot bodies' centres (axle midpoints) \[m\].
    pub min_distance_m: f64,
    /// When it occurred \[s\].
    pub min_distance_time_s: f64,
    /// Minimum distance between the controlled points P, i.e. min D \[m\].
    pub min_point_distance_m: f64,
    /// Sum of the two body radii: closer than this is a collision \[m\].
    pub collision_distance_m: f64,
    /// The bodies overlapped at some time.
    pub collision: bool,
    /// First time D fell below [`SINGULAR_DISTANCE`], if it did \[s\].
    pub singular_time_s: Option<f64>,
    /// Error statistics.
    pub errors: FormationErrors,
    /// Fraction of control updates where some wheel's voltage was limited.
    pub saturation_fraction: f64,
    /// Fraction of control updates where some robot's wheel-speed references were scaled
    /// down to the reachable speed.
    pub reference_scaled_fraction: f64,
    /// Settling time used for the `_after_settling` statistics \[s\].
    pub settling_time_s: f64,
    /// The checks behind the verdict.
    pub checks: Vec<Check>,
    /// `true` when every check passed.
    pub passed: bool,
    /// `"pass"` or `"fail"`.
    pub verdict: &'static str,
    /// Control updates evaluated.
    pub control_updates: usize,
    /// Integration steps.
    pub steps: usize,
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Recorded rows, every `sample_period`.
    pub samples: Vec<Sample>,
    /// The summary.
    pub summary: Summary,
}

#[derive(Default, Clone, Copy)]
struct Acc {
    sum2: f64,
    max: f64,
    sum2_s: f64,
    max_s: f64,
    n: usize,
    n_s: usize,
}

impl Acc {
    #[inline]
    fn add(&mut self, e: f64, settled: bool) {
        let e2 = e * e;
        self.sum2 += e2;
        self.max = self.max.max(e.abs());
        self.n += 1;
        if settled {
            self.sum2_s += e2;
            self.max_s = self.max_s.max(e.abs());
            self.n_s += 1;
        }
    }
    fn stats(&self) -> ErrorStats {
        let rms = |s: f64, n: usize| if n > 0 { (s / n as f64).sqrt() } else { 0.0 };
        ErrorStats {
            rms: rms(self.sum2, self.n),
            max_abs: self.max,
            rms_after_settling: rms(self.sum2_s, self.n_s),
            max_abs_after_settling: self.max_s,
        }
    }
}

struct Wheel {
    pi: DigitalPi,
    plant: DelayedFopdt,
    inv_max_speed: f64,
    speed: f64,
    reference: f64,
    voltage: f64,
}

struct Robot {
    drive: DiffDrive,
    pose: CachedPose,
    right: Wheel,
    left: Wheel,
    v_limit: f64,
    noise: f64,
    saturated: bool,
}

impl Robot {
    fn new(s: &RobotSetup, cfg: &CascadeConfig) -> Result<Self, RobotError> {
        let wheel = |w: &WheelSetup| -> Result<Wheel, RobotError> {
            let pc = PiConfig::new(w.gains, cfg.control_period)?
                .with_limits(-s.voltage_limit, s.voltage_limit)?
                .with_anti_windup(w.anti_windup)?;
            Ok(Wheel {
                pi: DigitalPi::new(pc),
                plant: DelayedFopdt::new(&w.actual, cfg.step, 0.0, 0.0)?,
                inv_max_speed: 1.0 / (w.design.k().abs() * s.voltage_limit),
                speed: 0.0,
                reference: 0.0,
                voltage: 0.0,
            })
        };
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

/// Run the cascade. `progress(t)` is called about a hundred times.
pub fn simulate(cfg: &CascadeConfig, mut progress: impl FnMut(f64)) -> Result<Outcome, RobotError> {
    let (steps, nc, ns) = cfg.validate()?;
    let mut robots = [
        Robot::new(&cfg.robots[0], cfg)?,
        Robot::new(&cfg.robots[1], cfg)?,
    ];
    let mut rng = SplitMix64::new(cfg.seed);
    let mut path = PathStepper::new(&cfg.trajectory, cfg.step);
    let mut acc = [Acc::default(); 4];
    let collision_distance = cfg.robots[0].radius + cfg.robots[1].radius;
    let (mut min_body2, mut min_body_t, mut min_point) = (f64::INFINITY, 0.0, f64::INFINITY);
    let mut singular = None;
    let (mut n_sat, mut n_scaled, mut n_ctl) = (0usize, 0usize, 0usize);
    let mut samples = Vec::with_capacity(steps / ns + 1);
    let every = (steps / 100).max(1);
    // (desired, actual, error) at the latest control update, reused by a row recorded then.
    let zero = FormationState {
        xc: 0.0,
        yc: 0.0,
        distance: 0.0,
        bearing: 0.0,
    };
    let mut last = (zero, zero, [0.0; 4]);

    for n in 0..=steps {
        let t = n as f64 * cfg.step;
        if n % nc == 0 {
            let (x1, y1) = robots[0].point();
            let (x2, y2) = robots[1].point();
            let q = [x1, y1, x2, y2];
            let p = geometry(&q);
            let (pd, pd_dot) = desired(cfg, &mut path, n);
            let e = tracking_error(&pd, &p);
            let settled = t >= cfg.settling_time;
            for i in 0..4 {
                acc[i].add(e[i], settled);
            }
            let (bx, by) = (
                robots[0].pose.pose.x - robots[1].pose.pose.x,
                robots[0].pose.pose.y - robots[1].pose.pose.y,
            );
            let body2 = bx * bx + by * by;
            if body2 < min_body2 {
                min_body2 = body2;
                min_body_t = t;
            }
            min_point = min_point.min(p.distance);
            if p.distance < SINGULAR_DISTANCE && singular.is_none() {
                singular = Some(t);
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
                n_ctl += 1;
                n_sat += usize::from(sat);
                n_scaled += usize::from(scaled);
            }
            last = (pd, p, e);
        }
        if n % ns == 0 {
            let (pd, p, e) = if n % nc == 0 {
                last
            } else {
                let (pd, _) = desired(cfg, &mut path, n);
                let (x1, y1) = robots[0].point();
                let (x2, y2) = robots[1].point();
                let p = geometry(&[x1, y1, x2, y2]);
                (pd, p, tracking_error(&pd, &p))
            };
            samples.push(Sample {
                t,
                actual: p,
                desired: pd,
                error: e,
                robots: [robots[0].sample(), robots[1].sample()],
            });
        }
        if n == steps {
            break;
        }
        for r in &mut robots {
            r.advance(cfg.inner_loop, cfg.step);
        }
        if n % every == 0 {
            progress(t);
        }
    }
    progress(cfg.duration);

    let errors = FormationErrors {
        xc: acc[0].stats(),
        yc: acc[1].stats(),
        distance: acc[2].stats(),
        bearing: acc[3].stats(),
    };
    let min_body = min_body2.sqrt();
    let saturation_fraction = n_sat as f64 / n_ctl.max(1) as f64;
    let collision = min_body < collision_distance;
    let mut checks = vec![Check {
        name: "no collision (min body distance > sum of radii) [m]".into(),
        value: min_body,
        limit: collision_distance,
        pass: !collision,
    }];
    if singular.is_some() {
        checks.push(Check {
            name: "min D above the singular distance [m]".into(),
            value: min_point,
            limit: SINGULAR_DISTANCE,
            pass: false,
        });
    }
    let th = &cfg.thresholds;
    let mut lim = |name: &str, value: f64, limit: Option<f64>| {
        if let Some(limit) = limit {
            checks.push(Check {
                name: name.to_string(),
                value,
                limit,
                pass: value <= limit,
            });
        }
    };
    lim(
        "max |e_xc|, |e_yc| after settling [m]",
        errors
            .xc
            .max_abs_after_settling
            .max(errors.yc.max_abs_after_settling),
        th.max_position_error,
    );
    lim(
        "max |e_D| after settling [m]",
        errors.distance.max_abs_after_settling,
        th.max_distance_error,
    );
    lim(
        "max |e_Phi| after settling [rad]",
        errors.bearing.max_abs_after_settling,
        th.max_bearing_error,
    );
    lim(
        "saturation fraction",
        saturation_fraction,
        th.max_saturation_fraction,
    );
    let passed = checks.iter().all(|c| c.pass);
    Ok(Outcome {
        samples,
        summary: Summary {
            min_distance_m: min_body,
            min_distance_time_s: min_body_t,
            min_point_distance_m: min_point,
            collision_distance_m: collision_distance,
            collision,
            singular_time_s: singular,
            errors,
            saturation_fraction,
            reference_scaled_fraction: n_scaled as f64 / n_ctl.max(1) as f64,
            settling_time_s: cfg.settling_time,
            checks,
            passed,
            verdict: if passed { "pass" } else { "fail" },
            control_updates: n_ctl,
            steps,
        },
    })
}
