//! A simulated robot of a scenario, of any kind, driven by body-twist commands: the
//! library's [`SimulatedRobot`] (the same actuator models `tandem simulate` steps), named,
//! stepped by the caller (in real time by the `sim-robot` node, as fast as wanted in tests).

use tandem_robot::actuator::{RobotState, SimulatedRobot};
use tandem_robot::kinds::{ClampedTwist, Kind, RobotSetup, TwistReach};
use tandem_robot::kinematics::Pose;
use tandem_scenario::ValidScenario;

use crate::RosError;

/// How far beyond what a robot's actuators reach a received value is still taken as a
/// command (and clamped to the reach, [`RobotSetup::clamp_twist`]) or as a measurement;
/// beyond `PHYSICAL_MARGIN` times the reach it is outside the physical range: dropped.
pub const PHYSICAL_MARGIN: f64 = 10.0;

/// Whether a body twist `(v, ω)` is within the physical range of a robot that reaches
/// `reach` ([`PHYSICAL_MARGIN`] times it); `Err` says which value is not, and the range.
pub fn check_physical(reach: &TwistReach, v: f64, w: f64) -> Result<(), String> {
    let (vm, wm) = (
        PHYSICAL_MARGIN * reach.max_speed,
        PHYSICAL_MARGIN * reach.max_yaw_rate,
    );
    if !(v.is_finite() && v.abs() <= vm) {
        return Err(format!(
            "|v| = {:e} m/s is outside the physical range (<= {vm:.3} m/s, {PHYSICAL_MARGIN} x the reach)",
            v.abs()
        ));
    }
    if !(w.is_finite() && w.abs() <= wm) {
        return Err(format!(
            "|w| = {:e} rad/s is outside the physical range (<= {wm:.3} rad/s, {PHYSICAL_MARGIN} x the reach)",
            w.abs()
        ));
    }
    Ok(())
}

/// One simulated robot (see the module documentation).
#[derive(Debug, Clone)]
pub struct SimRobot {
    name: String,
    kind: Kind,
    setup: RobotSetup,
    robot: SimulatedRobot,
    start: Pose,
}

impl SimRobot {
    /// The robot `name` of a validated scenario, its actuators' PIs as the scenario designed
    /// them, at the scenario's integration step and control period. `pose` (of the kinematic
    /// centre: axle midpoint or rear axle; x, y \[m\], heading \[rad\]) overrides the
    /// scenario's start pose (which gives the point P). An unknown name is an error listing
    /// the names the scenario has.
    pub fn from_scenario(
        valid: &ValidScenario,
        name: &str,
        pose: Option<[f64; 3]>,
    ) -> Result<Self, RosError> {
        let cfg = valid.config();
        let setup = cfg
            .robots
            .iter()
            .find(|r| r.name() == name)
            .ok_or_else(|| RosError::UnknownRobot {
                name: name.to_string(),
                known: cfg.robots.iter().map(|r| r.name().to_string()).collect(),
            })?;
        if let Some(p) = pose {
            if !p.iter().all(|v| v.is_finite() && v.abs() <= 1e6) {
                return Err(RosError::Arg {
                    flag: "--pose",
                    why: format!(
                        "{p:?}: accepted three finite numbers X,Y,PHI with |value| <= 1e6 (m, m, rad)"
                    ),
                });
            }
        }
        let ratio = (cfg.control_period / cfg.step).round() as u64;
        let robot = SimulatedRobot::new(
            setup,
            cfg.inner_loop,
            cfg.step,
            ratio.max(1),
            pose.map(|[x, y, phi]| Pose { x, y, phi }),
            cfg.seed,
        )
        .map_err(|e| RosError::Model(e.to_string()))?;
        let start = robot.state().pose;
        Ok(Self {
            name: name.to_string(),
            kind: setup.kind(),
            setup: setup.clone(),
            robot,
            start,
        })
    }

    /// The robot's setup (the library's model).
    #[must_use]
    pub fn setup(&self) -> &RobotSetup {
        &self.setup
    }

    /// Where it started (kinematic centre, world frame).
    #[must_use]
    pub fn start_pose(&self) -> Pose {
        self.start
    }

    /// A received body twist: outside the physical range ([`check_physical`]) it is
    /// refused with the reason and the robot keeps its last command; within it, it is
    /// clamped to what the actuators reach ([`RobotSetup::clamp_twist`]) and commanded.
    pub fn command_checked(&mut self, v: f64, w: f64) -> Result<ClampedTwist, String> {
        check_physical(&self.setup.twist_reach(), v, w)?;
        let c = self.setup.clamp_twist(v, w);
        self.robot.command(c.v, c.w);
        Ok(c)
    }

    /// The twist of a received rear-axle speed and steering angle (an
    /// `AckermannDriveStamped`) for a steered robot; a steering angle of π/2 or more, or a
    /// differential robot, is refused.
    pub fn twist_of_steering(&self, speed: f64, steering_angle: f64) -> Result<(f64, f64), String> {
        if !(steering_angle.is_finite() && steering_angle.abs() < std::f64::consts::FRAC_PI_2) {
            return Err(format!(
                "steering angle {steering_angle:e} rad is outside the physical range (|angle| < pi/2)"
            ));
        }
        self.setup
            .twist_of_steering(speed, steering_angle)
            .ok_or_else(|| {
                format!(
                    "robot {} is differential: it takes no steering command",
                    self.name
                )
            })
    }

    /// The joints' names, positions \[rad\] and velocities \[rad/s\], for
    /// `sensor_msgs/JointState` (see [`SimulatedRobot::joint_positions`]).
    #[must_use]
    pub fn joints(&self) -> ([&'static str; 2], [f64; 2], [f64; 2]) {
        let (p, v) = self.robot.joint_positions();
        let names = match self.kind {
            Kind::Differential => ["right_wheel_joint", "left_wheel_joint"],
            Kind::Ackermann => ["rear_wheel_joint", "steering_joint"],
            Kind::Tricycle => ["front_wheel_joint", "steering_joint"],
        };
        (names, p, v)
    }

    /// The robot's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its kind.
    #[must_use]
    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// The integration step \[s\].
    #[must_use]
    pub fn step_size(&self) -> f64 {
        self.robot.step_size()
    }

    /// Command a body twist `v` \[m/s\], `ω` \[rad/s\] (non-finite values are taken as a
    /// stop); it holds until the next command.
    pub fn command(&mut self, v: f64, w: f64) {
        self.robot.command(v, w);
    }

    /// Advance one integration step.
    pub fn step(&mut self) {
        self.robot.step();
    }

    /// The current state.
    #[must_use]
    pub fn state(&self) -> RobotState {
        self.robot.state()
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
        assert!(
            (s.signals.v - v).abs() < 1e-6 && (s.signals.w - w).abs() < 1e-6,
            "{s:?}"
        );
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
        assert!(
            s.signals.v.abs() < 1e-6 && s.signals.w.abs() < 1e-6,
            "{s:?}"
        );
        // 10 m/s is beyond 12 V * k / r: scaled, the curvature ω/v kept.
        r.command(10.0, 5.0);
        assert!(r.state().signals.scaled);
        let [wr, wl] = r.state().signals.refs;
        let drive = tandem_robot::DiffDrive::new(0.035, 0.1, 0.1).unwrap();
        let (v, w) = drive.body_rates(wr, wl);
        assert!((w / v - 0.5).abs() < 1e-12);
        r.command(0.1, 0.0);
        assert!(!r.state().signals.scaled);
        r.command(f64::NAN, 1.0);
        assert_eq!(r.state().signals.refs, [0.0, 0.0]);
    }

    #[test]
    fn every_kind_simulates() {
        let text = include_str!("../../../scenarios/mixed3.toml");
        let v = Scenario::parse(text).unwrap().validate().unwrap();
        let mut car = SimRobot::from_scenario(&v, "car", None).unwrap();
        assert_eq!(car.kind(), Kind::Ackermann);
        // A constant twist within the steering limit: the car settles on it.
        car.command(0.2, 0.1);
        for _ in 0..8000 {
            car.step();
        }
        let s = car.state().signals;
        assert!(
            (s.v - 0.2).abs() < 1e-3 && (s.w - 0.1).abs() < 1e-3,
            "{s:?}"
        );
    }
}
