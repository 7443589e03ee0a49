//! The robot kinds of a formation: their setups (what a scenario gives) and their
//! [`Kinematics`] (what the [`crate::controller::FormationController`] knows of each robot:
//! where its point P and its body are, how a velocity of P becomes a command, and what its
//! actuators can reach).
//!
//! Every kind is controlled at a point P ahead of its *kinematic centre* (the pose its
//! odometry reports): the wheel-axle midpoint of a differential robot, the rear-axle
//! midpoint of a car-like or tricycle robot. With heading `t = (cos φ, sin φ)` and normal
//! `n = (−sin φ, cos φ)`, P moves at `Ṗ = v t + a ω n` (eq. (1) of the paper for every kind),
//! so a command for P is the body twist `v = t·Ṗ`, `ω = (n·Ṗ)/a` at the kinematic centre,
//! the message a ROS 2 base controller takes (`geometry_msgs/Twist`).
//!
//! * **Differential** (the paper's): wheel speeds `ω_{R,L} = (v ± l ω)/r`, each within its
//!   reachable `|k| V_max`.
//! * **Ackermann** (bicycle model, rear-wheel drive): curvature `κ = ω/v = tan δ / L`, the
//!   steering angle `|δ| ≤ δ_max`, moving at most `δ̇_max` per second; rear wheel
//!   `ω_d = v / r`.
//! * **Tricycle** (one steered, driven front wheel at distance `L` ahead of the rear axle):
//!   the same curvature `κ = tan δ / L`, but the front wheel drives, so `v = r ω_d cos δ` and
//!   `ω = r ω_d sin δ / L`.
//!
//! A body is a disc: centred on the axle (differential) or mid-wheelbase (the steered kinds).

use tandem_pi::PiGains;
use tandem_plant::Fopdt;

use crate::kinematics::{CachedPose, DiffDrive, Pose};

/// One actuator: the plant its PI was designed on, the plant simulated and the PI gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSetup {
    /// Plant the controller was designed on (also sets the reachable speed `|k| V_max`).
    pub design: Fopdt,
    /// Plant simulated (differs from `design` for a plant-mismatch study).
    pub actual: Fopdt,
    /// PI gains.
    pub gains: PiGains,
    /// Anti-windup of this actuator's PI.
    pub anti_windup: tandem_pi::AntiWindup,
}

/// A differential-drive robot (the paper's).
#[derive(Debug, Clone, PartialEq)]
pub struct DifferentialSetup {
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

/// A robot with one steered axle: car-like (Ackermann, rear drive) or tricycle (front
/// drive), as [`RobotSetup`] says.
#[derive(Debug, Clone, PartialEq)]
pub struct SteeredSetup {
    /// Name.
    pub name: String,
    /// Initial position of the point P \[m\].
    pub point: [f64; 2],
    /// Initial heading \[rad\].
    pub heading: f64,
    /// Wheelbase `L` \[m\], > 0: rear axle to the steered axle (or the front wheel).
    pub wheelbase: f64,
    /// Distance of P ahead of the rear axle `a` \[m\], > 0.
    pub point_offset: f64,
    /// Steering angle limit \[rad\], in (0, π/2).
    pub max_steering_angle: f64,
    /// Steering rate limit \[rad/s\], > 0.
    pub max_steering_rate: f64,
    /// Radius of the driven wheel \[m\], > 0 (rear for Ackermann, front for a tricycle).
    pub wheel_radius: f64,
    /// Voltage limit of both actuators \[V\].
    pub voltage_limit: f64,
    /// Body disc radius \[m\], centred mid-wheelbase.
    pub radius: f64,
    /// Traction: voltage → driven-wheel speed \[rad/s\], and its PI.
    pub drive: WheelSetup,
    /// Steering servo: voltage → steering angle \[rad\], and its PI.
    pub steering: WheelSetup,
    /// White noise on the measured driven-wheel speed \[rad/s\].
    pub speed_noise: f64,
}

/// One robot of a formation, by kind.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotSetup {
    /// A differential-drive robot (the paper's).
    Differential(DifferentialSetup),
    /// A car-like robot: bicycle model, rear-wheel drive, front steering.
    Ackermann(SteeredSetup),
    /// A tricycle: one steered and driven front wheel.
    Tricycle(SteeredSetup),
}

/// The robot kinds' names, as in scenario files and reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Differential drive.
    Differential,
    /// Car-like.
    Ackermann,
    /// Tricycle.
    Tricycle,
}

impl Kind {
    /// `"differential"`, `"ackermann"` or `"tricycle"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Differential => "differential",
            Self::Ackermann => "ackermann",
            Self::Tricycle => "tricycle",
        }
    }
}

impl RobotSetup {
    /// The robot's name.
    #[must_use]
    pub fn name(&self) -> &str {
        match self {
            Self::Differential(r) => &r.name,
            Self::Ackermann(r) | Self::Tricycle(r) => &r.name,
        }
    }

    /// The kind.
    #[must_use]
    pub fn kind(&self) -> Kind {
        match self {
            Self::Differential(_) => Kind::Differential,
            Self::Ackermann(_) => Kind::Ackermann,
            Self::Tricycle(_) => Kind::Tricycle,
        }
    }

    /// Body radius \[m\].
    #[inline]
    #[must_use]
    pub fn radius(&self) -> f64 {
        match self {
            Self::Differential(r) => r.radius,
            Self::Ackermann(r) | Self::Tricycle(r) => r.radius,
        }
    }

    /// Initial point P \[m\] and heading \[rad\].
    #[must_use]
    pub fn start(&self) -> ([f64; 2], f64) {
        match self {
            Self::Differential(r) => (r.point, r.heading),
            Self::Ackermann(r) | Self::Tricycle(r) => (r.point, r.heading),
        }
    }

    /// White noise on the measured speeds \[rad/s\].
    #[must_use]
    pub fn speed_noise(&self) -> f64 {
        match self {
            Self::Differential(r) => r.speed_noise,
            Self::Ackermann(r) | Self::Tricycle(r) => r.speed_noise,
        }
    }

    /// Voltage limit \[V\].
    #[inline]
    #[must_use]
    pub fn voltage_limit(&self) -> f64 {
        match self {
            Self::Differential(r) => r.voltage_limit,
            Self::Ackermann(r) | Self::Tricycle(r) => r.voltage_limit,
        }
    }

    /// Every actuator, in order: right then left wheel, or drive then steering.
    #[must_use]
    pub fn actuators(&self) -> [&WheelSetup; 2] {
        match self {
            Self::Differential(r) => [&r.right, &r.left],
            Self::Ackermann(r) | Self::Tricycle(r) => [&r.drive, &r.steering],
        }
    }

    /// Every actuator, mutably (a Monte Carlo run swaps the simulated plants).
    pub fn actuators_mut(&mut self) -> [&mut WheelSetup; 2] {
        match self {
            Self::Differential(r) => [&mut r.right, &mut r.left],
            Self::Ackermann(r) | Self::Tricycle(r) => [&mut r.drive, &mut r.steering],
        }
    }

    /// The controller's model of this robot at control period `control_period` \[s\].
    #[must_use]
    pub fn kinematics(&self, control_period: f64) -> Kinematics {
        match self {
            Self::Differential(r) => Kinematics::Differential(DiffModel {
                drive: r.drive,
                max_wheel: [
                    max_speed(&r.right, r.voltage_limit),
                    max_speed(&r.left, r.voltage_limit),
                ],
            }),
            Self::Ackermann(r) => Kinematics::Steered(SteeredModel::new(r, false, control_period)),
            Self::Tricycle(r) => Kinematics::Steered(SteeredModel::new(r, true, control_period)),
        }
    }

    /// The pose of the kinematic centre at the start.
    #[must_use]
    pub fn start_pose(&self) -> Pose {
        let (p, heading) = self.start();
        self.kinematics(1.0).pose_from_point(p, heading)
    }
}

/// What a robot's actuators reach, as bounds on the body twist of its kinematic centre
/// (see [`RobotSetup::twist_reach`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwistReach {
    /// Largest `|v|` \[m/s\] over every reachable twist.
    pub max_speed: f64,
    /// Largest `|ω|` \[rad/s\] over every reachable twist.
    pub max_yaw_rate: f64,
    /// A steered robot's steering angle limit `δ_max` \[rad\]; `None` for a differential one.
    pub max_steering_angle: Option<f64>,
}

/// A body twist turned into one the actuators reach ([`RobotSetup::clamp_twist`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClampedTwist {
    /// Speed of the kinematic centre \[m/s\].
    pub v: f64,
    /// Yaw rate \[rad/s\].
    pub w: f64,
    /// The twist asked for was out of reach (or not finite) and was changed.
    pub clamped: bool,
}

impl RobotSetup {
    /// The bounds of the body twists the actuators reach in steady state (each actuator at
    /// `|k| V_max`):
    ///
    /// * differential: `|v| ≤ r (W_R + W_L) / 2`, `|ω| ≤ r (W_R + W_L) / (2 l)`;
    /// * Ackermann: `|v| ≤ r W`, `|ω| ≤ r W tan δ_max / L`;
    /// * tricycle: `|v| ≤ r W`, `|ω| ≤ r W sin δ_max / L`.
    #[must_use]
    pub fn twist_reach(&self) -> TwistReach {
        match self {
            Self::Differential(r) => {
                let rad = r.drive.wheel_radius();
                let sum =
                    max_speed(&r.right, r.voltage_limit) + max_speed(&r.left, r.voltage_limit);
                TwistReach {
                    max_speed: 0.5 * rad * sum,
                    max_yaw_rate: 0.5 * rad * sum / r.drive.half_track(),
                    max_steering_angle: None,
                }
            }
            Self::Ackermann(r) | Self::Tricycle(r) => {
                let v = r.wheel_radius * max_speed(&r.drive, r.voltage_limit);
                let turn = if matches!(self, Self::Ackermann(_)) {
                    r.max_steering_angle.tan()
                } else {
                    r.max_steering_angle.sin()
                };
                TwistReach {
                    max_speed: v,
                    max_yaw_rate: v * turn / r.wheelbase,
                    max_steering_angle: Some(r.max_steering_angle),
                }
            }
        }
    }

    /// The twist nearest `(v, ω)` that the actuators reach in steady state, by the rules of
    /// the actuator models ([`crate::actuator`]): a differential robot's wheel speeds are
    /// scaled together (the curvature `ω/v` is kept); a steered robot's curvature is clamped
    /// to `tan δ_max / L` and its speed to the driven wheel's (at that steering angle for a
    /// front drive), so a turn on the spot becomes a stop. Safe for any input: huge values
    /// do not overflow, and a non-finite one gives a stop, both marked `clamped`.
    #[must_use]
    pub fn clamp_twist(&self, v: f64, w: f64) -> ClampedTwist {
        if !(v.is_finite() && w.is_finite()) {
            return ClampedTwist {
                v: 0.0,
                w: 0.0,
                clamped: true,
            };
        }
        match self {
            Self::Differential(r) => {
                let m = v.abs().max(w.abs());
                if m == 0.0 {
                    return ClampedTwist {
                        v,
                        w,
                        clamped: false,
                    };
                }
                // The direction (v, ω)/m, then the largest multiple of it both wheels reach:
                // no intermediate value overflows however large v or ω are.
                let (vn, wn) = (v / m, w / m);
                let (wr, wl) = r.drive.wheel_speeds(vn, wn);
                let f = (wr.abs() / max_speed(&r.right, r.voltage_limit))
                    .max(wl.abs() / max_speed(&r.left, r.voltage_limit));
                let k = 1.0 / f;
                if m > k {
                    ClampedTwist {
                        v: vn * k,
                        w: wn * k,
                        clamped: true,
                    }
                } else {
                    ClampedTwist {
                        v,
                        w,
                        clamped: false,
                    }
                }
            }
            Self::Ackermann(r) | Self::Tricycle(r) => {
                let front = matches!(self, Self::Tricycle(_));
                let vmax = r.wheel_radius * max_speed(&r.drive, r.voltage_limit);
                if v == 0.0 {
                    return ClampedTwist {
                        v: 0.0,
                        w: 0.0,
                        clamped: w != 0.0,
                    };
                }
                // atan of ±inf is ±π/2: a huge curvature is clamped like any other.
                let asked = (r.wheelbase * w / v).atan();
                let delta = asked.clamp(-r.max_steering_angle, r.max_steering_angle);
                let vlim = if front { vmax * delta.cos() } else { vmax };
                let v2 = v.clamp(-vlim, vlim);
                let w2 = if delta == asked && v2 == v {
                    w
                } else {
                    v2 * delta.tan() / r.wheelbase
                };
                ClampedTwist {
                    v: v2,
                    w: w2,
                    clamped: delta != asked || v2 != v,
                }
            }
        }
    }

    /// A steered robot's body twist `(v, ω)` for a rear-axle speed \[m/s\] and a steering
    /// angle \[rad\] (as `ackermann_msgs/msg/AckermannDrive` gives them): `ω = v tan δ / L`
    /// for both steered kinds. `None` for a differential robot.
    #[must_use]
    pub fn twist_of_steering(&self, speed: f64, steering_angle: f64) -> Option<(f64, f64)> {
        match self {
            Self::Differential(_) => None,
            Self::Ackermann(r) | Self::Tricycle(r) => {
                Some((speed, speed * steering_angle.tan() / r.wheelbase))
            }
        }
    }

    /// The inverse of [`twist_of_steering`](Self::twist_of_steering): the rear-axle speed
    /// and the steering angle \[rad\] of a body twist, the angle clamped to `±δ_max`; at
    /// rest a turn steers to `±δ_max` and no turn steers straight. `None` for a differential
    /// robot.
    #[must_use]
    pub fn steering_of_twist(&self, v: f64, w: f64) -> Option<(f64, f64)> {
        match self {
            Self::Differential(_) => None,
            Self::Ackermann(r) | Self::Tricycle(r) => {
                let m = r.max_steering_angle;
                let delta = if v.abs() > 1e-9 {
                    (r.wheelbase * w / v).atan()
                } else if w == 0.0 {
                    0.0
                } else {
                    w.signum() * m
                };
                Some((v, delta.clamp(-m, m)))
            }
        }
    }
}

/// The reachable steady-state speed of an actuator, `|k| V_max`.
fn max_speed(w: &WheelSetup, voltage_limit: f64) -> f64 {
    w.design.k().abs() * voltage_limit
}

/// The controller's model of a differential robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffModel {
    /// Geometry.
    pub drive: DiffDrive,
    /// Reachable wheel speeds (right, left) \[rad/s\].
    pub max_wheel: [f64; 2],
}

/// The controller's model of a steered robot (Ackermann or tricycle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeredModel {
    /// The front wheel drives (tricycle) rather than the rear axle (Ackermann).
    pub front_drive: bool,
    /// `a`: P ahead of the rear axle \[m\].
    pub a: f64,
    /// `L` \[m\].
    pub wheelbase: f64,
    /// `δ_max` \[rad\].
    pub max_angle: f64,
    /// Largest change of the steering reference per control period \[rad\].
    pub rate_step: f64,
    /// Driven-wheel radius \[m\].
    pub wheel_radius: f64,
    /// Reachable driven-wheel speed \[rad/s\].
    pub max_drive: f64,
}

impl SteeredModel {
    /// The model of `s` with the drive on the front wheel (tricycle) or the rear axle.
    #[must_use]
    pub fn new(s: &SteeredSetup, front_drive: bool, control_period: f64) -> Self {
        Self {
            front_drive,
            a: s.point_offset,
            wheelbase: s.wheelbase,
            max_angle: s.max_steering_angle,
            rate_step: s.max_steering_rate * control_period,
            wheel_radius: s.wheel_radius,
            max_drive: max_speed(&s.drive, s.voltage_limit),
        }
    }

    /// The steering angle a body twist `(v, ω)` at the rear axle asks for: the curvature
    /// `κ = ω/v` turned into `δ = atan(L κ)`, clamped to `±δ_max` (the largest reachable
    /// curvature); at rest (`|v| ≤ 1e-9`) a turn steers towards `±δ_max` and no turn keeps
    /// `prev`. Returns the angle and whether the clamp was active.
    #[inline]
    #[must_use]
    pub fn target(&self, v: f64, w: f64, prev: f64) -> (f64, bool) {
        let target = if v.abs() > 1e-9 {
            (self.wheelbase * w / v).atan()
        } else if w == 0.0 {
            prev
        } else {
            w.signum() * self.max_angle
        };
        (
            target.clamp(-self.max_angle, self.max_angle),
            target.abs() > self.max_angle,
        )
    }

    /// The next steering reference from `prev` towards `target`: at most `rate_step` away.
    /// Returns it and whether the rate limit was active.
    #[inline]
    #[must_use]
    pub fn rate_limit(&self, prev: f64, target: f64) -> (f64, bool) {
        let d = target - prev;
        (
            prev + d.clamp(-self.rate_step, self.rate_step),
            d.abs() > self.rate_step,
        )
    }

    /// The driven-wheel speed reference for a rear-axle speed `v` at steering `delta`
    /// (`v / r`, or `v / (r cos δ)` for a front drive), scaled down to the reachable speed
    /// when `limit_speed` (the curvature is kept). Returns it and whether it was scaled.
    #[inline]
    #[must_use]
    pub fn drive(&self, v: f64, delta: f64, limit_speed: bool) -> (f64, bool) {
        let mut drive = if self.front_drive {
            v / (self.wheel_radius * delta.cos())
        } else {
            v / self.wheel_radius
        };
        let f = drive.abs() / self.max_drive;
        let scaled = f > 1.0 && limit_speed;
        if scaled {
            drive /= f;
        }
        (drive, scaled)
    }

    /// The steering and drive references the actuators will set at their next control
    /// update for a body twist `(v, ω)`, from the steering reference `prev` \[rad\]:
    /// [`SteeredModel::target`], then [`SteeredModel::rate_limit`], then
    /// [`SteeredModel::drive`].
    #[inline]
    #[must_use]
    pub fn steer(&self, v: f64, w: f64, prev: f64, limit_speed: bool) -> Steer {
        let (target, angle_limited) = self.target(v, w, prev);
        let (delta, rate_limited) = self.rate_limit(prev, target);
        let (drive, scaled) = self.drive(v, delta, limit_speed);
        Steer {
            delta,
            drive,
            limited: angle_limited || rate_limited,
            scaled,
        }
    }

    /// The body twist `(v, ω)` at the rear axle that a driven-wheel speed and a steering
    /// angle give.
    #[inline]
    #[must_use]
    pub fn twist(&self, drive: f64, delta: f64) -> (f64, f64) {
        let vf = self.wheel_radius * drive;
        if self.front_drive {
            let (s, c) = delta.sin_cos();
            (vf * c, vf * s / self.wheelbase)
        } else {
            (vf, vf * delta.tan() / self.wheelbase)
        }
    }

    /// The steering range of the next reference \[rad\]: within `±δ_max` and `rate_step` of
    /// `prev`.
    #[must_use]
    pub fn steering_range(&self, prev: f64) -> (f64, f64) {
        (
            (prev - self.rate_step).max(-self.max_angle),
            (prev + self.rate_step).min(self.max_angle),
        )
    }
}

/// References of a steered robot's two actuators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Steer {
    /// Steering reference \[rad\].
    pub delta: f64,
    /// Driven-wheel speed reference \[rad/s\].
    pub drive: f64,
    /// The steering angle or rate limit was active.
    pub limited: bool,
    /// The drive speed was scaled down to the reachable speed.
    pub scaled: bool,
}

/// What the controller knows of one robot (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kinematics {
    /// A differential robot.
    Differential(DiffModel),
    /// A steered robot.
    Steered(SteeredModel),
}

/// A convex polygon of point velocities `{u : g_k · u ≥ b_k}` \[m/s\], at most 8 sides.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reach {
    /// The rows `(g_x, g_y, b)`.
    pub rows: [[f64; 3]; 8],
    /// Rows in use.
    pub len: usize,
}

impl Reach {
    fn push(&mut self, g: [f64; 2], b: f64) {
        self.rows[self.len] = [g[0], g[1], b];
        self.len += 1;
    }

    /// `u` satisfies every row up to `tol` \[m/s\] (rows are scaled to unit `|g|`).
    #[inline]
    #[must_use]
    pub fn contains(&self, u: [f64; 2], tol: f64) -> bool {
        self.rows[..self.len]
            .iter()
            .all(|r| r[0] * u[0] + r[1] * u[1] - r[2] >= -tol)
    }
}

impl Kinematics {
    /// Offset `a` of P ahead of the kinematic centre \[m\].
    #[inline]
    #[must_use]
    pub fn point_offset(&self) -> f64 {
        match self {
            Self::Differential(d) => d.drive.point_offset(),
            Self::Steered(s) => s.a,
        }
    }

    /// Offset of the body centre ahead of the kinematic centre \[m\].
    #[inline]
    #[must_use]
    pub fn body_offset(&self) -> f64 {
        match self {
            Self::Differential(_) => 0.0,
            Self::Steered(s) => 0.5 * s.wheelbase,
        }
    }

    /// The point P of a pose \[m\].
    #[inline]
    #[must_use]
    pub fn point(&self, p: &CachedPose) -> [f64; 2] {
        let a = self.point_offset();
        [p.pose.x + a * p.c, p.pose.y + a * p.s]
    }

    /// The body centre of a pose \[m\].
    #[inline]
    #[must_use]
    pub fn body(&self, p: &CachedPose) -> [f64; 2] {
        let b = self.body_offset();
        [p.pose.x + b * p.c, p.pose.y + b * p.s]
    }

    /// The kinematic centre's pose for P at `p` with heading `phi`.
    #[must_use]
    pub fn pose_from_point(&self, p: [f64; 2], phi: f64) -> Pose {
        match self {
            Self::Differential(d) => d.drive.pose_from_point(p[0], p[1], phi),
            Self::Steered(s) => {
                let (sn, cs) = phi.sin_cos();
                Pose {
                    x: p[0] - s.a * cs,
                    y: p[1] - s.a * sn,
                    phi,
                }
            }
        }
    }

    /// The body twist `(v, ω)` that moves P at `u`: `v = t·u`, `ω = (n·u)/a`.
    #[inline]
    #[must_use]
    pub fn inverse(&self, p: &CachedPose, u: [f64; 2]) -> (f64, f64) {
        match self {
            Self::Differential(d) => d.drive.inverse_sc(p.s, p.c, u[0], u[1]),
            Self::Steered(s) => (p.c * u[0] + p.s * u[1], (p.c * u[1] - p.s * u[0]) / s.a),
        }
    }

    /// The velocity of P for a body twist: `Ṗ = v t + a ω n`.
    #[inline]
    #[must_use]
    pub fn forward(&self, p: &CachedPose, v: f64, w: f64) -> [f64; 2] {
        let aw = self.point_offset() * w;
        [v * p.c - aw * p.s, v * p.s + aw * p.c]
    }

    /// The actuator signals of a body twist `(v, ω)` for a record: a differential robot's
    /// wheel speeds `(ω_R, ω_L)`; a steered robot's driven-wheel speed and steering angle,
    /// `delta` when given (the commanded steering) or `atan(L ω / v)`.
    #[must_use]
    pub fn signals(&self, v: f64, w: f64, delta: Option<f64>) -> [f64; 2] {
        match self {
            Self::Differential(d) => {
                let (wr, wl) = d.drive.wheel_speeds(v, w);
                [wr, wl]
            }
            Self::Steered(s) => {
                let delta = delta.unwrap_or_else(|| {
                    if v.abs() > 1e-9 {
                        (s.wheelbase * w / v).atan()
                    } else {
                        0.0
                    }
                });
                let drive = if s.front_drive {
                    v / (s.wheel_radius * delta.cos())
                } else {
                    v / s.wheel_radius
                };
                [drive, delta]
            }
        }
    }

    /// Largest speed of P its actuators reach, `max |u|` over [`Kinematics::reach`] \[m/s\]
    /// (for any steering state).
    #[must_use]
    pub fn max_speed(&self) -> f64 {
        match self {
            Self::Differential(d) => {
                let (r, l, a) = (
                    d.drive.wheel_radius(),
                    d.drive.half_track(),
                    d.drive.point_offset(),
                );
                let (wr, wl) = (r * d.max_wheel[0], r * d.max_wheel[1]);
                // Vertices of the diamond |u_t ± (l/a) u_n| <= r W.
                let mut m: f64 = 0.0;
                for (sr, sl) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                    let ut = 0.5 * (sr * wr + sl * wl);
                    let un = 0.5 * (a / l) * (sr * wr - sl * wl);
                    m = m.max(ut.hypot(un));
                }
                m
            }
            Self::Steered(s) => {
                // |u_t| <= v_max (rear drive) and |u_n| = a |κ| |u_t| with |κ| <= tan δ_max / L;
                // a front drive reaches v = r W cos δ at the same curvature.
                let (sn, cs) = s.max_angle.sin_cos();
                let vmax = s.wheel_radius * s.max_drive;
                if s.front_drive {
                    // |u|² = (vf cos δ)² + (a vf sin δ / L)², largest at δ = 0 or δ_max.
                    vmax * (cs * cs + (s.a * sn / s.wheelbase).powi(2)).sqrt().max(1.0)
                } else {
                    vmax * (1.0 + (s.a * sn / (cs * s.wheelbase)).powi(2)).sqrt()
                }
            }
        }
    }

    /// Turn a point velocity `u` into what the actuators will realise, by the same rule as
    /// the actuator models: a differential robot's wheel speeds are scaled together (the
    /// direction of `u` is kept); a steered robot's curvature is clamped and rate-limited
    /// from `steer_prev` and its speed scaled. Returns the realised `u` \[m/s\].
    #[inline]
    #[must_use]
    pub fn realise(&self, p: &CachedPose, u: [f64; 2], steer_prev: f64) -> [f64; 2] {
        let (v, w) = self.inverse(p, u);
        match self {
            Self::Differential(d) => {
                let (wr, wl) = d.drive.wheel_speeds(v, w);
                let f = (wr.abs() / d.max_wheel[0]).max(wl.abs() / d.max_wheel[1]);
                if f > 1.0 {
                    [u[0] / f, u[1] / f]
                } else {
                    u
                }
            }
            Self::Steered(s) => {
                let st = s.steer(v, w, steer_prev, true);
                let (v, w) = s.twist(st.drive, st.delta);
                self.forward(p, v, w)
            }
        }
    }

    /// The point velocities the actuators can realise in the next control period, as a
    /// convex polygon in the world frame (see [`Reach`]):
    ///
    /// * differential: `|u_t ± (l/a) u_n| ≤ r W_{R,L}` (the wheel-speed diamond, exact);
    /// * steered: the curvature wedge `κ_lo ≤ u_n / (a u_t) ≤ κ_hi` of the steering range
    ///   reachable from `steer_prev`, on the side of `forward` (moving forwards or
    ///   backwards), and the speed: `|u_t| ≤ r W` (rear drive), or chords inscribed in the
    ///   ellipse `u_t² + (L u_n / a)² ≤ (r W)²` (front drive).
    ///
    /// `u = 0` is always inside.
    #[must_use]
    pub fn reach(&self, p: &CachedPose, steer_prev: f64, forward: bool) -> Reach {
        let t = [p.c, p.s];
        let n = [-p.s, p.c];
        let comb = |x: f64, y: f64| [x * t[0] + y * n[0], x * t[1] + y * n[1]];
        let mut r = Reach::default();
        match self {
            Self::Differential(d) => {
                let (rr, l, a) = (
                    d.drive.wheel_radius(),
                    d.drive.half_track(),
                    d.drive.point_offset(),
                );
                for (k, sign) in [(0usize, 1.0), (1, -1.0)] {
                    // ω_R: u_t + (l/a) u_n; ω_L: u_t − (l/a) u_n.
                    let g = comb(1.0, sign * l / a);
                    let norm = (g[0] * g[0] + g[1] * g[1]).sqrt();
                    let lim = rr * d.max_wheel[k] / norm;
                    let g = [g[0] / norm, g[1] / norm];
                    r.push([-g[0], -g[1]], -lim);
                    r.push(g, -lim);
                }
            }
            Self::Steered(s) => {
                let sigma = if forward { 1.0 } else { -1.0 };
                let (lo, hi) = s.steering_range(steer_prev);
                let (klo, khi) = (lo.tan() / s.wheelbase, hi.tan() / s.wheelbase);
                let unit = |g: [f64; 2]| {
                    let m = (g[0] * g[0] + g[1] * g[1]).sqrt();
                    [g[0] / m, g[1] / m]
                };
                // σ (u_n − a κ_lo u_t) ≥ 0 and σ (a κ_hi u_t − u_n) ≥ 0.
                r.push(unit(comb(-sigma * s.a * klo, sigma)), 0.0);
                r.push(unit(comb(sigma * s.a * khi, -sigma)), 0.0);
                let vmax = s.wheel_radius * s.max_drive;
                if s.front_drive {
                    // Chords between points of the speed ellipse at 4 steering angles.
                    let pts: Vec<[f64; 2]> = (0..=4)
                        .map(|k| {
                            let d = lo + (hi - lo) * f64::from(k) / 4.0;
                            let (sd, cd) = d.sin_cos();
                            [sigma * vmax * cd, sigma * s.a * vmax * sd / s.wheelbase]
                        })
                        .collect();
                    for w in pts.windows(2) {
                        let (p0, p1) = (w[0], w[1]);
                        // Normal pointing to the origin's side of the chord p0 → p1.
                        let e = [p1[0] - p0[0], p1[1] - p0[1]];
                        let mut nrm = [-e[1], e[0]];
                        if nrm[0] * (-p0[0]) + nrm[1] * (-p0[1]) < 0.0 {
                            nrm = [-nrm[0], -nrm[1]];
                        }
                        let m = nrm[0].hypot(nrm[1]);
                        if m <= 1e-15 {
                            continue;
                        }
                        let g_local = [nrm[0] / m, nrm[1] / m];
                        let b = g_local[0] * p0[0] + g_local[1] * p0[1];
                        r.push(comb(g_local[0], g_local[1]), b);
                    }
                } else {
                    // σ u_t ≥ 0 and σ u_t ≤ r W.
                    r.push(comb(sigma, 0.0), 0.0);
                    r.push(comb(-sigma, 0.0), -vmax);
                }
            }
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn diff() -> Kinematics {
        Kinematics::Differential(DiffModel {
            drive: DiffDrive::new(0.035, 0.1, 0.1).unwrap(),
            max_wheel: [12.0 * 1.0646, 12.0 * 1.1257],
        })
    }

    fn steered(front: bool) -> Kinematics {
        Kinematics::Steered(SteeredModel {
            front_drive: front,
            a: 0.4,
            wheelbase: 0.3,
            max_angle: 0.6,
            rate_step: 0.01,
            wheel_radius: 0.05,
            max_drive: 24.0,
        })
    }

    fn pose(phi: f64) -> CachedPose {
        CachedPose::new(Pose {
            x: 0.3,
            y: -0.2,
            phi,
        })
    }

    /// The polygon against its definition, sampled: a point velocity is inside exactly when
    /// its wheel speeds (or curvature, steering and drive speed) are within the limits.
    #[test]
    fn reach_polygon_matches_the_actuator_limits() {
        let mut s = 3u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            2.0 * ((s >> 11) as f64 / (1u64 << 53) as f64) - 1.0
        };
        let k = diff();
        let Kinematics::Differential(d) = k else {
            unreachable!()
        };
        for _ in 0..2000 {
            let p = pose(3.0 * rnd());
            let u = [1.5 * rnd(), 1.5 * rnd()];
            let (v, w) = k.inverse(&p, u);
            let (wr, wl) = d.drive.wheel_speeds(v, w);
            let inside = wr.abs() <= d.max_wheel[0] && wl.abs() <= d.max_wheel[1];
            let margin = (wr.abs() - d.max_wheel[0])
                .abs()
                .min((wl.abs() - d.max_wheel[1]).abs());
            if margin > 1e-9 {
                assert_eq!(k.reach(&p, 0.0, true).contains(u, 0.0), inside, "{u:?}");
            }
            // What the actuator realises is inside, and along u.
            let r = k.realise(&p, u, 0.0);
            assert!(k.reach(&p, 0.0, true).contains(r, 1e-12));
            assert_abs_diff_eq!(r[0] * u[1] - r[1] * u[0], 0.0, epsilon = 1e-12);
            assert!(r[0].hypot(r[1]) <= k.max_speed() * (1.0 + 1e-12));
        }
        for front in [false, true] {
            let k = steered(front);
            let Kinematics::Steered(m) = k else {
                unreachable!()
            };
            for _ in 0..2000 {
                let p = pose(3.0 * rnd());
                let prev = 0.5 * rnd();
                let u = [2.0 * rnd(), 2.0 * rnd()];
                let (v, w) = k.inverse(&p, u);
                let (lo, hi) = m.steering_range(prev);
                let delta = (m.wheelbase * w / v).atan();
                let drive = if front {
                    v / (m.wheel_radius * delta.cos())
                } else {
                    v / m.wheel_radius
                };
                let inside = v > 0.0 && delta >= lo && delta <= hi && drive.abs() <= m.max_drive;
                let reach = k.reach(&p, prev, true);
                // The front drive's polygon is inscribed in the ellipse: inside implies
                // reachable; the rear drive's is exact.
                if reach.contains(u, 0.0) {
                    assert!(
                        v > -1e-12 && delta >= lo - 1e-9 && delta <= hi + 1e-9,
                        "{u:?} {delta} [{lo}, {hi}]"
                    );
                    assert!(drive.abs() <= m.max_drive * (1.0 + 1e-9), "{drive}");
                } else if !front {
                    let near = (delta - lo).abs().min((delta - hi).abs()) < 1e-9
                        || (drive.abs() - m.max_drive).abs() < 1e-9
                        || v.abs() < 1e-9;
                    assert!(!inside || near, "{u:?}");
                }
                let r = k.realise(&p, u, prev);
                let (vr, _) = k.inverse(&p, r);
                assert!(r[0].hypot(r[1]) <= k.max_speed() * (1.0 + 1e-9));
                if vr > 1e-6 {
                    // Realised velocities lie in the wedge (and in the speed limit).
                    let back = k.reach(&p, prev, true);
                    let wedge_ok = back.rows[..2]
                        .iter()
                        .all(|row| row[0] * r[0] + row[1] * r[1] - row[2] >= -1e-9);
                    assert!(wedge_ok, "{r:?}");
                }
            }
        }
    }

    #[test]
    fn twist_and_steer_are_inverse() {
        for front in [false, true] {
            let Kinematics::Steered(m) = steered(front) else {
                unreachable!()
            };
            // A curvature within the limits and a speed within reach: realised exactly.
            let (v, w) = (0.3, 0.4);
            let prev = (m.wheelbase * w / v).atan();
            let st = m.steer(v, w, prev, true);
            assert!(!st.limited && !st.scaled);
            let (v2, w2) = m.twist(st.drive, st.delta);
            assert_abs_diff_eq!(v2, v, epsilon = 1e-12);
            assert_abs_diff_eq!(w2, w, epsilon = 1e-12);
            // At rest with no turn, the steering holds.
            assert_eq!(m.steer(0.0, 0.0, 0.2, true).delta, 0.2);
        }
    }
}
