//! Fleets: N robots of mixed kinds (differential, car-like) under the pair law (eq. (7)) or
//! the N-robot shape law ([`crate::shape`]), with an optional safety filter
//! ([`crate::safety`]), down to each actuator's digital PI and FOPDT plant.
//!
//! Per control period: formation law → nominal point velocities → safety filter → each
//! robot's inverse kinematics at its point P → actuator references → digital PIs → limits →
//! plants (every step, exact in the delay) → kinematics (exact arcs).
//!
//! **Car-like robots** ([`AckermannSetup`]) follow the bicycle model: rear-axle pose
//! `(x, y, φ)`, rear-wheel speed `ω_d` (so `v = r ω_d`) and steering angle `δ`, with
//! `φ̇ = v tan δ / L`. Their point P lies `a` ahead of the rear axle, so
//! `Ṗ = v t + a (v tan δ / L) n` (`t`, `n` the heading and its normal). Inverting at P:
//! `v = t·Ṗ` and the curvature `κ = tan δ / L = (n·Ṗ) / (a v)`. Limits, gracefully: the
//! steering angle is clamped to `±max_steering_angle` (the curvature is then the largest
//! reachable), the steering reference moves at most `max_steering_rate` per second, and
//! when the drive speed exceeds its reachable `|k| V_max` the speed is scaled down with the
//! curvature kept. The drive plant maps voltage to rear-wheel speed; the steering servo plant
//! maps voltage to steering angle; each runs under its own digital PI (tuned like the
//! wheels), and the verdict reports how often any limit was active.

use serde::Serialize;
use tandem_plant::noise::SplitMix64;

use super::summary::Acc;
use super::{
    check_robot, run_checks, ErrorStats, InnerLoop, Robot, RobotSample, RobotSetup, Thresholds,
    Wheel, WheelSetup,
};
use crate::error::{coordinate, finite, positive, RobotError};
use crate::formation::{control_law, geometry, points, tracking_error, FormationGains};
use crate::kinematics::{CachedPose, Pose};
use crate::safety::{body_map, Body, SafetyFilter, Workspace};
use crate::shape::{self, ShapeGains, ShapeTarget};
use crate::trajectory::{PathStepper, PlanarPath, Scalar};

/// A car-like robot (bicycle model, rear-wheel drive, front steering).
#[derive(Debug, Clone, PartialEq)]
pub struct AckermannSetup {
    /// Name.
    pub name: String,
    /// Initial position of the point P \[m\].
    pub point: [f64; 2],
    /// Initial heading \[rad\].
    pub heading: f64,
    /// Wheelbase `L` \[m\], > 0.
    pub wheelbase: f64,
    /// Distance of P ahead of the rear axle `a` \[m\], > 0.
    pub point_offset: f64,
    /// Steering angle limit \[rad\], in (0, π/2).
    pub max_steering_angle: f64,
    /// Steering rate limit \[rad/s\], > 0.
    pub max_steering_rate: f64,
    /// Rear wheel radius \[m\], > 0.
    pub wheel_radius: f64,
    /// Voltage limit of both actuators \[V\].
    pub voltage_limit: f64,
    /// Body disc radius \[m\], centred mid-wheelbase.
    pub radius: f64,
    /// Traction: voltage → rear-wheel speed \[rad/s\], and its PI.
    pub drive: WheelSetup,
    /// Steering servo: voltage → steering angle \[rad\], and its PI.
    pub steering: WheelSetup,
    /// White noise on the measured rear-wheel speed \[rad/s\].
    pub speed_noise: f64,
}

/// One robot of a fleet.
#[derive(Debug, Clone, PartialEq)]
pub enum VehicleSetup {
    /// A differential-drive robot (the paper's).
    Differential(RobotSetup),
    /// A car-like robot.
    Ackermann(AckermannSetup),
}

impl VehicleSetup {
    /// The robot's name.
    #[must_use]
    pub fn name(&self) -> &str {
        match self {
            Self::Differential(r) => &r.name,
            Self::Ackermann(r) => &r.name,
        }
    }

    /// `"differential"` or `"ackermann"`.
    #[must_use]
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Differential(_) => "differential",
            Self::Ackermann(_) => "ackermann",
        }
    }

    /// Body radius \[m\].
    #[must_use]
    pub fn radius(&self) -> f64 {
        match self {
            Self::Differential(r) => r.radius,
            Self::Ackermann(r) => r.radius,
        }
    }

    /// How far the body centre lies behind the point P, along the heading \[m\].
    #[must_use]
    pub fn body_behind_point(&self) -> f64 {
        match self {
            Self::Differential(r) => r.drive.point_offset(),
            Self::Ackermann(r) => r.point_offset - 0.5 * r.wheelbase,
        }
    }

    /// The body centre at the start \[m\].
    #[must_use]
    pub fn start_body(&self) -> [f64; 2] {
        match self {
            Self::Differential(r) => {
                let p = r.drive.pose_from_point(r.point[0], r.point[1], r.heading);
                [p.x, p.y]
            }
            Self::Ackermann(r) => {
                let back = r.point_offset - 0.5 * r.wheelbase;
                [
                    r.point[0] - back * r.heading.cos(),
                    r.point[1] - back * r.heading.sin(),
                ]
            }
        }
    }
}

/// The formation law of a fleet.
#[derive(Debug, Clone, PartialEq)]
pub enum FleetLaw {
    /// The paper's two-robot law, eq. (7), with desired distance and bearing.
    Pair {
        /// Desired distance D \[m\].
        distance: Scalar,
        /// Desired bearing Φ_C \[rad\].
        bearing: Scalar,
        /// The diagonal of K.
        gains: FormationGains,
    },
    /// The N-robot shape law.
    Shape {
        /// Offsets and orientation.
        target: ShapeTarget,
        /// The diagonal of K.
        gains: ShapeGains,
    },
}

impl FleetLaw {
    /// The gains \[1/s\].
    #[must_use]
    pub fn gains(&self) -> Vec<f64> {
        match self {
            Self::Pair { gains, .. } => gains.diagonal().to_vec(),
            Self::Shape { gains, .. } => gains.diagonal().to_vec(),
        }
    }
}

/// Everything a fleet run needs.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetConfig {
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
    pub law: FleetLaw,
    /// The robots.
    pub robots: Vec<VehicleSetup>,
    /// The safety filter, when enabled.
    pub safety: Option<SafetyFilter>,
    /// Errors are also summarised from this time on \[s\].
    pub settling_time: f64,
    /// Seed of the measurement noise.
    pub seed: u64,
    /// Verdict thresholds (position: per robot |P_i − P_i,d|; distance and bearing: the
    /// shape coordinates `D_i`, `Φ_i`).
    pub thresholds: Thresholds,
}

/// A fleet configuration that passed every check.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidFleet {
    config: FleetConfig,
    steps: usize,
    steps_per_control: usize,
    steps_per_sample: usize,
}

impl ValidFleet {
    /// The checked configuration.
    #[must_use]
    pub fn config(&self) -> &FleetConfig {
        &self.config
    }

    /// Integration steps.
    #[must_use]
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Rows the run records.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.steps / self.steps_per_sample + 1
    }
}

impl FleetConfig {
    /// Check every field once. Names are field paths (`robots[2].wheelbase`, `gains[3]`).
    pub fn validate(self) -> Result<ValidFleet, RobotError> {
        let (steps, nc, ns) = run_checks(
            [
                self.duration,
                self.step,
                self.control_period,
                self.sample_period,
            ],
            &self.law.gains(),
            &self.trajectory,
        )?;
        let n = self.robots.len();
        match &self.law {
            FleetLaw::Pair {
                distance, bearing, ..
            } => {
                if n != 2 {
                    return Err(RobotError::Invalid {
                        name: "robots".into(),
                        reason: format!("the pair law is for exactly two robots, got {n}"),
                    });
                }
                distance.validate("distance")?;
                bearing.validate("bearing")?;
            }
            FleetLaw::Shape { target, .. } => {
                if target.len() != n {
                    return Err(RobotError::Invalid {
                        name: "robots".into(),
                        reason: format!("{} offsets for {n} robots", target.len()),
                    });
                }
            }
        }
        finite("settling_time", self.settling_time)?;
        if !(0.0..=self.duration).contains(&self.settling_time) {
            return Err(RobotError::OutOfRange {
                name: "settling_time".into(),
                value: self.settling_time,
                accepted: format!("[0, duration = {}] s", self.duration),
            });
        }
        for (i, v) in self.robots.iter().enumerate() {
            let p = format!("robots[{i}]");
            match v {
                VehicleSetup::Differential(r) => check_robot(&p, r)?,
                VehicleSetup::Ackermann(r) => {
                    coordinate(&format!("{p}.point[0]"), r.point[0])?;
                    coordinate(&format!("{p}.point[1]"), r.point[1])?;
                    finite(&format!("{p}.heading"), r.heading)?;
                    positive(&format!("{p}.wheelbase"), r.wheelbase)?;
                    positive(&format!("{p}.point_offset"), r.point_offset)?;
                    positive(&format!("{p}.wheel_radius"), r.wheel_radius)?;
                    positive(&format!("{p}.voltage_limit"), r.voltage_limit)?;
                    positive(&format!("{p}.radius"), r.radius)?;
                    positive(&format!("{p}.max_steering_rate"), r.max_steering_rate)?;
                    let d = finite(&format!("{p}.max_steering_angle"), r.max_steering_angle)?;
                    if !(d > 0.0 && d < std::f64::consts::FRAC_PI_2) {
                        return Err(RobotError::OutOfRange {
                            name: format!("{p}.max_steering_angle"),
                            value: d,
                            accepted: "(0, pi/2) rad".into(),
                        });
                    }
                    for (w, s) in [("drive", &r.drive), ("steering", &r.steering)] {
                        if s.actual.is_unstable() || s.design.is_unstable() {
                            return Err(RobotError::Invalid {
                                name: format!("{p}.{w}"),
                                reason: "plants must be stable (T > 0)".into(),
                            });
                        }
                    }
                }
            }
            if finite(&format!("{p}.speed_noise"), noise(v))? < 0.0 {
                return Err(RobotError::OutOfRange {
                    name: format!("{p}.speed_noise"),
                    value: noise(v),
                    accepted: ">= 0 rad/s".into(),
                });
            }
        }
        // Bodies already overlapping cannot be kept apart: an infeasible start.
        let margin = self.safety.map_or(0.0, |s| s.margin());
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (self.robots[i].start_body(), self.robots[j].start_body());
                let d = (a[0] - b[0]).hypot(a[1] - b[1]);
                let need = self.robots[i].radius() + self.robots[j].radius() + margin;
                if d < need {
                    return Err(RobotError::Invalid {
                        name: "robots".into(),
                        reason: format!(
                            "{} and {} start with their bodies {d:.4} m apart, below the \
                             {need:.4} m they need (sum of radii{}): an infeasible start",
                            self.robots[i].name(),
                            self.robots[j].name(),
                            if margin > 0.0 {
                                " plus the safety margin"
                            } else {
                                ""
                            }
                        ),
                    });
                }
            }
        }
        Ok(ValidFleet {
            config: self,
            steps,
            steps_per_control: nc,
            steps_per_sample: ns,
        })
    }
}

fn noise(v: &VehicleSetup) -> f64 {
    match v {
        VehicleSetup::Differential(r) => r.speed_noise,
        VehicleSetup::Ackermann(r) => r.speed_noise,
    }
}

/// One robot in a recorded fleet sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FleetRobotSample {
    /// Point P x \[m\].
    pub x: f64,
    /// Point P y \[m\].
    pub y: f64,
    /// Heading \[rad\] (continuous).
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

/// One recorded row of a fleet run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FleetSample<'a> {
    /// Time \[s\].
    pub t: f64,
    /// Centroid of the points \[m\].
    pub centroid: [f64; 2],
    /// Desired centroid \[m\].
    pub centroid_d: [f64; 2],
    /// The robots, in configuration order.
    pub robots: &'a [FleetRobotSample],
}

/// Receives each recorded fleet row as it is produced.
pub trait FleetSink {
    /// Take one row.
    fn record(&mut self, sample: &FleetSample<'_>) -> Result<(), RobotError>;
}

impl FleetSink for super::Discard {
    fn record(&mut self, _: &FleetSample<'_>) -> Result<(), RobotError> {
        Ok(())
    }
}

/// Per-robot tracking of `|P_i − P_i,d|`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotStats {
    /// Name.
    pub name: String,
    /// `"differential"` or `"ackermann"`.
    pub kind: &'static str,
    /// RMS over the run \[m\].
    pub rms: f64,
    /// Max over the run \[m\].
    pub max_abs: f64,
    /// RMS after settling \[m\].
    pub rms_after_settling: f64,
    /// Max after settling \[m\].
    pub max_abs_after_settling: f64,
    /// Fraction of control updates with one of its limits active.
    pub saturation_fraction: f64,
}

/// Centroid errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CentroidErrors {
    /// x_C \[m\].
    pub xc: ErrorStats,
    /// y_C \[m\].
    pub yc: ErrorStats,
}

/// What a fleet run measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FleetSummary {
    /// `"pair"` or `"shape"`.
    pub formation: &'static str,
    /// Per robot.
    pub robots: Vec<RobotStats>,
    /// The centroid's errors.
    pub errors: CentroidErrors,
    /// Max |error| of the formation coordinates after settling (`x_C, y_C`, then `D_i, Φ_i`).
    pub coordinate_max_after_settling: Vec<f64>,
    /// Minimum distance between two body centres \[m\].
    pub min_distance_m: f64,
    /// When \[s\].
    pub min_distance_time_s: f64,
    /// The pair at the minimum distance.
    pub closest_pair: [String; 2],
    /// Minimum over pairs of (distance − sum of radii) \[m\]; negative is a collision.
    pub min_clearance_m: f64,
    /// Some pair of bodies overlapped.
    pub collision: bool,
    /// Fraction of control updates where the safety filter changed a velocity.
    pub safety_active_fraction: f64,
    /// Largest change it made, `sqrt(Σ|u_i − û_i|²)` \[m/s\].
    pub safety_max_correction_mps: f64,
    /// Fraction of control updates with some actuator limit active.
    pub saturation_fraction: f64,
    /// Fraction of control updates where some robot's references were scaled down.
    pub reference_scaled_fraction: f64,
    /// Settling time of the `_after_settling` statistics \[s\].
    pub settling_time_s: f64,
    /// The checks.
    pub checks: Vec<super::Check>,
    /// Every check passed.
    pub passed: bool,
    /// `"pass"` or `"fail"`.
    pub verdict: &'static str,
    /// Control updates.
    pub control_updates: usize,
    /// Integration steps.
    pub steps: usize,
}

struct Car {
    pose: CachedPose,
    l: f64,
    a: f64,
    b: f64,
    delta_max: f64,
    rate_step: f64,
    r: f64,
    drive: Wheel,
    steer: Wheel,
    v_limit: f64,
    noise: f64,
    saturated: bool,
}

impl Car {
    fn new(s: &AckermannSetup, step: f64, tc: f64) -> Result<Self, RobotError> {
        let (sn, cs) = s.heading.sin_cos();
        let a = s.point_offset;
        Ok(Self {
            pose: CachedPose::new(Pose {
                x: s.point[0] - a * cs,
                y: s.point[1] - a * sn,
                phi: s.heading,
            }),
            l: s.wheelbase,
            a,
            b: 0.5 * s.wheelbase,
            delta_max: s.max_steering_angle,
            rate_step: s.max_steering_rate * tc,
            r: s.wheel_radius,
            drive: Wheel::new(&s.drive, s.voltage_limit, step, tc)?,
            steer: Wheel::new(&s.steering, s.voltage_limit, step, tc)?,
            v_limit: s.voltage_limit,
            noise: s.speed_noise,
            saturated: false,
        })
    }

    fn point(&self) -> [f64; 2] {
        [
            self.pose.pose.x + self.a * self.pose.c,
            self.pose.pose.y + self.a * self.pose.s,
        ]
    }

    /// References from a point velocity; returns whether the speed was scaled.
    fn set_point_velocity(&mut self, u: [f64; 2], limit: bool) -> (bool, bool) {
        let (c, s) = (self.pose.c, self.pose.s);
        let v = c * u[0] + s * u[1];
        let lat = -s * u[0] + c * u[1];
        let kappa_max = self.delta_max.tan() / self.l;
        let kappa = if v.abs() > 1e-9 {
            lat / (self.a * v)
        } else if lat == 0.0 {
            0.0
        } else {
            lat.signum() * kappa_max
        };
        let mut delta = (self.l * kappa).atan();
        let angle_limited = delta.abs() > self.delta_max;
        delta = delta.clamp(-self.delta_max, self.delta_max);
        let prev = self.steer.reference;
        let rate_limited = (delta - prev).abs() > self.rate_step;
        self.steer.reference = prev + (delta - prev).clamp(-self.rate_step, self.rate_step);
        let mut wd = v / self.r;
        let f = wd.abs() * self.drive.inv_max_speed;
        let scaled = f > 1.0 && limit;
        if scaled {
            wd /= f;
        }
        self.drive.reference = wd;
        (scaled, angle_limited || rate_limited)
    }

    fn control(&mut self, mode: InnerLoop, rng: &mut SplitMix64, steering_limited: bool) {
        match mode {
            InnerLoop::Ideal => {
                self.drive.speed = self.drive.reference;
                self.steer.speed = self.steer.reference;
                self.saturated = steering_limited;
            }
            InnerLoop::Pi => {
                let nd = if self.noise > 0.0 {
                    self.noise * rng.normal()
                } else {
                    0.0
                };
                let ed = self.drive.reference - (self.drive.speed + nd);
                let es = self.steer.reference - self.steer.speed;
                let ud = self.drive.pi.compute(ed);
                let us = self.steer.pi.compute(es);
                let (ad, as_) = (
                    ud.clamp(-self.v_limit, self.v_limit),
                    us.clamp(-self.v_limit, self.v_limit),
                );
                self.drive.pi.commit(ed, ud, ad);
                self.steer.pi.commit(es, us, as_);
                self.drive.voltage = ad;
                self.steer.voltage = as_;
                self.saturated = steering_limited || ad != ud || as_ != us;
            }
        }
    }

    fn advance(&mut self, mode: InnerLoop, dt: f64) {
        let (w0, d0) = (self.drive.speed, self.steer.speed);
        if mode == InnerLoop::Pi {
            self.drive.speed = self.drive.plant.step(self.drive.voltage);
            // The steering stops at its mechanical limit.
            self.steer.speed = self
                .steer
                .plant
                .step(self.steer.voltage)
                .clamp(-self.delta_max, self.delta_max);
        }
        let v = 0.5 * self.r * (w0 + self.drive.speed);
        let w = v * (0.5 * (d0 + self.steer.speed)).tan() / self.l;
        self.pose.advance(v, w, dt);
    }

    fn sample(&self, d: [f64; 2]) -> FleetRobotSample {
        let p = self.point();
        let v = self.r * self.drive.speed;
        FleetRobotSample {
            x: p[0],
            y: p[1],
            phi: self.pose.pose.phi,
            v,
            w: v * self.steer.speed.tan() / self.l,
            x_d: d[0],
            y_d: d[1],
            refs: [self.drive.reference, self.steer.reference],
            outputs: [self.drive.speed, self.steer.speed],
            inputs: [self.drive.voltage, self.steer.voltage],
            saturated: self.saturated,
        }
    }
}

enum Vehicle {
    Diff(Robot),
    Car(Car),
}

impl Vehicle {
    fn point(&self) -> [f64; 2] {
        match self {
            Self::Diff(r) => {
                let (x, y) = r.point();
                [x, y]
            }
            Self::Car(c) => c.point(),
        }
    }

    fn body(&self, radius: f64) -> Body {
        let (pose, a, b) = match self {
            Self::Diff(r) => (&r.pose, r.drive.point_offset(), 0.0),
            Self::Car(c) => (&c.pose, c.a, c.b),
        };
        Body {
            center: [pose.pose.x + b * pose.c, pose.pose.y + b * pose.s],
            radius,
            map: body_map(pose.c, pose.s, a, b),
        }
    }

    fn step_control(&mut self, u: [f64; 2], mode: InnerLoop, rng: &mut SplitMix64) -> (bool, bool) {
        match self {
            Self::Diff(r) => {
                let scaled = r.set_references(u[0], u[1], mode == InnerLoop::Pi);
                r.control(mode, rng);
                (scaled, r.saturated)
            }
            Self::Car(c) => {
                let (scaled, steering) = c.set_point_velocity(u, mode == InnerLoop::Pi);
                c.control(mode, rng, steering);
                (scaled, c.saturated)
            }
        }
    }

    fn advance(&mut self, mode: InnerLoop, dt: f64) {
        match self {
            Self::Diff(r) => r.advance(mode, dt),
            Self::Car(c) => c.advance(mode, dt),
        }
    }

    fn sample(&self, d: [f64; 2]) -> FleetRobotSample {
        match self {
            Self::Diff(r) => {
                let s: RobotSample = r.sample();
                FleetRobotSample {
                    x: s.x,
                    y: s.y,
                    phi: s.phi,
                    v: s.v,
                    w: s.w,
                    x_d: d[0],
                    y_d: d[1],
                    refs: [s.wr_ref, s.wl_ref],
                    outputs: [s.wr, s.wl],
                    inputs: [s.ur, s.ul],
                    saturated: s.saturated,
                }
            }
            Self::Car(c) => c.sample(d),
        }
    }
}

/// The law's desired state at one time.
struct Desired {
    pd: Vec<f64>,
    pd_dot: Vec<f64>,
    points: Vec<[f64; 2]>,
    theta: f64,
}

impl Desired {
    fn new(n: usize) -> Self {
        Self {
            pd: vec![0.0; 2 * n],
            pd_dot: vec![0.0; 2 * n],
            points: vec![[0.0; 2]; n],
            theta: 0.0,
        }
    }

    fn update(&mut self, law: &FleetLaw, path: &PlanarPath, c: [f64; 2], v: [f64; 2], t: f64) {
        match law {
            FleetLaw::Pair {
                distance, bearing, ..
            } => {
                let (d, dd) = distance.eval(t);
                let (b, bd) = bearing.eval(t);
                self.pd.copy_from_slice(&[c[0], c[1], d, b]);
                self.pd_dot.copy_from_slice(&[v[0], v[1], dd, bd]);
                let q = points(&crate::FormationState {
                    xc: c[0],
                    yc: c[1],
                    distance: d,
                    bearing: b,
                });
                self.points[0] = [q[0], q[1]];
                self.points[1] = [q[2], q[3]];
            }
            FleetLaw::Shape { target, .. } => {
                let h = target.heading(v, path.accel(t), self.theta);
                self.theta = h.theta;
                target.desired(c, v, h, &mut self.pd, &mut self.pd_dot, &mut self.points);
            }
        }
    }
}

/// Run a fleet, streaming every recorded row to `sink`. Memory is fixed by the number of
/// robots, not by the run's length.
pub fn simulate_fleet(
    valid: &ValidFleet,
    sink: &mut (impl FleetSink + ?Sized),
    mut progress: impl FnMut(f64),
) -> Result<FleetSummary, RobotError> {
    let cfg = valid.config();
    let (steps, nc, ns) = (valid.steps, valid.steps_per_control, valid.steps_per_sample);
    let n = cfg.robots.len();
    let mut vehicles = cfg
        .robots
        .iter()
        .map(|v| match v {
            VehicleSetup::Differential(r) => {
                Robot::with_periods(r, cfg.step, cfg.control_period).map(Vehicle::Diff)
            }
            VehicleSetup::Ackermann(r) => {
                Car::new(r, cfg.step, cfg.control_period).map(Vehicle::Car)
            }
        })
        .collect::<Result<Vec<_>, _>>()?;
    let radii: Vec<f64> = cfg.robots.iter().map(VehicleSetup::radius).collect();
    let mut rng = SplitMix64::new(cfg.seed);
    let mut stepper = PathStepper::new(&cfg.trajectory, cfg.step);
    let mut want = Desired::new(n);
    // The initial heading of a path-oriented shape is the path's at t = 0 (or 0 at rest).
    want.theta = {
        let (_, v0) = cfg.trajectory.eval(0.0);
        if v0[0] == 0.0 && v0[1] == 0.0 {
            0.0
        } else {
            v0[1].atan2(v0[0])
        }
    };
    let m = 2 * n;
    let (mut q, mut p, mut e) = (vec![[0.0; 2]; n], vec![0.0; m], vec![0.0; m]);
    let mut u = vec![[0.0; 2]; n];
    let mut bodies: Vec<Body> = Vec::with_capacity(n);
    let mut ws = Workspace::default();
    let mut coord_acc = vec![Acc::default(); m];
    let mut robot_acc = vec![Acc::default(); n];
    let mut centroid_acc = [Acc::default(); 2];
    let mut robot_sat = vec![0usize; n];
    let (mut min_d2, mut min_t, mut pair, mut min_clear) =
        (f64::INFINITY, 0.0, (0usize, 1usize), f64::INFINITY);
    let (mut n_ctl, mut n_sat, mut n_scaled, mut n_safe) = (0usize, 0usize, 0usize, 0usize);
    let mut max_corr = 0.0f64;
    let mut rows = vec![FleetRobotSample::default(); n];
    let every = (steps / 100).max(1);

    let (mut control_tick, mut sample_tick, mut progress_tick) = (
        super::Every::new(nc),
        super::Every::new(ns),
        super::Every::new(every),
    );
    for step_n in 0..=steps {
        let t = step_n as f64 * cfg.step;
        let control = control_tick.hit();
        let sample = sample_tick.hit();
        if control || sample {
            let (c, v) = stepper.at(step_n as u64);
            want.update(&cfg.law, &cfg.trajectory, c, v, t);
            for (qi, veh) in q.iter_mut().zip(&vehicles) {
                *qi = veh.point();
            }
            if !q.iter().all(|x| x[0].is_finite() && x[1].is_finite()) {
                return Err(RobotError::Diverged {
                    time: t,
                    what: "a robot's position",
                });
            }
        }
        if control {
            match &cfg.law {
                FleetLaw::Pair { .. } => {
                    let g = geometry(&[q[0][0], q[0][1], q[1][0], q[1][1]]);
                    p.copy_from_slice(&[g.xc, g.yc, g.distance, g.bearing]);
                    let dsr = crate::FormationState {
                        xc: want.pd[0],
                        yc: want.pd[1],
                        distance: want.pd[2],
                        bearing: want.pd[3],
                    };
                    e.copy_from_slice(&tracking_error(&dsr, &g));
                }
                FleetLaw::Shape { .. } => {
                    shape::coordinates(&q, &mut p);
                    shape::error(&want.pd, &p, &mut e);
                }
            }
            if !e.iter().all(|x| x.is_finite()) {
                return Err(RobotError::Diverged {
                    time: t,
                    what: "the formation error",
                });
            }
            let settled = t >= cfg.settling_time;
            for (a, &x) in coord_acc.iter_mut().zip(&e) {
                a.add(x, settled);
            }
            centroid_acc[0].add(e[0], settled);
            centroid_acc[1].add(e[1], settled);
            for ((a, qi), di) in robot_acc.iter_mut().zip(&q).zip(&want.points) {
                a.add((qi[0] - di[0]).hypot(qi[1] - di[1]), settled);
            }
            bodies.clear();
            bodies.extend(vehicles.iter().zip(&radii).map(|(v, &r)| v.body(r)));
            for i in 0..n {
                for j in i + 1..n {
                    let (bi, bj) = (&bodies[i].center, &bodies[j].center);
                    let d2 = (bi[0] - bj[0]).powi(2) + (bi[1] - bj[1]).powi(2);
                    if d2 < min_d2 {
                        (min_d2, min_t, pair) = (d2, t, (i, j));
                    }
                    min_clear = min_clear.min(d2.sqrt() - radii[i] - radii[j]);
                }
            }
            if step_n < steps {
                match &cfg.law {
                    FleetLaw::Pair { gains, .. } => {
                        let qd = control_law(
                            &[q[0][0], q[0][1], q[1][0], q[1][1]],
                            &[e[0], e[1], e[2], e[3]],
                            &[
                                want.pd_dot[0],
                                want.pd_dot[1],
                                want.pd_dot[2],
                                want.pd_dot[3],
                            ],
                            gains,
                        );
                        u[0] = [qd[0], qd[1]];
                        u[1] = [qd[2], qd[3]];
                    }
                    FleetLaw::Shape { gains, .. } => {
                        shape::shape_law(&q, &e, &want.pd_dot, gains, &mut u);
                    }
                }
                if let Some(f) = &cfg.safety {
                    let corr = f.apply(&bodies, &mut u, &mut ws);
                    n_safe += usize::from(corr.active);
                    max_corr = max_corr.max(corr.norm);
                }
                let (mut scaled, mut sat) = (false, false);
                for (i, veh) in vehicles.iter_mut().enumerate() {
                    let (sc, st) = veh.step_control(u[i], cfg.inner_loop, &mut rng);
                    scaled |= sc;
                    sat |= st;
                    robot_sat[i] += usize::from(st);
                }
                n_ctl += 1;
                n_sat += usize::from(sat);
                n_scaled += usize::from(scaled);
            }
        }
        if sample {
            let (mut cx, mut cy, mut dx, mut dy) = (0.0, 0.0, 0.0, 0.0);
            for ((row, veh), d) in rows.iter_mut().zip(&vehicles).zip(&want.points) {
                *row = veh.sample(*d);
                cx += row.x / n as f64;
                cy += row.y / n as f64;
                dx += d[0] / n as f64;
                dy += d[1] / n as f64;
            }
            sink.record(&FleetSample {
                t,
                centroid: [cx, cy],
                centroid_d: [dx, dy],
                robots: &rows,
            })?;
        }
        if step_n == steps {
            break;
        }
        for veh in &mut vehicles {
            veh.advance(cfg.inner_loop, cfg.step);
        }
        if progress_tick.hit() {
            progress(t);
        }
    }
    progress(cfg.duration);

    let per = |k: usize| k as f64 / n_ctl.max(1) as f64;
    let robots: Vec<RobotStats> = cfg
        .robots
        .iter()
        .zip(&robot_acc)
        .zip(&robot_sat)
        .map(|((r, a), &s)| {
            let st = a.stats();
            RobotStats {
                name: r.name().to_string(),
                kind: r.kind(),
                rms: st.rms,
                max_abs: st.max_abs,
                rms_after_settling: st.rms_after_settling,
                max_abs_after_settling: st.max_abs_after_settling,
                saturation_fraction: per(s),
            }
        })
        .collect();
    let coordinate_max_after_settling: Vec<f64> = coord_acc
        .iter()
        .map(|a| a.stats().max_abs_after_settling)
        .collect();
    let collision = min_clear < 0.0;
    let mut checks = vec![super::Check {
        name: "no collision (min clearance between bodies > 0) [m]".into(),
        value: min_clear,
        limit: 0.0,
        pass: !collision,
    }];
    let th = &cfg.thresholds;
    let mut lim = |name: &str, value: f64, limit: Option<f64>| {
        if let Some(limit) = limit {
            checks.push(super::Check {
                name: name.to_string(),
                value,
                limit,
                pass: value <= limit,
            });
        }
    };
    let worst_robot = robots
        .iter()
        .map(|r| r.max_abs_after_settling)
        .fold(0.0, f64::max);
    lim(
        "max |P_i - P_i,d| after settling, every robot [m]",
        worst_robot,
        th.max_position_error,
    );
    let worst = |parity: usize| {
        coordinate_max_after_settling
            .iter()
            .enumerate()
            .filter(|(j, _)| *j >= 2 && j % 2 == parity)
            .map(|(_, v)| *v)
            .fold(0.0, f64::max)
    };
    lim(
        "max |e_D| after settling [m]",
        worst(0),
        th.max_distance_error,
    );
    lim(
        "max |e_Phi| after settling [rad]",
        worst(1),
        th.max_bearing_error,
    );
    lim(
        "saturation fraction",
        per(n_sat),
        th.max_saturation_fraction,
    );
    let passed = checks.iter().all(|c| c.pass);
    Ok(FleetSummary {
        formation: match cfg.law {
            FleetLaw::Pair { .. } => "pair",
            FleetLaw::Shape { .. } => "shape",
        },
        robots,
        errors: CentroidErrors {
            xc: centroid_acc[0].stats(),
            yc: centroid_acc[1].stats(),
        },
        coordinate_max_after_settling,
        min_distance_m: min_d2.sqrt(),
        min_distance_time_s: min_t,
        closest_pair: [
            cfg.robots[pair.0].name().to_string(),
            cfg.robots[pair.1].name().to_string(),
        ],
        min_clearance_m: min_clear,
        collision,
        safety_active_fraction: per(n_safe),
        safety_max_correction_mps: max_corr,
        saturation_fraction: per(n_sat),
        reference_scaled_fraction: per(n_scaled),
        settling_time_s: cfg.settling_time,
        checks,
        passed,
        verdict: if passed { "pass" } else { "fail" },
        control_updates: n_ctl,
        steps,
    })
}
