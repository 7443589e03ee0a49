//! Actuator models, one per robot kind: each takes a body-twist command `(v, ω)` (the
//! [`crate::controller::FormationController`]'s output, or a ROS 2 `cmd_vel`), turns it into
//! actuator references, runs each actuator's digital PI at the control period, steps the
//! FOPDT plants exactly in the delay at the integration step, and moves the robot along
//! exact arcs. The simulator, the Monte Carlo study, the web API and `tandem-ros sim-robot`
//! all step these types; no front end keeps its own wheel model.
//!
//! * [`DiffDrive`]: two wheel PIs on FOPDT wheels (the paper's cascade, Fig. 4).
//! * [`Ackermann`]: a rear-drive PI and a steering-servo PI (bicycle model).
//! * [`Tricycle`]: a front-wheel drive PI and a steering-servo PI.
//!
//! **Saturation and curvature.** A differential robot's curvature `ω/v` is kept when both
//! wheel references are scaled by one factor, so when one exceeds its reachable steady-state
//! speed `|k| V_max` both are scaled; when a PI output exceeds `V_max` both voltages are
//! scaled by `V_max / max(|u_R|, |u_L|)`, and each [`DigitalPi`] is told the voltage actually
//! applied ([`DigitalPi::commit`]) so its anti-windup stops integrating into the limit. A
//! steered robot clamps and rate-limits its steering ([`SteeredModel::steer`]) and scales
//! its drive speed; each of its voltages is clamped.

use tandem_pi::{DigitalPi, PiConfig};
use tandem_plant::noise::SplitMix64;
use tandem_plant::DelayedFopdt;

use crate::engine::InnerLoop;
use crate::error::RobotError;
use crate::kinds::{DifferentialSetup, RobotSetup, SteeredModel, SteeredSetup, WheelSetup};
use crate::kinematics::{CachedPose, Pose};

/// One actuator: its digital PI, its plant (exact in the delay) and its signals.
#[derive(Debug, Clone)]
pub(crate) struct Wheel {
    pi: DigitalPi,
    plant: DelayedFopdt,
    inv_max_speed: f64,
    speed: f64,
    reference: f64,
    voltage: f64,
}

impl Wheel {
    fn new(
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

/// What an actuator model shows of itself.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorSample {
    /// Body twist from the actuators' actual outputs: speed of the kinematic centre \[m/s\].
    pub v: f64,
    /// Turn rate \[rad/s\].
    pub w: f64,
    /// References: (ω_R, ω_L) \[rad/s\], or (driven-wheel speed \[rad/s\], steering angle
    /// \[rad\]).
    pub refs: [f64; 2],
    /// Outputs, in the same units.
    pub outputs: [f64; 2],
    /// Voltages: (u_R, u_L) or (u_drive, u_steer) \[V\].
    pub inputs: [f64; 2],
    /// A limit (voltage, steering angle or rate) was active at the last control update.
    pub saturated: bool,
    /// The speed references were scaled down to the reachable speed at the last command.
    pub scaled: bool,
}

/// A differential-drive robot's actuators: two wheel PIs on FOPDT wheels.
#[derive(Debug, Clone)]
pub struct DiffDrive {
    geometry: crate::kinematics::DiffDrive,
    pose: CachedPose,
    right: Wheel,
    left: Wheel,
    v_limit: f64,
    noise: f64,
    mode: InnerLoop,
    saturated: bool,
    scaled: bool,
}

impl DiffDrive {
    /// At rest at the setup's start pose, the PIs at `control_period`, the plants stepped at
    /// `step` \[s\]; `pose` overrides the start pose of the axle midpoint.
    pub fn new(
        s: &DifferentialSetup,
        mode: InnerLoop,
        step: f64,
        control_period: f64,
        pose: Option<Pose>,
    ) -> Result<Self, RobotError> {
        let wheel = |w: &WheelSetup| Wheel::new(w, s.voltage_limit, step, control_period);
        Ok(Self {
            geometry: s.drive,
            pose: CachedPose::new(
                pose.unwrap_or_else(|| s.drive.pose_from_point(s.point[0], s.point[1], s.heading)),
            ),
            right: wheel(&s.right)?,
            left: wheel(&s.left)?,
            v_limit: s.voltage_limit,
            noise: s.speed_noise,
            mode,
            saturated: false,
            scaled: false,
        })
    }

    /// Body twist `(v, ω)` → wheel references (scaled together beyond the reachable speed
    /// with the PI inner loop).
    #[inline]
    pub fn command(&mut self, v: f64, w: f64) {
        let (mut wr, mut wl) = self.geometry.wheel_speeds(v, w);
        let f = (wr.abs() * self.right.inv_max_speed).max(wl.abs() * self.left.inv_max_speed);
        let scaled = f > 1.0 && self.mode == InnerLoop::Pi;
        if scaled {
            wr /= f;
            wl /= f;
        }
        self.right.reference = wr;
        self.left.reference = wl;
        self.scaled = scaled;
    }

    /// One control update: each wheel's PI on its (noisy) measured speed, both voltages
    /// scaled together at the limit (or, ideal: the speeds jump to their references).
    #[inline]
    pub fn control(&mut self, rng: &mut SplitMix64) {
        match self.mode {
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

    /// One integration step of `dt` \[s\]: the wheel plants, then the pose along the exact
    /// arc of the body rates averaged over the step (trapezoidal in the wheel speeds).
    #[inline(always)]
    pub fn advance(&mut self, dt: f64) {
        let (r0, l0) = (self.right.speed, self.left.speed);
        if self.mode == InnerLoop::Pi {
            self.right.speed = self.right.plant.step(self.right.voltage);
            self.left.speed = self.left.plant.step(self.left.voltage);
        }
        let (v, w) = self
            .geometry
            .body_rates(0.5 * (r0 + self.right.speed), 0.5 * (l0 + self.left.speed));
        self.pose.advance(v, w, dt);
    }

    /// The axle midpoint's pose.
    #[must_use]
    pub fn pose(&self) -> &CachedPose {
        &self.pose
    }

    /// The signals.
    #[must_use]
    pub fn sample(&self) -> ActuatorSample {
        let (v, w) = self.geometry.body_rates(self.right.speed, self.left.speed);
        ActuatorSample {
            v,
            w,
            refs: [self.right.reference, self.left.reference],
            outputs: [self.right.speed, self.left.speed],
            inputs: [self.right.voltage, self.left.voltage],
            saturated: self.saturated,
            scaled: self.scaled,
        }
    }
}

/// A steered robot's actuators: the drive PI and the steering-servo PI.
#[derive(Debug, Clone)]
struct Steered {
    model: SteeredModel,
    pose: CachedPose,
    drive: Wheel,
    steer: Wheel,
    v_limit: f64,
    noise: f64,
    mode: InnerLoop,
    /// Rear-axle speed and steering angle asked for by the last command.
    v_cmd: f64,
    target: f64,
    angle_limited: bool,
    limited: bool,
    saturated: bool,
    scaled: bool,
}

impl Steered {
    fn new(
        s: &SteeredSetup,
        front_drive: bool,
        mode: InnerLoop,
        step: f64,
        control_period: f64,
        pose: Option<Pose>,
    ) -> Result<Self, RobotError> {
        let model = SteeredModel::new(s, front_drive, control_period);
        let (sn, cs) = s.heading.sin_cos();
        let a = s.point_offset;
        Ok(Self {
            model,
            pose: CachedPose::new(pose.unwrap_or(Pose {
                x: s.point[0] - a * cs,
                y: s.point[1] - a * sn,
                phi: s.heading,
            })),
            drive: Wheel::new(&s.drive, s.voltage_limit, step, control_period)?,
            steer: Wheel::new(&s.steering, s.voltage_limit, step, control_period)?,
            v_limit: s.voltage_limit,
            noise: s.speed_noise,
            mode,
            v_cmd: 0.0,
            target: 0.0,
            angle_limited: false,
            limited: false,
            saturated: false,
            scaled: false,
        })
    }

    /// The steering target (clamped) and the speed asked for; the steering reference
    /// moves towards the target at the rate limit at each control update, whenever the
    /// commands come.
    fn command(&mut self, v: f64, w: f64) {
        let (target, limited) = self.model.target(v, w, self.target);
        self.v_cmd = v;
        self.target = target;
        self.angle_limited = limited;
    }

    fn control(&mut self, rng: &mut SplitMix64) {
        let (delta, rate_limited) = self.model.rate_limit(self.steer.reference, self.target);
        let (drive, scaled) = self
            .model
            .drive(self.v_cmd, delta, self.mode == InnerLoop::Pi);
        self.steer.reference = delta;
        self.drive.reference = drive;
        self.limited = self.angle_limited || rate_limited;
        self.scaled = scaled;
        match self.mode {
            InnerLoop::Ideal => {
                self.drive.speed = self.drive.reference;
                self.steer.speed = self.steer.reference;
                self.saturated = self.limited;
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
                self.saturated = self.limited || ad != ud || as_ != us;
            }
        }
    }

    fn advance(&mut self, dt: f64) {
        let (w0, d0) = (self.drive.speed, self.steer.speed);
        if self.mode == InnerLoop::Pi {
            self.drive.speed = self.drive.plant.step(self.drive.voltage);
            // The steering stops at its mechanical limit.
            let m = self.model.max_angle;
            self.steer.speed = self.steer.plant.step(self.steer.voltage).clamp(-m, m);
        }
        let (v, w) = self
            .model
            .twist(0.5 * (w0 + self.drive.speed), 0.5 * (d0 + self.steer.speed));
        self.pose.advance(v, w, dt);
    }

    fn sample(&self) -> ActuatorSample {
        let (v, w) = self.model.twist(self.drive.speed, self.steer.speed);
        ActuatorSample {
            v,
            w,
            refs: [self.drive.reference, self.steer.reference],
            outputs: [self.drive.speed, self.steer.speed],
            inputs: [self.drive.voltage, self.steer.voltage],
            saturated: self.saturated,
            scaled: self.scaled,
        }
    }
}

macro_rules! steered_kind {
    ($(#[$doc:meta])* $name:ident, $front:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone)]
        pub struct $name(Steered);

        impl $name {
            /// At rest at the setup's start pose (or `pose`, of the rear axle), the PIs at
            /// `control_period`, the plants stepped at `step` \[s\].
            pub fn new(
                s: &SteeredSetup,
                mode: InnerLoop,
                step: f64,
                control_period: f64,
                pose: Option<Pose>,
            ) -> Result<Self, RobotError> {
                Steered::new(s, $front, mode, step, control_period, pose).map(Self)
            }

            /// Body twist `(v, ω)` at the rear axle: the steering target and the speed
            /// ([`SteeredModel::target`]); the references follow at the next control update.
            pub fn command(&mut self, v: f64, w: f64) {
                self.0.command(v, w);
            }

            /// One control update: the steering reference moves towards its target at the
            /// rate limit, the drive reference follows ([`SteeredModel::steer`]), then both
            /// PIs (each voltage clamped).
            pub fn control(&mut self, rng: &mut SplitMix64) {
                self.0.control(rng);
            }

            /// One integration step of `dt` \[s\].
            pub fn advance(&mut self, dt: f64) {
                self.0.advance(dt);
            }

            /// The rear axle's pose.
            #[must_use]
            pub fn pose(&self) -> &CachedPose {
                &self.0.pose
            }

            /// The signals.
            #[must_use]
            pub fn sample(&self) -> ActuatorSample {
                self.0.sample()
            }
        }
    };
}

steered_kind!(
    /// A car-like robot's actuators (bicycle model): the rear-wheel drive PI and the
    /// steering-servo PI; `φ̇ = r ω_d tan δ / L`.
    Ackermann,
    false
);
steered_kind!(
    /// A tricycle's actuators: the front wheel's drive PI and its steering-servo PI; the
    /// rear axle moves at `v = r ω_d cos δ`, `φ̇ = r ω_d sin δ / L`.
    Tricycle,
    true
);

/// The actuators of one robot, by kind.
#[derive(Debug, Clone)]
pub enum Actuators {
    /// Differential drive.
    DiffDrive(DiffDrive),
    /// Car-like.
    Ackermann(Ackermann),
    /// Tricycle.
    Tricycle(Tricycle),
}

impl Actuators {
    /// The actuators of `setup` at rest at its start pose (or `pose`, of the kinematic
    /// centre).
    pub fn new(
        setup: &RobotSetup,
        mode: InnerLoop,
        step: f64,
        control_period: f64,
        pose: Option<Pose>,
    ) -> Result<Self, RobotError> {
        Ok(match setup {
            RobotSetup::Differential(s) => {
                Self::DiffDrive(DiffDrive::new(s, mode, step, control_period, pose)?)
            }
            RobotSetup::Ackermann(s) => {
                Self::Ackermann(Ackermann::new(s, mode, step, control_period, pose)?)
            }
            RobotSetup::Tricycle(s) => {
                Self::Tricycle(Tricycle::new(s, mode, step, control_period, pose)?)
            }
        })
    }

    /// Command a body twist; the references take effect at the next control update (a
    /// differential robot's at once).
    #[inline]
    pub fn command(&mut self, v: f64, w: f64) {
        match self {
            Self::DiffDrive(a) => a.command(v, w),
            Self::Ackermann(a) => a.command(v, w),
            Self::Tricycle(a) => a.command(v, w),
        }
    }

    /// One control update of the PIs.
    #[inline]
    pub fn control(&mut self, rng: &mut SplitMix64) {
        match self {
            Self::DiffDrive(a) => a.control(rng),
            Self::Ackermann(a) => a.control(rng),
            Self::Tricycle(a) => a.control(rng),
        }
    }

    /// One integration step.
    #[inline(always)]
    pub fn advance(&mut self, dt: f64) {
        match self {
            Self::DiffDrive(a) => a.advance(dt),
            Self::Ackermann(a) => a.advance(dt),
            Self::Tricycle(a) => a.advance(dt),
        }
    }

    /// The body twist `(v, ω)` of the actuators' actual outputs.
    #[inline]
    #[must_use]
    pub fn twist(&self) -> (f64, f64) {
        match self {
            Self::DiffDrive(a) => a.geometry.body_rates(a.right.speed, a.left.speed),
            Self::Ackermann(a) => a.0.model.twist(a.0.drive.speed, a.0.steer.speed),
            Self::Tricycle(a) => a.0.model.twist(a.0.drive.speed, a.0.steer.speed),
        }
    }

    /// `(saturated, scaled)` at the last control update.
    #[inline]
    #[must_use]
    pub fn limits(&self) -> (bool, bool) {
        match self {
            Self::DiffDrive(a) => (a.saturated, a.scaled),
            Self::Ackermann(a) => (a.0.saturated, a.0.scaled),
            Self::Tricycle(a) => (a.0.saturated, a.0.scaled),
        }
    }

    /// The kinematic centre's pose.
    #[inline]
    #[must_use]
    pub fn pose(&self) -> &CachedPose {
        match self {
            Self::DiffDrive(a) => a.pose(),
            Self::Ackermann(a) => a.pose(),
            Self::Tricycle(a) => a.pose(),
        }
    }

    /// The signals.
    #[must_use]
    pub fn sample(&self) -> ActuatorSample {
        match self {
            Self::DiffDrive(a) => a.sample(),
            Self::Ackermann(a) => a.sample(),
            Self::Tricycle(a) => a.sample(),
        }
    }
}

/// One robot simulated on its own clock, for a node that receives commands whenever they
/// come (`tandem-ros sim-robot`): [`Actuators`] with the PIs updated every
/// `steps_per_control` integration steps and the measurement noise drawn from its own seed.
#[derive(Debug, Clone)]
pub struct SimulatedRobot {
    actuators: Actuators,
    step: f64,
    steps_per_control: u64,
    n: u64,
    rng: SplitMix64,
    wheel_angles: [f64; 2],
}

/// What a [`SimulatedRobot`] measures of itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Simulated time since the start \[s\].
    pub t: f64,
    /// The kinematic centre's pose (heading continuous, not wrapped).
    pub pose: Pose,
    /// The signals.
    pub signals: ActuatorSample,
}

impl SimulatedRobot {
    /// `setup` at rest at `pose` (or its start), stepped at `step` \[s\] with the PIs every
    /// `steps_per_control` steps (≥ 1).
    pub fn new(
        setup: &RobotSetup,
        mode: InnerLoop,
        step: f64,
        steps_per_control: u64,
        pose: Option<Pose>,
        seed: u64,
    ) -> Result<Self, RobotError> {
        let spc = steps_per_control.max(1);
        Ok(Self {
            actuators: Actuators::new(setup, mode, step, step * spc as f64, pose)?,
            step,
            steps_per_control: spc,
            n: 0,
            rng: SplitMix64::new(seed),
            wheel_angles: [0.0; 2],
        })
    }

    /// Command a body twist `(v, ω)` \[m/s, rad/s\]; non-finite values are taken as a stop.
    pub fn command(&mut self, v: f64, w: f64) {
        if v.is_finite() && w.is_finite() {
            self.actuators.command(v, w);
        } else {
            self.actuators.command(0.0, 0.0);
        }
    }

    /// One integration step: the PIs at every control period, the plants and the pose.
    pub fn step(&mut self) {
        if self.n.is_multiple_of(self.steps_per_control) {
            self.actuators.control(&mut self.rng);
        }
        let before = self.actuators.sample().outputs;
        self.actuators.advance(self.step);
        let after = self.actuators.sample().outputs;
        // The wheels' angles: the trapezoidal integral of their speeds (a steering angle
        // is not integrated: `joint_positions` reads it directly).
        for (a, (b0, b1)) in self.wheel_angles.iter_mut().zip(before.iter().zip(&after)) {
            *a += 0.5 * (b0 + b1) * self.step;
        }
        self.n += 1;
    }

    /// The joints a `sensor_msgs/JointState` shows: positions \[rad\] and velocities
    /// \[rad/s\], `(right wheel, left wheel)` for a differential robot, `(driven wheel,
    /// steering)` for a steered one (the steering joint's position is its angle and its
    /// velocity 0). The wheel angles are integrated from the actual wheel speeds, from 0 at
    /// the start.
    #[must_use]
    pub fn joint_positions(&self) -> ([f64; 2], [f64; 2]) {
        let out = self.actuators.sample().outputs;
        match self.actuators {
            Actuators::DiffDrive(_) => (self.wheel_angles, out),
            Actuators::Ackermann(_) | Actuators::Tricycle(_) => {
                ([self.wheel_angles[0], out[1]], [out[0], 0.0])
            }
        }
    }

    /// The integration step \[s\].
    #[must_use]
    pub fn step_size(&self) -> f64 {
        self.step
    }

    /// The current state.
    #[must_use]
    pub fn state(&self) -> RobotState {
        RobotState {
            t: self.n as f64 * self.step,
            pose: self.actuators.pose().pose,
            signals: self.actuators.sample(),
        }
    }
}
