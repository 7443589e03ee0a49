//! What a run measured and the verdict: one [`Summary`] for every law, built by one
//! [`Evaluator`] from the controller's updates, in simulation and on live robots alike.
//!
//! The verdict of every run holds these checks:
//! * **tracking**: every robot's `|P_i − P_i,d|` after the settling time is at most
//!   `max_tracking_error` (the formation was reached);
//! * **no collision**: no two bodies ever overlapped;
//! * **no stall**: no robot held by the safety filter stayed stuck for `stall_time`: away
//!   from its slot (beyond `max_tracking_error`), never getting [`PROGRESS`] closer to it
//!   than at its last progress (a level that follows the error up while the robot is pushed
//!   away, so a robot that makes way and comes back progresses as it returns), and never
//!   moving more than [`MOTION`] (a robot pushed aside by traffic is not stuck; a deadlocked
//!   one is);
//! * **filter feasible** (filter on): every period's QP was solved (none infeasible or
//!   unconverged);
//! * **limits**: no robot had its limits active (voltage or steering limited, or speed
//!   scaled down) in more than `max_limits_fraction` of the control periods;
//!
//! plus the pair law's singular check and each optional threshold the configuration sets.

use serde::{Deserialize, Serialize};

use super::{ValidFormation, SINGULAR_DISTANCE};
use crate::controller::FormationController;
use crate::kinds::{Kind, Kinematics};
use crate::kinematics::CachedPose;
use crate::law::{FormationKind, Law, LawName};
use crate::neighbours::NeighbourGrid;
use crate::safety::QpStatus;

/// A fall of the tracking error \[m\] that counts as progress for the stall check.
pub const PROGRESS: f64 = 0.005;

/// A robot whose point moved this far \[m\] since the last progress is not stuck.
pub const MOTION: f64 = 0.05;

/// RMS and max |error| of one variable.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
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

/// The pair law's four formation variables' error statistics.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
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

/// Centroid errors of the N-robot laws.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CentroidErrors {
    /// x_C \[m\].
    pub xc: ErrorStats,
    /// y_C \[m\].
    pub yc: ErrorStats,
}

/// The pair law's part of the summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairErrors {
    /// Error statistics of `(x_C, y_C, D, Φ_C)`.
    pub errors: FormationErrors,
    /// Minimum distance between the controlled points P, i.e. min D \[m\].
    pub min_point_distance_m: f64,
    /// Sum of the two body radii: closer than this is a collision \[m\].
    pub collision_distance_m: f64,
    /// First time D fell below [`SINGULAR_DISTANCE`], if it did \[s\].
    pub singular_time_s: Option<f64>,
}

/// The N-robot laws' part of the summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeErrors {
    /// The centroid's errors.
    pub errors: CentroidErrors,
    /// Coordinates law: max |error| of the coordinates after settling (`x_C, y_C`, then
    /// `D_i, Φ_i`); slots law: the centroid's two.
    pub coordinate_max_after_settling: Vec<f64>,
}

/// The per-law part of the summary (flattened into it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum LawErrors {
    /// [`Law::Pair`].
    Pair(PairErrors),
    /// [`Law::Coordinates`] and [`Law::Slots`].
    Shape(ShapeErrors),
}

/// One robot's tracking of `|P_i − P_i,d|`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotStats {
    /// Name.
    pub name: String,
    /// Kind.
    pub kind: Kind,
    /// RMS over the run \[m\].
    pub rms: f64,
    /// Max over the run \[m\].
    pub max_abs: f64,
    /// RMS after settling \[m\].
    pub rms_after_settling: f64,
    /// Max after settling \[m\].
    pub max_abs_after_settling: f64,
    /// At the end of the run \[m\].
    pub final_error_m: f64,
    /// Fraction of control updates with one of its voltage or steering limits active.
    pub saturation_fraction: f64,
    /// Fraction of control updates with one of its limits active (saturated, or its speed
    /// references scaled down).
    pub limits_fraction: f64,
    /// Fraction of control updates in which the safety filter changed its command.
    pub filter_fraction: f64,
    /// It stalled (see the module docs).
    pub stalled: bool,
}

/// How many control periods ended in each QP status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct QpCounts {
    /// No barrier violated: the nominal commands passed.
    pub inactive: usize,
    /// Solved.
    pub solved: usize,
    /// Stopped at the sweep limit on a feasible problem.
    pub unconverged: usize,
    /// Infeasible (relaxed to no further approach).
    pub infeasible: usize,
}

/// What the safety filter did over the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafetyStats {
    /// Margin \[m\].
    pub margin_m: f64,
    /// γ \[1/s\].
    pub gamma: f64,
    /// The deadlock rule.
    pub deadlock: crate::safety::Deadlock,
    /// Periods by QP status.
    pub qp: QpCounts,
    /// Fraction of control updates where it changed a command.
    pub active_fraction: f64,
    /// Largest change it made, `sqrt(Σ|u_i − û_i|²)` \[m/s\].
    pub max_correction_mps: f64,
    /// Most Hildreth sweeps in one period.
    pub max_sweeps: usize,
    /// Most barrier rows in one period's QP.
    pub max_barrier_rows: usize,
    /// First time a period was infeasible or unconverged \[s\].
    pub first_failure_time_s: Option<f64>,
}

/// Robots that stalled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StallStats {
    /// The stall time of the check \[s\].
    pub stall_time_s: f64,
    /// Names of the robots that stalled.
    pub stalled: Vec<String>,
    /// When the first stall was detected \[s\].
    pub first_stall_time_s: Option<f64>,
}

/// What a check is about (its JSON value is the snake-case name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckCode {
    /// No two bodies overlapped.
    NoCollision,
    /// The pair's points never met.
    NotSingular,
    /// Every robot reached and held its slot.
    Tracking,
    /// No robot stalled.
    NoStall,
    /// Every QP was solved.
    FilterFeasible,
    /// No robot's limits were active most of the time.
    Limits,
    /// Pair: the centroid threshold.
    PositionError,
    /// The distance threshold.
    DistanceError,
    /// The bearing threshold.
    BearingError,
    /// The saturation threshold.
    Saturation,
    /// A live run: every robot's odometry was fresh in all but a small share of the
    /// control periods.
    OdometryFresh,
    /// A live run: no robot's odometry was lost for good.
    NoRobotLost,
}

/// One verdict check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// What is checked, in words.
    pub name: String,
    /// What it is about.
    pub code: CheckCode,
    /// Measured value.
    pub value: f64,
    /// Limit (the check passes when `value <= limit`, or `value > limit` for distances).
    pub limit: f64,
    /// Outcome.
    pub pass: bool,
}

/// The verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every check passed.
    Pass,
    /// Some check failed.
    Fail,
}

impl Verdict {
    /// `"pass"` or `"fail"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Pass => "pass",
            Self::Fail => "fail",
        }
    }
}

/// What a run measured, evaluated at every control update, and its verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The law.
    pub law: LawName,
    /// `"pair"` or `"shape"` (either N-robot law).
    pub formation: FormationKind,
    /// Each robot's tracking, in scenario order.
    pub robots: Vec<RobotStats>,
    /// The law's own errors.
    #[serde(flatten)]
    pub law_errors: LawErrors,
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
    /// Fraction of control updates where the safety filter changed a command (0 off).
    pub safety_active_fraction: f64,
    /// Largest change it made \[m/s\] (0 off).
    pub safety_max_correction_mps: f64,
    /// The filter's record (`None` off).
    pub safety: Option<SafetyStats>,
    /// Robots that stalled.
    pub stall: StallStats,
    /// Fraction of control updates with some actuator's limit active.
    pub saturation_fraction: f64,
    /// Fraction of control updates where some robot's references were scaled down.
    pub reference_scaled_fraction: f64,
    /// The largest robot's [`RobotStats::limits_fraction`].
    pub limits_active_fraction: f64,
    /// Settling time of the `_after_settling` statistics \[s\].
    pub settling_time_s: f64,
    /// The checks behind the verdict.
    pub checks: Vec<Check>,
    /// Every check passed.
    pub passed: bool,
    /// The verdict.
    pub verdict: Verdict,
    /// Control updates that commanded the robots.
    pub control_updates: usize,
    /// Integration steps.
    pub steps: usize,
}

#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct Acc {
    sum2: f64,
    max: f64,
    sum2_s: f64,
    max_s: f64,
    n: usize,
    n_s: usize,
    last: f64,
}

impl Acc {
    #[inline]
    pub(crate) fn add(&mut self, e: f64, settled: bool) {
        let e2 = e * e;
        self.sum2 += e2;
        self.max = self.max.max(e.abs());
        self.n += 1;
        self.last = e;
        if settled {
            self.sum2_s += e2;
            self.max_s = self.max_s.max(e.abs());
            self.n_s += 1;
        }
    }
    /// [`Acc::add`] of `√e2` (≥ 0), with the square root taken only for a new maximum.
    #[inline]
    pub(crate) fn add_sq(&mut self, e2: f64, settled: bool) {
        self.sum2 += e2;
        if e2 > self.max * self.max {
            self.max = e2.sqrt();
        }
        self.n += 1;
        self.last = e2;
        if settled {
            self.sum2_s += e2;
            if e2 > self.max_s * self.max_s {
                self.max_s = e2.sqrt();
            }
            self.n_s += 1;
        }
    }

    pub(crate) fn stats(&self) -> ErrorStats {
        let rms = |s: f64, n: usize| if n > 0 { (s / n as f64).sqrt() } else { 0.0 };
        ErrorStats {
            rms: rms(self.sum2, self.n),
            max_abs: self.max,
            rms_after_settling: rms(self.sum2_s, self.n_s),
            max_abs_after_settling: self.max_s,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Stall {
    best: f64,
    since: f64,
    at: [f64; 2],
}

/// Builds a [`Summary`] from control updates: [`Evaluator::record`] at every control
/// instant, [`Evaluator::commanded`] whenever the commands went out, [`Evaluator::finish`]
/// at the end. The simulator and the live ROS 2 node both use it.
#[derive(Debug, Clone)]
pub struct Evaluator {
    law: LawName,
    names: Vec<String>,
    kinds: Vec<Kind>,
    kin: Vec<Kinematics>,
    radii: Vec<f64>,
    rmax: f64,
    settling_time: f64,
    thresholds: super::Thresholds,
    filter_on: bool,
    filter_params: Option<crate::safety::SafetyFilter>,
    // Per law.
    acc: Vec<Acc>,
    centroid: [Acc; 2],
    min_point: f64,
    singular: Option<f64>,
    // Per robot.
    robot: Vec<Acc>,
    sat: Vec<usize>,
    lim: Vec<usize>,
    held: Vec<usize>,
    stall: Vec<Stall>,
    stalled: Vec<bool>,
    first_stall: Option<f64>,
    // Distances.
    bodies: Vec<[f64; 2]>,
    grid: NeighbourGrid,
    min_d2: f64,
    min_t: f64,
    pair: (usize, usize),
    min_clear: f64,
    first: bool,
    // Counts.
    n_ctl: usize,
    n_sat: usize,
    n_scaled: usize,
    n_safe: usize,
    max_corr: f64,
    qp: QpCounts,
    max_sweeps: usize,
    max_rows: usize,
    first_failure: Option<f64>,
}

impl Evaluator {
    /// Nothing measured yet.
    #[must_use]
    pub fn new(valid: &ValidFormation) -> Self {
        let cfg = valid.config();
        let n = cfg.robots.len();
        let kin: Vec<Kinematics> = cfg
            .robots
            .iter()
            .map(|r| r.kinematics(cfg.control_period))
            .collect();
        let radii: Vec<f64> = cfg.robots.iter().map(|r| r.radius()).collect();
        let m = match &cfg.law {
            Law::Pair { .. } => 4,
            Law::Coordinates { .. } => 2 * n,
            Law::Slots { .. } => 0,
        };
        Self {
            law: cfg.law.name(),
            names: cfg.robots.iter().map(|r| r.name().to_string()).collect(),
            kinds: cfg.robots.iter().map(|r| r.kind()).collect(),
            kin,
            rmax: radii.iter().copied().fold(0.0, f64::max),
            radii,
            settling_time: cfg.settling_time,
            thresholds: cfg.thresholds,
            filter_on: cfg.safety.is_some(),
            filter_params: cfg.safety,
            acc: vec![Acc::default(); m],
            centroid: [Acc::default(); 2],
            min_point: f64::INFINITY,
            singular: None,
            robot: vec![Acc::default(); n],
            sat: vec![0; n],
            lim: vec![0; n],
            held: vec![0; n],
            stall: vec![
                Stall {
                    best: f64::INFINITY,
                    since: 0.0,
                    at: [f64::INFINITY; 2],
                };
                n
            ],
            stalled: vec![false; n],
            first_stall: None,
            bodies: vec![[0.0; 2]; n],
            grid: NeighbourGrid::new(),
            min_d2: f64::INFINITY,
            min_t: 0.0,
            pair: (0, 1.min(n.saturating_sub(1))),
            min_clear: f64::INFINITY,
            first: true,
            n_ctl: 0,
            n_sat: 0,
            n_scaled: 0,
            n_safe: 0,
            max_corr: 0.0,
            qp: QpCounts::default(),
            max_sweeps: 0,
            max_rows: 0,
            first_failure: None,
        }
    }

    /// One control instant at time `t` \[s\]: the controller's last update for the robots
    /// at `poses` (errors, tracking, distances).
    pub fn record(&mut self, t: f64, ctl: &FormationController<'_>, poses: &[CachedPose]) {
        if self.law == LawName::Pair && !self.filter_on {
            self.record_pair(t, ctl, poses);
            return;
        }
        let settled = t >= self.settling_time;
        let e = ctl.law_error();
        match self.law {
            LawName::Pair => {
                for (a, &x) in self.acc.iter_mut().zip(e) {
                    a.add(x, settled);
                }
                if let Some(d) = ctl.pair_distance() {
                    self.min_point = self.min_point.min(d);
                    if d < SINGULAR_DISTANCE && self.singular.is_none() {
                        self.singular = Some(t);
                    }
                }
            }
            LawName::Coordinates => {
                for (a, &x) in self.acc.iter_mut().zip(e) {
                    a.add(x, settled);
                }
                self.centroid[0].add(e[0], settled);
                self.centroid[1].add(e[1], settled);
            }
            LawName::Slots => {
                let n = ctl.points().len() as f64;
                let (mut ex, mut ey) = (0.0, 0.0);
                for (p, d) in ctl.points().iter().zip(ctl.desired()) {
                    ex += (d[0] - p[0]) / n;
                    ey += (d[1] - p[1]) / n;
                }
                self.centroid[0].add(ex, settled);
                self.centroid[1].add(ey, settled);
            }
        }
        let tol = self.thresholds.max_tracking_error;
        for (i, ((a, p), d)) in self
            .robot
            .iter_mut()
            .zip(ctl.points())
            .zip(ctl.desired())
            .enumerate()
        {
            let (ex, ey) = (p[0] - d[0], p[1] - d[1]);
            let e2 = ex * ex + ey * ey;
            a.add_sq(e2, settled);
            if !self.filter_on {
                // Only robots held by the filter can stall.
                continue;
            }
            let err = e2.sqrt();
            // Progress: 5 mm closer than the error at the last progress (which follows the
            // error up while the robot is pushed away), or within the tracking limit; a
            // robot that moves (is pushed aside, makes way) is not stuck either.
            let s = &mut self.stall[i];
            let (mx, my) = (p[0] - s.at[0], p[1] - s.at[1]);
            let moved = mx * mx + my * my > MOTION * MOTION;
            if err <= tol || err <= s.best - PROGRESS || moved {
                s.best = err;
                s.since = t;
                s.at = *p;
            } else if err > s.best {
                s.best = err;
            }
        }
        self.distances(t, poses);
    }

    /// [`Evaluator::record`] of the pair law without the filter (the paper's system and its
    /// Monte Carlo), the same statistics in straight-line code: two robots, one pair.
    fn record_pair(&mut self, t: f64, ctl: &FormationController<'_>, poses: &[CachedPose]) {
        let settled = t >= self.settling_time;
        let e = ctl.law_error();
        let (e, acc) = (&e[..4], &mut self.acc[..4]);
        for k in 0..4 {
            acc[k].add(e[k], settled);
        }
        if let Some(d) = ctl.pair_distance() {
            self.min_point = self.min_point.min(d);
            if d < SINGULAR_DISTANCE && self.singular.is_none() {
                self.singular = Some(t);
            }
        }
        let (p, d) = (&ctl.points()[..2], &ctl.desired()[..2]);
        let robot = &mut self.robot[..2];
        for k in 0..2 {
            let (ex, ey) = (p[k][0] - d[k][0], p[k][1] - d[k][1]);
            robot[k].add_sq(ex * ex + ey * ey, settled);
        }
        let (b0, b1) = (self.kin[0].body(&poses[0]), self.kin[1].body(&poses[1]));
        self.bodies[0] = b0;
        self.bodies[1] = b1;
        let (dx, dy) = (b0[0] - b1[0], b0[1] - b1[1]);
        let d2 = dx * dx + dy * dy;
        if d2 < self.min_d2 {
            (self.min_d2, self.min_t, self.pair) = (d2, t, (0, 1));
        }
        let reach = self.min_clear + self.radii[0] + self.radii[1];
        if !(reach > 0.0 && d2 >= reach * reach) {
            self.min_clear = self
                .min_clear
                .min(d2.sqrt() - self.radii[0] - self.radii[1]);
        }
        self.first = false;
    }

    /// Body distances at one instant: the closest pair and the smallest clearance.
    fn distances(&mut self, t: f64, poses: &[CachedPose]) {
        let n = poses.len();
        for ((b, k), p) in self.bodies.iter_mut().zip(&self.kin).zip(poses) {
            *b = k.body(p);
        }
        let visit = |i: usize, j: usize, d2: f64, s: &mut Self| {
            let (i, j) = (i.min(j), i.max(j));
            if d2 < s.min_d2 {
                (s.min_d2, s.min_t, s.pair) = (d2, t, (i, j));
            }
            // A square root only for a pair that can lower the smallest clearance.
            let reach = s.min_clear + s.radii[i] + s.radii[j];
            if reach > 0.0 && d2 >= reach * reach {
                return;
            }
            s.min_clear = s.min_clear.min(d2.sqrt() - s.radii[i] - s.radii[j]);
        };
        if n <= 12 || self.first {
            self.first = false;
            for i in 0..n {
                for j in i + 1..n {
                    let (bi, bj) = (self.bodies[i], self.bodies[j]);
                    let (dx, dy) = (bi[0] - bj[0], bi[1] - bj[1]);
                    let d2 = dx * dx + dy * dy;
                    visit(i, j, d2, self);
                }
            }
            return;
        }
        // Only pairs that could lower a running minimum: closer than the smallest distance
        // so far, or than the smallest clearance plus the two largest radii.
        let radius = self
            .min_d2
            .sqrt()
            .max(self.min_clear + 2.0 * self.rmax)
            .max(1e-9);
        let bodies = std::mem::take(&mut self.bodies);
        let mut grid = std::mem::take(&mut self.grid);
        grid.build(&bodies, radius);
        let mut found: Vec<(usize, usize, f64)> = Vec::new();
        grid.for_each_pair(&bodies, radius, |i, j, d2| found.push((i, j, d2)));
        // Deterministic order whatever the grid's: by pair index.
        found.sort_unstable_by_key(|&(i, j, _)| (i.min(j), i.max(j)));
        for (i, j, d2) in found {
            visit(i, j, d2, self);
        }
        self.bodies = bodies;
        self.grid = grid;
    }

    /// The commands of the last update went out: `flags[i] = (saturated, scaled)` of each
    /// robot's actuators (all false when unknown, on a live robot).
    pub fn commanded(&mut self, ctl: &FormationController<'_>, flags: &[(bool, bool)]) {
        let t = ctl.time();
        self.n_ctl += 1;
        let (mut sat, mut scaled) = (false, false);
        for (i, &(s, c)) in flags.iter().enumerate() {
            sat |= s;
            scaled |= c;
            self.sat[i] += usize::from(s);
            self.lim[i] += usize::from(s || c);
        }
        self.n_sat += usize::from(sat);
        self.n_scaled += usize::from(scaled);
        if let Some(f) = ctl.filter() {
            self.n_safe += usize::from(f.active());
            self.max_corr = self.max_corr.max(f.correction);
            self.max_sweeps = self.max_sweeps.max(f.sweeps);
            self.max_rows = self.max_rows.max(f.barrier_rows);
            match f.status {
                QpStatus::Inactive => self.qp.inactive += 1,
                QpStatus::Solved => self.qp.solved += 1,
                QpStatus::Unconverged => self.qp.unconverged += 1,
                QpStatus::Infeasible => self.qp.infeasible += 1,
            }
            if matches!(f.status, QpStatus::Unconverged | QpStatus::Infeasible)
                && self.first_failure.is_none()
            {
                self.first_failure = Some(t);
            }
        }
        if !self.filter_on {
            return;
        }
        let stall_time = self.thresholds.stall_time;
        for i in 0..self.stall.len() {
            let held = ctl.held(i);
            self.held[i] += usize::from(held);
            if held && t - self.stall[i].since >= stall_time && !self.stalled[i] {
                self.stalled[i] = true;
                self.first_stall.get_or_insert(t);
            }
        }
    }

    /// Control updates that commanded the robots so far.
    #[inline]
    #[must_use]
    pub fn updates(&self) -> usize {
        self.n_ctl
    }

    /// The summary and its verdict; `steps` is reported as is.
    #[must_use]
    pub fn finish(&self, steps: usize) -> Summary {
        let per = |k: usize| k as f64 / self.n_ctl.max(1) as f64;
        let th = &self.thresholds;
        let robots: Vec<RobotStats> = (0..self.names.len())
            .map(|i| {
                let st = self.robot[i].stats();
                RobotStats {
                    name: self.names[i].clone(),
                    kind: self.kinds[i],
                    rms: st.rms,
                    max_abs: st.max_abs,
                    rms_after_settling: st.rms_after_settling,
                    max_abs_after_settling: st.max_abs_after_settling,
                    final_error_m: self.robot[i].last.sqrt(),
                    saturation_fraction: per(self.sat[i]),
                    limits_fraction: per(self.lim[i]),
                    filter_fraction: per(self.held[i]),
                    stalled: self.stalled[i],
                }
            })
            .collect();
        let saturation_fraction = per(self.n_sat);
        let min_body = self.min_d2.sqrt();
        let mut checks = Vec::new();
        let law_errors = match self.law {
            LawName::Pair => {
                let acc = &self.acc;
                let errors = FormationErrors {
                    xc: acc[0].stats(),
                    yc: acc[1].stats(),
                    distance: acc[2].stats(),
                    bearing: acc[3].stats(),
                };
                let collision_distance = self.radii[0] + self.radii[1];
                checks.push(Check {
                    name: "no collision (min body distance > sum of radii) [m]".into(),
                    code: CheckCode::NoCollision,
                    value: min_body,
                    limit: collision_distance,
                    pass: min_body >= collision_distance,
                });
                if self.singular.is_some() {
                    checks.push(Check {
                        name: "min D above the singular distance [m]".into(),
                        code: CheckCode::NotSingular,
                        value: self.min_point,
                        limit: SINGULAR_DISTANCE,
                        pass: false,
                    });
                }
                LawErrors::Pair(PairErrors {
                    errors,
                    min_point_distance_m: self.min_point,
                    collision_distance_m: collision_distance,
                    singular_time_s: self.singular,
                })
            }
            LawName::Coordinates | LawName::Slots => {
                checks.push(Check {
                    name: "no collision (min clearance between bodies > 0) [m]".into(),
                    code: CheckCode::NoCollision,
                    value: self.min_clear,
                    limit: 0.0,
                    pass: self.min_clear >= 0.0,
                });
                let coordinate_max_after_settling = if self.law == LawName::Coordinates {
                    self.acc
                        .iter()
                        .map(|a| a.stats().max_abs_after_settling)
                        .collect()
                } else {
                    self.centroid
                        .iter()
                        .map(|a| a.stats().max_abs_after_settling)
                        .collect()
                };
                LawErrors::Shape(ShapeErrors {
                    errors: CentroidErrors {
                        xc: self.centroid[0].stats(),
                        yc: self.centroid[1].stats(),
                    },
                    coordinate_max_after_settling,
                })
            }
        };
        let collision = match &law_errors {
            LawErrors::Pair(p) => min_body < p.collision_distance_m,
            LawErrors::Shape(_) => self.min_clear < 0.0,
        };
        let worst = robots
            .iter()
            .map(|r| r.max_abs_after_settling)
            .fold(0.0, f64::max);
        checks.push(Check {
            name: "tracking: max |P_i - P_i,d| after settling, every robot [m]".into(),
            code: CheckCode::Tracking,
            value: worst,
            limit: th.max_tracking_error,
            pass: worst <= th.max_tracking_error,
        });
        let stalled: Vec<String> = robots
            .iter()
            .filter(|r| r.stalled)
            .map(|r| r.name.clone())
            .collect();
        checks.push(Check {
            name: format!(
                "no stall (robots held by the filter without progress for {} s)",
                th.stall_time
            ),
            code: CheckCode::NoStall,
            value: stalled.len() as f64,
            limit: 0.0,
            pass: stalled.is_empty(),
        });
        let safety = self.filter_params.map(|f| SafetyStats {
            margin_m: f.margin(),
            gamma: f.gamma(),
            deadlock: f.deadlock(),
            qp: self.qp,
            active_fraction: per(self.n_safe),
            max_correction_mps: self.max_corr,
            max_sweeps: self.max_sweeps,
            max_barrier_rows: self.max_rows,
            first_failure_time_s: self.first_failure,
        });
        if self.filter_on {
            let bad = self.qp.infeasible + self.qp.unconverged;
            checks.push(Check {
                name: "filter feasible (infeasible + unconverged periods)".into(),
                code: CheckCode::FilterFeasible,
                value: bad as f64,
                limit: 0.0,
                pass: bad == 0,
            });
        }
        let limits = robots.iter().map(|r| r.limits_fraction).fold(0.0, f64::max);
        checks.push(Check {
            name: "limits active, every robot (fraction of control periods)".into(),
            code: CheckCode::Limits,
            value: limits,
            limit: th.max_limits_fraction,
            pass: limits <= th.max_limits_fraction,
        });
        let mut lim = |name: &str, code: CheckCode, value: f64, limit: Option<f64>| {
            if let Some(limit) = limit {
                checks.push(Check {
                    name: name.to_string(),
                    code,
                    value,
                    limit,
                    pass: value <= limit,
                });
            }
        };
        match &law_errors {
            LawErrors::Pair(p) => {
                let e = &p.errors;
                lim(
                    "max |e_xc|, |e_yc| after settling [m]",
                    CheckCode::PositionError,
                    e.xc.max_abs_after_settling.max(e.yc.max_abs_after_settling),
                    th.max_position_error,
                );
                lim(
                    "max |e_D| after settling [m]",
                    CheckCode::DistanceError,
                    e.distance.max_abs_after_settling,
                    th.max_distance_error,
                );
                lim(
                    "max |e_Phi| after settling [rad]",
                    CheckCode::BearingError,
                    e.bearing.max_abs_after_settling,
                    th.max_bearing_error,
                );
            }
            LawErrors::Shape(s) => {
                let worst = |parity: usize| {
                    if self.law != LawName::Coordinates {
                        return None;
                    }
                    Some(
                        s.coordinate_max_after_settling
                            .iter()
                            .enumerate()
                            .filter(|(j, _)| *j >= 2 && j % 2 == parity)
                            .map(|(_, v)| *v)
                            .fold(0.0, f64::max),
                    )
                };
                if let Some(v) = worst(0) {
                    lim(
                        "max |e_D| after settling [m]",
                        CheckCode::DistanceError,
                        v,
                        th.max_distance_error,
                    );
                }
                if let Some(v) = worst(1) {
                    lim(
                        "max |e_Phi| after settling [rad]",
                        CheckCode::BearingError,
                        v,
                        th.max_bearing_error,
                    );
                }
            }
        }
        lim(
            "saturation fraction",
            CheckCode::Saturation,
            saturation_fraction,
            th.max_saturation_fraction,
        );
        let passed = checks.iter().all(|c| c.pass);
        Summary {
            law: self.law,
            formation: self.law.kind(),
            robots,
            law_errors,
            min_distance_m: min_body,
            min_distance_time_s: self.min_t,
            closest_pair: [
                self.names[self.pair.0].clone(),
                self.names[self.pair.1].clone(),
            ],
            min_clearance_m: self.min_clear,
            collision,
            safety_active_fraction: per(self.n_safe),
            safety_max_correction_mps: self.max_corr,
            safety,
            stall: StallStats {
                stall_time_s: th.stall_time,
                stalled,
                first_stall_time_s: self.first_stall,
            },
            saturation_fraction,
            reference_scaled_fraction: per(self.n_scaled),
            limits_active_fraction: limits,
            settling_time_s: self.settling_time,
            checks,
            passed,
            verdict: if passed { Verdict::Pass } else { Verdict::Fail },
            control_updates: self.n_ctl,
            steps,
        }
    }
}

impl Summary {
    /// The pair law's part.
    #[must_use]
    pub fn pair(&self) -> Option<&PairErrors> {
        match &self.law_errors {
            LawErrors::Pair(p) => Some(p),
            LawErrors::Shape(_) => None,
        }
    }

    /// The N-robot laws' part.
    #[must_use]
    pub fn shape(&self) -> Option<&ShapeErrors> {
        match &self.law_errors {
            LawErrors::Shape(s) => Some(s),
            LawErrors::Pair(_) => None,
        }
    }

    /// The worst robot's max `|P_i − P_i,d|` after settling \[m\].
    #[must_use]
    pub fn worst_tracking_m(&self) -> f64 {
        self.robots
            .iter()
            .map(|r| r.max_abs_after_settling)
            .fold(0.0, f64::max)
    }
}
