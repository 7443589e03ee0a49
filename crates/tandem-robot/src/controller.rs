//! The formation controller: the robots' measured poses and the time in, each robot's
//! command out. It holds the law ([`crate::law`]) and the optional safety filter
//! ([`crate::safety`]), and it is the only place either runs: the simulator, the Monte Carlo
//! study, the web API and the live ROS 2 node all call [`FormationController::update`].
//!
//! Per update: the points P from the poses → the desired formation at `t` → the law's
//! nominal point velocities → (filter on) each nominal made reachable by the actuators'
//! own rule, then the QP → each point velocity turned into the body twist `(v, ω)` of its
//! robot ([`crate::kinds::Kinematics::inverse`]).

use crate::engine::{InnerLoop, ValidFormation};
use crate::error::RobotError;
use crate::formation::{control_law, geometry, tracking_error, BearingError, FormationState};
use crate::kinds::Kinematics;
use crate::kinematics::CachedPose;
use crate::law::{departure_heading, slots_law, Law};
use crate::safety::{FilterOutcome, FilterRobot, FilterWorkspace, Horizon};
use crate::shape;
use crate::trajectory::PathStepper;

/// One robot's command: the body twist of its kinematic centre, and the point velocity
/// it realises.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Speed of the kinematic centre \[m/s\] (`geometry_msgs/Twist` `linear.x`).
    pub v: f64,
    /// Turn rate \[rad/s\] (`angular.z`).
    pub w: f64,
    /// The point velocity `Ṗ` asked for \[m/s\] (after the filter).
    pub point_velocity: [f64; 2],
}

/// The pair law's formation variables at the last update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairState {
    /// Desired `(x_C, y_C, D, Φ_C)`.
    pub desired: FormationState,
    /// Measured.
    pub actual: FormationState,
    /// `p_d − p`, the bearing wrapped.
    pub error: [f64; 4],
}

/// The formation controller (see the module documentation).
#[derive(Debug, Clone)]
pub struct FormationController<'a> {
    valid: &'a ValidFormation,
    kin: Vec<Kinematics>,
    radii: Vec<f64>,
    speeds: Vec<f64>,
    horizons: Vec<f64>,
    stepper: PathStepper<'a>,
    theta: f64,
    bearing_error: BearingError,
    bearing_sc: (f64, f64, f64),
    steer: Vec<f64>,
    limit_speed: bool,
    ws: FilterWorkspace,
    filter_robots: Vec<FilterRobot>,
    t: f64,
    points: Vec<[f64; 2]>,
    desired: Vec<[f64; 2]>,
    desired_velocity: Vec<[f64; 2]>,
    nominal: Vec<[f64; 2]>,
    velocity: Vec<[f64; 2]>,
    commands: Vec<Command>,
    pd: Vec<f64>,
    pd_dot: Vec<f64>,
    coords: Vec<f64>,
    error: Vec<f64>,
    filter: Option<FilterOutcome>,
}

/// Where the desired trajectory is read: by step index (the simulator's grid) or time.
#[derive(Clone, Copy)]
enum Clock {
    Step(u64),
    Time(f64),
}

impl<'a> FormationController<'a> {
    /// A controller for a checked configuration, at rest.
    #[must_use]
    pub fn new(valid: &'a ValidFormation) -> Self {
        let cfg = valid.config();
        let n = cfg.robots.len();
        let kin: Vec<Kinematics> = cfg
            .robots
            .iter()
            .map(|r| r.kinematics(cfg.control_period))
            .collect();
        let radii = cfg
            .robots
            .iter()
            .zip(&kin)
            .map(|(r, k)| r.radius() + (k.point_offset() - k.body_offset()).abs())
            .collect();
        let speeds = kin.iter().map(Kinematics::max_speed).collect();
        let horizons = cfg
            .robots
            .iter()
            .map(|r| match cfg.safety.map(|f| f.horizon()) {
                Some(Horizon::Fixed(t)) => t,
                _ if cfg.inner_loop == InnerLoop::Ideal => 0.0,
                _ => r
                    .actuators()
                    .iter()
                    .map(|w| w.design.h() + w.design.t())
                    .fold(0.0, f64::max),
            })
            .collect();
        let m = match &cfg.law {
            Law::Pair { .. } => 4,
            Law::Coordinates { .. } => 2 * n,
            Law::Slots { .. } => 0,
        };
        let steer = vec![0.0; n];
        Self {
            valid,
            kin,
            radii,
            speeds,
            horizons,
            stepper: PathStepper::new(&cfg.trajectory, cfg.step),
            theta: departure_heading(&cfg.trajectory, cfg.step, cfg.duration),
            bearing_error: BearingError::default(),
            bearing_sc: (f64::NAN, 0.0, 1.0),
            steer,
            limit_speed: cfg.inner_loop == InnerLoop::Pi,
            ws: FilterWorkspace::default(),
            filter_robots: Vec::with_capacity(n),
            t: 0.0,
            points: vec![[0.0; 2]; n],
            desired: vec![[0.0; 2]; n],
            desired_velocity: vec![[0.0; 2]; n],
            nominal: vec![[0.0; 2]; n],
            velocity: vec![[0.0; 2]; n],
            commands: vec![Command::default(); n],
            pd: vec![0.0; m],
            pd_dot: vec![0.0; m],
            coords: vec![0.0; m],
            error: vec![0.0; m],
            filter: None,
        }
    }

    /// The configuration it controls.
    #[must_use]
    pub fn valid(&self) -> &'a ValidFormation {
        self.valid
    }

    /// Each robot's model.
    #[must_use]
    pub fn kinematics(&self) -> &[Kinematics] {
        &self.kin
    }

    /// One control update at time `t` \[s\] for the robots' measured poses (of each
    /// kinematic centre, in scenario order) and body twists `(v, ω)` (the safety filter's
    /// prediction; zeros when unknown): the commands are then in
    /// [`FormationController::commands`]. A non-finite pose or error is
    /// [`RobotError::Diverged`].
    pub fn update(
        &mut self,
        t: f64,
        poses: &[CachedPose],
        twists: &[(f64, f64)],
    ) -> Result<(), RobotError> {
        self.control(Clock::Time(t), poses, twists)
    }

    /// [`FormationController::update`] at `t = n · step` on the simulator's grid (the
    /// trajectory stepped incrementally).
    pub fn update_step(
        &mut self,
        n: u64,
        poses: &[CachedPose],
        twists: &[(f64, f64)],
    ) -> Result<(), RobotError> {
        self.control(Clock::Step(n), poses, twists)
    }

    /// The desired formation and the errors at step `n` without a new command (a recorded
    /// row between two control updates).
    pub fn observe_step(&mut self, n: u64, poses: &[CachedPose]) -> Result<(), RobotError> {
        let t = self.desire(Clock::Step(n), poses)?;
        if let Law::Pair { .. } = &self.valid.config().law {
            let q = self.pair_q();
            let a = geometry(&q);
            let e = tracking_error(&self.pair_desired(), &a);
            self.error.copy_from_slice(&e);
        } else if let Law::Coordinates { .. } = &self.valid.config().law {
            shape::coordinates(&self.points, &mut self.coords);
            shape::error(&self.pd, &self.coords, &mut self.error);
        }
        self.t = t;
        Ok(())
    }

    /// Points, desired formation, returns the time.
    #[allow(clippy::needless_range_loop)]
    fn desire(&mut self, clock: Clock, poses: &[CachedPose]) -> Result<f64, RobotError> {
        let cfg = self.valid.config();
        let (t, (c, v)) = match clock {
            Clock::Step(n) => (n as f64 * cfg.step, self.stepper.at(n)),
            Clock::Time(t) => (t, cfg.trajectory.eval(t)),
        };
        // Slices of one length: the loop's index checks fold away.
        let n = self.points.len();
        let (points, kin, poses) = (&mut self.points[..n], &self.kin[..n], &poses[..n]);
        for i in 0..n {
            points[i] = kin[i].point(&poses[i]);
        }
        if !self
            .points
            .iter()
            .all(|p| p[0].is_finite() && p[1].is_finite())
        {
            return Err(RobotError::Diverged {
                time: t,
                what: "a robot's position",
            });
        }
        match &cfg.law {
            Law::Pair {
                distance, bearing, ..
            } => {
                let (d, dd) = distance.eval(t);
                let (b, bd) = bearing.eval(t);
                self.pd[..4].copy_from_slice(&[c[0], c[1], d, b]);
                self.pd_dot[..4].copy_from_slice(&[v[0], v[1], dd, bd]);
                // The desired points `c ∓ (D/2)(cos Φ, sin Φ)` (`formation::points`), with
                // the bearing's sine and cosine kept while it does not change.
                if b != self.bearing_sc.0 {
                    let (sn, cs) = b.sin_cos();
                    self.bearing_sc = (b, sn, cs);
                }
                let (_, sn, cs) = self.bearing_sc;
                let (hx, hy) = (0.5 * d * cs, 0.5 * d * sn);
                self.desired[0] = [c[0] - hx, c[1] - hy];
                self.desired[1] = [c[0] + hx, c[1] + hy];
            }
            Law::Coordinates { target, .. } => {
                let h = target.heading(v, cfg.trajectory.accel(t), self.theta);
                self.theta = h.theta;
                target.desired(c, v, h, &mut self.pd, &mut self.pd_dot, &mut self.desired);
            }
            Law::Slots { target, .. } => {
                let h = target.heading(v, cfg.trajectory.accel(t), self.theta);
                self.theta = h.theta;
                target.slots(c, v, h, &mut self.desired, &mut self.desired_velocity);
            }
        }
        Ok(t)
    }

    #[inline]
    fn pair_q(&self) -> [f64; 4] {
        [
            self.points[0][0],
            self.points[0][1],
            self.points[1][0],
            self.points[1][1],
        ]
    }

    #[inline]
    fn pair_desired(&self) -> FormationState {
        FormationState {
            xc: self.pd[0],
            yc: self.pd[1],
            distance: self.pd[2],
            bearing: self.pd[3],
        }
    }

    #[allow(clippy::needless_range_loop)]
    fn control(
        &mut self,
        clock: Clock,
        poses: &[CachedPose],
        twists: &[(f64, f64)],
    ) -> Result<(), RobotError> {
        let t = self.desire(clock, poses)?;
        self.t = t;
        let cfg = self.valid.config();
        match &cfg.law {
            Law::Pair { gains, .. } => {
                let q = self.pair_q();
                // The error of eq. (7) without `geometry`'s atan2: the bearing error comes
                // from the desired direction's cached sine and cosine (`BearingError`).
                let (dx, dy) = (q[2] - q[0], q[3] - q[1]);
                let distance = (dx * dx + dy * dy).sqrt();
                let e = [
                    self.pd[0] - 0.5 * (q[0] + q[2]),
                    self.pd[1] - 0.5 * (q[1] + q[3]),
                    self.pd[2] - distance,
                    self.bearing_error.of(self.pd[3], dx, dy),
                ];
                if !(e.iter().all(|v| v.is_finite()) && self.pd_dot.iter().all(|v| v.is_finite())) {
                    return Err(RobotError::Diverged {
                        time: t,
                        what: "the desired formation or its error",
                    });
                }
                self.error[..4].copy_from_slice(&e);
                self.coords[2] = distance;
                let pd_dot = [
                    self.pd_dot[0],
                    self.pd_dot[1],
                    self.pd_dot[2],
                    self.pd_dot[3],
                ];
                let qd = control_law(&q, &e, &pd_dot, gains);
                self.nominal[0] = [qd[0], qd[1]];
                self.nominal[1] = [qd[2], qd[3]];
            }
            Law::Coordinates { gains, .. } => {
                shape::coordinates(&self.points, &mut self.coords);
                shape::error(&self.pd, &self.coords, &mut self.error);
                if !self.error.iter().all(|x| x.is_finite()) {
                    return Err(RobotError::Diverged {
                        time: t,
                        what: "the formation error",
                    });
                }
                shape::shape_law(
                    &self.points,
                    &self.error,
                    &self.pd_dot,
                    gains,
                    &mut self.nominal,
                );
            }
            Law::Slots { gains, .. } => {
                slots_law(
                    &self.points,
                    &self.desired,
                    &self.desired_velocity,
                    gains,
                    &mut self.nominal,
                );
                if !self
                    .nominal
                    .iter()
                    .all(|u| u[0].is_finite() && u[1].is_finite())
                {
                    return Err(RobotError::Diverged {
                        time: t,
                        what: "the desired formation",
                    });
                }
            }
        }
        let n = self.velocity.len();
        self.velocity[..n].copy_from_slice(&self.nominal[..n]);
        self.filter = None;
        if let Some(f) = &cfg.safety {
            // What each robot would realise of its nominal command: the QP starts from a
            // reachable nominal, and only a barrier can make it act.
            for (i, u) in self.velocity.iter_mut().enumerate() {
                *u = self.kin[i].realise(&poses[i], *u, self.steer[i]);
            }
            self.filter_robots.clear();
            for (i, (k, pose)) in self.kin.iter().zip(poses).enumerate() {
                let (v, w) = twists.get(i).copied().unwrap_or((0.0, 0.0));
                let pv = k.forward(pose, v, w);
                let (p, tau) = (self.points[i], self.horizons[i]);
                self.filter_robots.push(FilterRobot {
                    point: [p[0] + tau * pv[0], p[1] + tau * pv[1]],
                    radius: self.radii[i],
                    max_speed: self.speeds[i],
                });
            }
            let (kin, steer, vel) = (&self.kin, &self.steer, &self.velocity);
            let forward: Vec<bool> = (0..self.points.len())
                .map(|i| kin[i].inverse(&poses[i], vel[i]).0 >= 0.0)
                .collect();
            let reach = |i: usize| kin[i].reach(&poses[i], steer[i], forward[i]);
            let out = f.apply(&self.filter_robots, reach, &mut self.velocity, &mut self.ws);
            self.filter = Some(out);
        }
        let n = self.commands.len();
        let (commands, kin, poses, velocity, steer) = (
            &mut self.commands[..n],
            &self.kin[..n],
            &poses[..n],
            &self.velocity[..n],
            &mut self.steer[..n],
        );
        for i in 0..n {
            let u = velocity[i];
            let (v, w) = kin[i].inverse(&poses[i], u);
            if let Kinematics::Steered(m) = &kin[i] {
                steer[i] = m.steer(v, w, steer[i], self.limit_speed).delta;
            }
            commands[i] = Command {
                v,
                w,
                point_velocity: u,
            };
        }
        Ok(())
    }

    /// Time of the last update \[s\].
    #[inline]
    #[must_use]
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Each robot's command from the last update.
    #[inline]
    #[must_use]
    pub fn commands(&self) -> &[Command] {
        &self.commands
    }

    /// The measured points P \[m\].
    #[inline]
    #[must_use]
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Each robot's desired point `P_i,d` \[m\].
    #[inline]
    #[must_use]
    pub fn desired(&self) -> &[[f64; 2]] {
        &self.desired
    }

    /// The law's nominal point velocities, before the filter \[m/s\].
    #[inline]
    #[must_use]
    pub fn nominal(&self) -> &[[f64; 2]] {
        &self.nominal
    }

    /// The pair law's variables at the last update (`None` for the N-robot laws). The
    /// measured state is formed here (its bearing needs an `atan2`).
    #[must_use]
    pub fn pair_state(&self) -> Option<PairState> {
        match &self.valid.config().law {
            Law::Pair { .. } => Some(PairState {
                desired: self.pair_desired(),
                actual: geometry(&self.pair_q()),
                error: [self.error[0], self.error[1], self.error[2], self.error[3]],
            }),
            _ => None,
        }
    }

    /// The law's coordinate errors `p_d − p` (pair: 4; coordinates: `2N`; slots: none).
    #[inline]
    #[must_use]
    pub fn law_error(&self) -> &[f64] {
        &self.error
    }

    /// The pair's measured distance D of the last control update \[m\].
    #[inline]
    #[must_use]
    pub fn pair_distance(&self) -> Option<f64> {
        matches!(self.valid.config().law, Law::Pair { .. }).then(|| self.coords[2])
    }

    /// What the filter did at the last update (`None` with the filter off).
    #[inline]
    #[must_use]
    pub fn filter(&self) -> Option<&FilterOutcome> {
        self.filter.as_ref()
    }

    /// The steering reference last commanded to robot `i` \[rad\] (`None` for a
    /// differential robot).
    #[inline]
    #[must_use]
    pub fn steering(&self, i: usize) -> Option<f64> {
        matches!(self.kin[i], Kinematics::Steered(_)).then(|| self.steer[i])
    }

    /// Whether the filter changed robot `i`'s command at the last update.
    #[inline]
    #[must_use]
    pub fn held(&self, i: usize) -> bool {
        self.filter.is_some() && self.ws.held(i)
    }
}
