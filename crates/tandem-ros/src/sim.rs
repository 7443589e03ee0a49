//! A simulated differential robot driven by body-rate commands: inverse kinematics
//! (`(v, ω)` → wheel-speed references), each wheel's digital PI, the voltage limit, the FOPDT
//! wheel plants exact in the delay, and the pose along exact arcs: the inner part of the
//! cascade of `tandem_robot::cascade`, for one robot, stepped by the caller (in real time by
//! the `sim-robot` node, as fast as wanted in tests).

use tandem_pi::{DigitalPi, PiConfig};
use tandem_plant::DelayedFopdt;
use tandem_robot::cascade::{RobotSetup, WheelSetup};
use tandem_robot::kinematics::{CachedPose, Pose};
use tandem_robot::{DiffDrive, InnerLoop};
use tandem_scenario::ValidScenario;

use crate::RosError;

struct Wheel {
    pi: DigitalPi,
    plant: DelayedFopdt,
    max_speed: f64,
    reference: f64,
    speed: f64,
    voltage: f64,
}

impl Wheel {
    fn new(w: &WheelSetup, v_limit: f64, step: f64, control: f64) -> Result<Self, RosError> {
        let pc = PiConfig::new(w.gains, control)
            .and_then(|c| c.with_limits(-v_limit, v_limit))
            .and_then(|c| c.with_anti_windup(w.anti_windup))
            .map_err(|e| RosError::Model(e.to_string()))?;
        Ok(Self {
            pi: DigitalPi::new(pc),
            plant: DelayedFopdt::new(&w.actual, step, 0.0, 0.0)
                .map_err(|e| RosError::Model(e.to_string()))?,
            max_speed: w.design.k().abs() * v_limit,
            reference: 0.0,
            speed: 0.0,
            voltage: 0.0,
        })
    }
}

/// What the simulated robot measures of itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Simulated time since the start \[s\].
    pub t: f64,
    /// Axle-midpoint pose (heading continuous, not wrapped).
    pub pose: Pose,
    /// Axle-midpoint speed \[m/s\] from the wheel speeds.
    pub v: f64,
    /// Yaw rate \[rad/s\].
    pub w: f64,
    /// Right and left wheel speeds \[rad/s\].
    pub wheels: [f64; 2],
    /// Right and left wheel-speed references \[rad/s\].
    pub references: [f64; 2],
    /// Right and left motor voltages \[V\].
    pub voltages: [f64; 2],
}

/// One simulated robot (see the module documentation).
pub struct SimRobot {
    name: String,
    drive: DiffDrive,
    pose: CachedPose,
    right: Wheel,
    left: Wheel,
    v_limit: f64,
    ideal: bool,
    step: f64,
    steps_per_control: u64,
    n: u64,
}

impl SimRobot {
    /// The robot `name` of a validated scenario, its wheels' PIs as the scenario designed
    /// them, at the scenario's integration step and control period. `axle_pose` (axle
    /// centre x, y \[m\], heading \[rad\]) overrides the scenario's start pose (which gives the
    /// point P). An unknown name is an error listing the names the scenario has.
    pub fn from_scenario(
        valid: &ValidScenario,
        name: &str,
        axle_pose: Option<[f64; 3]>,
    ) -> Result<Self, RosError> {
        let cfg = valid.config().ok_or(RosError::NotAPair)?;
        let setup =
            cfg.robots
                .iter()
                .find(|r| r.name == name)
                .ok_or_else(|| RosError::UnknownRobot {
                    name: name.to_string(),
                    known: cfg.robots.iter().map(|r| r.name.clone()).collect(),
                })?;
        if let Some(p) = axle_pose {
            if !p.iter().all(|v| v.is_finite() && v.abs() <= 1e6) {
                return Err(RosError::Arg {
                    flag: "--pose",
                    why: format!("{p:?}: accepted three finite numbers X,Y,PHI with |value| <= 1e6 (m, m, rad)"),
                });
            }
        }
        let ratio = (cfg.control_period / cfg.step).round() as u64;
        Self::new(setup, axle_pose, cfg.step, ratio.max(1), cfg.inner_loop)
    }

    fn new(
        s: &RobotSetup,
        axle_pose: Option<[f64; 3]>,
        step: f64,
        steps_per_control: u64,
        inner: InnerLoop,
    ) -> Result<Self, RosError> {
        let control = step * steps_per_control as f64;
        let pose = match axle_pose {
            Some([x, y, phi]) => Pose { x, y, phi },
            None => s.drive.pose_from_point(s.point[0], s.point[1], s.heading),
        };
        Ok(Self {
            name: s.name.clone(),
            drive: s.drive,
            pose: CachedPose::new(pose),
            right: Wheel::new(&s.right, s.voltage_limit, step, control)?,
            left: Wheel::new(&s.left, s.voltage_limit, step, control)?,
            v_limit: s.voltage_limit,
            ideal: inner == InnerLoop::Ideal,
            step,
            steps_per_control,
            n: 0,
        })
    }

    /// The robot's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its geometry.
    #[must_use]
    pub fn drive(&self) -> &DiffDrive {
        &self.drive
    }

    /// The integration step \[s\].
    #[must_use]
    pub fn step_size(&self) -> f64 {
        self.step
    }

    /// Command body rates `v` \[m/s\], `ω` \[rad/s\] (non-finite values are taken as 0). The
    /// wheel-speed references follow from the inverse kinematics; when one exceeds the
    /// reachable speed `|k| V_max`, both are scaled by the same factor (the curvature is
    /// kept), as in the cascade. Returns whether they were scaled.
    pub fn command(&mut self, v: f64, w: f64) -> bool {
        let (v, w) = if v.is_finite() && w.is_finite() {
            (v, w)
        } else {
            (0.0, 0.0)
        };
        let (mut wr, mut wl) = self.drive.wheel_speeds(v, w);
        let f = (wr.abs() / self.right.max_speed).max(wl.abs() / self.left.max_speed);
        let scaled = f > 1.0 && !self.ideal;
        if scaled {
            wr /= f;
            wl /= f;
        }
        self.right.reference = wr;
        self.left.reference = wl;
        scaled
    }

    /// Advance one integration step: the PIs at every control period (voltages of both
    /// wheels scaled together at the limit), the wheel plants and the pose every step.
    pub fn step(&mut self) {
        if self.n.is_multiple_of(self.steps_per_control) {
            if self.ideal {
                self.right.speed = self.right.reference;
                self.left.speed = self.left.reference;
            } else {
                let er = self.right.reference - self.right.speed;
                let el = self.left.reference - self.left.speed;
                let ur = self.right.pi.compute(er);
                let ul = self.left.pi.compute(el);
                let m = ur.abs().max(ul.abs());
                let f = if m > self.v_limit {
                    self.v_limit / m
                } else {
                    1.0
                };
                self.right.pi.commit(er, ur, ur * f);
                self.left.pi.commit(el, ul, ul * f);
                self.right.voltage = ur * f;
                self.left.voltage = ul * f;
            }
        }
        let (r0, l0) = (self.right.speed, self.left.speed);
        if !self.ideal {
            self.right.speed = self.right.plant.step(self.right.voltage);
            self.left.speed = self.left.plant.step(self.left.voltage);
        }
        let (v, w) = self
            .drive
            .body_rates(0.5 * (r0 + self.right.speed), 0.5 * (l0 + self.left.speed));
        self.pose.advance(v, w, self.step);
        self.n += 1;
    }

    /// The current state.
    #[must_use]
    pub fn state(&self) -> RobotState {
        let (v, w) = self.drive.body_rates(self.right.speed, self.left.speed);
        RobotState {
            t: self.n as f64 * self.step,
            pose: self.pose.pose,
            v,
            w,
            wheels: [self.right.speed, self.left.speed],
            references: [self.right.reference, self.left.reference],
            voltages: [self.right.voltage, self.left.voltage],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_scenario::Scenario;

    fn robot(name: &str) -> SimRobot {
        let v = Scenario::builtin().unwrap().validate().unwrap();
        SimRobot::from_scenario(&v, name, Some([0.0, 0.0, 0.0])).unwrap()
    }

    #[test]
    fn unknown_robot_lists_the_names() {
        let v = Scenario::builtin().unwrap().validate().unwrap();
        let e = SimRobot::from_scenario(&v, "r3", None)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("r3") && e.contains("r1, r2"), "{e}");
        let e = SimRobot::from_scenario(&v, "r1", Some([f64::NAN, 0.0, 0.0]))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("--pose"), "{e}");
    }

    #[test]
    fn start_pose_is_the_scenario_point_minus_the_offset() {
        let v = Scenario::builtin().unwrap().validate().unwrap();
        let r = SimRobot::from_scenario(&v, "r2", None).unwrap();
        // r2: P at (0.05, 0.3), heading 0, a = 0.1: the axle centre is 0.1 m behind P.
        let p = r.state().pose;
        assert!((p.x + 0.05).abs() < 1e-15 && (p.y - 0.3).abs() < 1e-15 && p.phi == 0.0);
    }

    #[test]
    fn constant_command_settles_on_the_commanded_rates() {
        // Steady state of a PI loop on a stable plant: zero error, so the body rates equal
        // the command; the path is then a circle of radius v/ω (closed form, independent of
        // the simulation's internals).
        let mut r = robot("r1");
        let (v, w) = (0.2, 0.5);
        r.command(v, w);
        for _ in 0..5000 {
            r.step();
        }
        let s = r.state();
        assert!((s.v - v).abs() < 1e-6 && (s.w - w).abs() < 1e-6, "{s:?}");
        // Distance from the circle's centre stays v/ω once settled.
        let p0 = s.pose;
        let (cx, cy) = (p0.x - v / w * p0.phi.sin(), p0.y + v / w * p0.phi.cos());
        for _ in 0..3000 {
            r.step();
        }
        let p = r.state().pose;
        let rad = ((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt();
        assert!((rad - v / w).abs() < 1e-6, "{rad}");
        assert!((p.phi - p0.phi - w * 3.0).abs() < 1e-6);
    }

    #[test]
    fn zero_command_stops_and_references_are_scaled_at_the_limit() {
        let mut r = robot("r1");
        r.command(0.3, 0.0);
        for _ in 0..2000 {
            r.step();
        }
        r.command(0.0, 0.0);
        for _ in 0..3000 {
            r.step();
        }
        let s = r.state();
        assert!(s.v.abs() < 1e-6 && s.w.abs() < 1e-6, "{s:?}");
        // 10 m/s is beyond 12 V * k / r: scaled, the curvature ω/v kept.
        assert!(r.command(10.0, 5.0));
        let [wr, wl] = r.state().references;
        let (v, w) = r.drive().body_rates(wr, wl);
        assert!((w / v - 0.5).abs() < 1e-12);
        assert!(!r.command(0.1, 0.0));
        r.command(f64::NAN, 1.0);
        assert_eq!(r.state().references, [0.0, 0.0]);
    }
}
