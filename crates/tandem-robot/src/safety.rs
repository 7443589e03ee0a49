//! The collision-avoidance safety filter: control barrier functions on the robots'
//! controlled points, bounded by what each robot's actuators can reach, solved as one QP per
//! control period, with a bounded deadlock-resolving rule and a status for every period.
//!
//! **Barrier.** Robot `i` is controlled at its point `P_i`, whose velocity `u_i` is the
//! command (a differential robot realises any `u_i` within its wheel limits, a steered robot
//! any within its curvature wedge). Its body, a disc of radius `r_i` centred `e_i` from `P_i`
//! (`e_i = |a|` for a differential robot, `|a − L/2|` for the steered kinds), lies inside
//! the disc of radius `ρ_i = r_i + e_i` around `P_i` whatever the heading. For each pair
//!
//! `h_ij = |P_i − P_j|² − (ρ_i + ρ_j + margin)²`,
//!
//! and the filter asks `ḣ_ij = 2 (P_i − P_j)·(u_i − u_j) ≥ −γ h_ij`, which keeps `h_ij ≥ 0`
//! forward invariant (Ames et al., "Control barrier function based quadratic programs for
//! safety critical systems", IEEE TAC 62(8), 2017, doi:10.1109/TAC.2016.2638961). This is
//! the Robotarium's single-integrator certificate (`si_barrier_cert`) on the points P. Its
//! row `2 (P_i − P_j)` vanishes only when `P_i = P_j`, which `h_ij ≥ 0` excludes: the
//! formulation is never singular (a barrier on the axle centres is: the axle cannot move
//! sideways, so its row vanishes when the heading is perpendicular to the separation).
//!
//! **Actuator bounds.** Each robot's `u_i` must lie in its reach polygon
//! ([`crate::kinds::Kinematics::reach`]): the wheel-speed diamond of a differential robot,
//! the steering wedge and speed limit of a steered one. So the filtered command is always
//! one the robot can realise, and `|u_i| ≤ v_i,max`.
//!
//! **QP.** `min Σ |u_i − û_i|²` subject to every barrier row and every bound row, solved by
//! Hildreth's dual coordinate ascent (exact for this identity-Hessian QP: each dual step is
//! an exact minimisation along one multiplier; Hildreth 1957, see Luenberger & Ye, *Linear and
//! Nonlinear Programming*, §14). While every `h_ij ≥ 0`, `u = 0` satisfies every row, so the
//! QP is feasible and Hildreth converges. When some `h_ij < 0` (the points are already
//! inside the margin) and the solver does not converge, the period is reported
//! [`QpStatus::Infeasible`] and the QP is solved again with those rows relaxed to
//! `ḣ_ij ≥ 0` (never approach further), which `u = 0` satisfies.
//!
//! **Only the pairs that can bind.** With `|u_i| ≤ v_i,max`, the row of a pair can only bind
//! if `γ h_ij ≤ 2 |P_i − P_j| (v_i,max + v_j,max)`: beyond the cut-off distance
//! `d* = (V + √(V² + γ² R²)) / γ` (`V` the two speeds' sum, `R` the pair's radius) it never
//! does, so a neighbour grid of cell `d*` ([`crate::neighbours`]) finds every row that
//! matters in O(N), and robots coupled to no violated row keep their command exactly.
//!
//! **Deadlock.** The plain QP stops two robots that meet head-on (their rows cancel the
//! approach and nothing turns them). [`Deadlock::RightHand`] adds, to the nominal command of
//! each robot held by a barrier, a push to the right of the direction towards the robot
//! holding it, proportional to its nominal approach speed: `p_i = g Σ_j (û_i·ê_ij)⁺ R(−π/2)
//! ê_ij`, clipped to `|p_i| ≤ g v_i,max`, then the QP is solved again. Both robots of a
//! head-on pair turn to their own right, so they pass each other (a consistent roundabout).
//! The push is perpendicular to the pair's row, so it does not fight the barrier, and it
//! cannot grow without bound: it is at most `g v_i,max`, and the final command is the QP's,
//! inside the reach polygon, so `|u_i| ≤ v_i,max` always.

use serde::{Deserialize, Serialize};

use crate::error::{finite, RobotError};
use crate::kinds::Reach;
use crate::neighbours::NeighbourGrid;

/// How the filter breaks deadlocks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case")]
pub enum Deadlock {
    /// The plain QP.
    None,
    /// A push to the right of the robots holding each robot back (see the module docs).
    RightHand {
        /// `g`: the push per unit of nominal approach speed, in \[0, 1\].
        gain: f64,
    },
}

/// How far ahead the barrier looks: each robot's actuators take a while to realise a new
/// command (the dead time and lag of its velocity loops), so the barrier is written on the
/// point each robot will have reached by then, `P̂_i = P_i + τ_i Ṗ_i` with `Ṗ_i` its measured
/// velocity (a predictor for the input delay).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Horizon {
    /// `τ_i` = the largest `h + T` of robot i's actuator plants (0 with ideal actuators).
    Auto,
    /// The same `τ` \[s\] for every robot.
    Fixed(f64),
}

/// The filter's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafetyFilter {
    margin: f64,
    gamma: f64,
    deadlock: Deadlock,
    horizon: Horizon,
    max_sweeps: usize,
}

/// What the QP did in one control period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum QpStatus {
    /// No barrier was violated by the nominal commands: they pass unchanged.
    #[default]
    Inactive,
    /// Solved: converged, or every row met to within 1e-4 m²/s at the sweep limit.
    Solved,
    /// The solver stopped at its sweep limit on a feasible problem; the last iterate is
    /// used.
    Unconverged,
    /// Some barrier was already negative and the rows could not all be met; the relaxed
    /// problem (no further approach) was solved instead.
    Infeasible,
}

/// What the filter did at one update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FilterOutcome {
    /// The QP's status.
    pub status: QpStatus,
    /// `sqrt(Σ |u_i − û_i|²)` \[m/s\].
    pub correction: f64,
    /// Hildreth sweeps made (all solves of the period).
    pub sweeps: usize,
    /// Barrier rows in the QP.
    pub barrier_rows: usize,
    /// Largest violation of a row at the solution \[m²/s\].
    pub max_violation: f64,
}

impl FilterOutcome {
    /// The filter changed some command.
    #[must_use]
    pub fn active(&self) -> bool {
        self.status != QpStatus::Inactive && self.correction > 0.0
    }
}

/// One robot as the filter sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterRobot {
    /// The point the barrier is written on \[m\]: P, or its prediction `P̂` ([`Horizon`]).
    pub point: [f64; 2],
    /// `ρ`: the radius around P that holds the body \[m\].
    pub radius: f64,
    /// `v_max`: the largest reachable speed of P \[m/s\].
    pub max_speed: f64,
}

const NONE: usize = usize::MAX;

/// The largest violation of a row at a solution \[m²/s\] (a barrier row's `2 d·(u_i − u_j)`:
/// 1e-4 is a relative velocity of about 0.1 mm/s at the barrier, far below what the margin
/// absorbs), beyond which a period whose solver stopped at its sweep limit is not solved.
const MAX_VIOLATION: f64 = 1e-4;

/// Over-relaxation of Hildreth's dual steps, in (0, 2): coordinate ascent with relaxation
/// converges for any such factor (Luenberger & Ye §14), and above 1 it needs far fewer sweeps
/// on the nearly parallel rows of a dense fleet.
const OMEGA: f64 = 1.5;

#[derive(Debug, Clone, Copy)]
struct Row {
    /// Identity across control periods: the pair `(min, max)` of a barrier row, the robot and
    /// the polygon side of a bound row (for warm starts).
    key: u64,
    i: usize,
    j: usize,
    gi: [f64; 2],
    gj: [f64; 2],
    b: f64,
    norm2: f64,
    barrier: bool,
}

impl Row {
    /// `a u − b`: ≥ 0 when the row holds.
    #[inline]
    fn slack(&self, u: &[[f64; 2]]) -> f64 {
        let mut s = self.gi[0] * u[self.i][0] + self.gi[1] * u[self.i][1] - self.b;
        if self.j != NONE {
            s += self.gj[0] * u[self.j][0] + self.gj[1] * u[self.j][1];
        }
        s
    }
}

/// Reusable buffers of the filter (no allocation per control update once warm).
#[derive(Debug, Clone, Default)]
pub struct FilterWorkspace {
    grid: NeighbourGrid,
    points: Vec<[f64; 2]>,
    rows: Vec<Row>,
    lambda: Vec<f64>,
    parent: Vec<usize>,
    hot: Vec<bool>,
    nominal: Vec<[f64; 2]>,
    push: Vec<[f64; 2]>,
    held: Vec<bool>,
    start: Vec<[f64; 2]>,
    /// Multipliers of the last period's rows, sorted by key (the warm start).
    warm: Vec<(u64, f64)>,
    polys: Vec<(usize, Reach)>,
    bounded: Vec<bool>,
}

impl FilterWorkspace {
    /// Whether robot `i`'s command was changed by the filter at the last update.
    #[must_use]
    pub fn held(&self, i: usize) -> bool {
        self.held.get(i).copied().unwrap_or(false)
    }
}

/// The multiplier a row had last period (0 if it was not active).
fn warm(warm: &[(u64, f64)], key: u64) -> f64 {
    warm.binary_search_by_key(&key, |&(k, _)| k)
        .map_or(0.0, |p| warm[p].1)
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

impl SafetyFilter {
    /// `margin` \[m\] ≥ 0 beyond the radii, `gamma` \[1/s\] > 0 (how fast a pair may
    /// approach its limit); the deadlock rule is [`Deadlock::RightHand`] with gain 0.5.
    pub fn new(margin: f64, gamma: f64) -> Result<Self, RobotError> {
        if finite("margin", margin)? < 0.0 {
            return Err(RobotError::OutOfRange {
                name: "margin".into(),
                value: margin,
                accepted: ">= 0 m".into(),
            });
        }
        if finite("gamma", gamma)? <= 0.0 {
            return Err(RobotError::OutOfRange {
                name: "gamma".into(),
                value: gamma,
                accepted: "> 0 1/s".into(),
            });
        }
        Ok(Self {
            margin,
            gamma,
            deadlock: Deadlock::RightHand { gain: 0.5 },
            horizon: Horizon::Auto,
            max_sweeps: 500,
        })
    }

    /// The same filter with another prediction horizon (a fixed one in \[0, 10\] s).
    pub fn with_horizon(mut self, horizon: Horizon) -> Result<Self, RobotError> {
        if let Horizon::Fixed(t) = horizon {
            if !(finite("horizon", t)? >= 0.0 && t <= 10.0) {
                return Err(RobotError::OutOfRange {
                    name: "horizon".into(),
                    value: t,
                    accepted: "[0, 10] s".into(),
                });
            }
        }
        self.horizon = horizon;
        Ok(self)
    }

    /// The prediction horizon.
    #[must_use]
    pub fn horizon(&self) -> Horizon {
        self.horizon
    }

    /// The same filter with another deadlock rule (a right-hand gain in \[0, 1\]).
    pub fn with_deadlock(mut self, deadlock: Deadlock) -> Result<Self, RobotError> {
        if let Deadlock::RightHand { gain } = deadlock {
            if !(finite("deadlock_gain", gain)? >= 0.0 && gain <= 1.0) {
                return Err(RobotError::OutOfRange {
                    name: "deadlock_gain".into(),
                    value: gain,
                    accepted: "[0, 1] (the push per unit of approach speed)".into(),
                });
            }
        }
        self.deadlock = deadlock;
        Ok(self)
    }

    /// The plain QP, without the deadlock rule.
    #[must_use]
    pub fn without_deadlock_breaking(mut self) -> Self {
        self.deadlock = Deadlock::None;
        self
    }

    /// Margin \[m\].
    #[must_use]
    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// γ \[1/s\].
    #[must_use]
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The deadlock rule.
    #[must_use]
    pub fn deadlock(&self) -> Deadlock {
        self.deadlock
    }

    /// The barrier `h` of two robots \[m²\].
    #[must_use]
    pub fn barrier(&self, a: &FilterRobot, b: &FilterRobot) -> f64 {
        let (dx, dy) = (a.point[0] - b.point[0], a.point[1] - b.point[1]);
        let r = a.radius + b.radius + self.margin;
        dx * dx + dy * dy - r * r
    }

    /// The distance beyond which a pair with radius sum `radius` (margin excluded) and speed
    /// sum `speed` can never bind: `d* = (V + √(V² + γ² R²)) / γ`, `R` = radius + margin.
    #[must_use]
    pub fn cutoff(&self, radius: f64, speed: f64) -> f64 {
        let r = radius + self.margin;
        (speed + (speed * speed + self.gamma * self.gamma * r * r).sqrt()) / self.gamma
    }

    /// Replace the nominal point velocities `u` by the closest ones that satisfy every
    /// barrier and stay in each robot's reach polygon (`reach(i)`, asked only for robots the
    /// QP involves). Robots coupled to no violated barrier keep their command exactly.
    pub fn apply(
        &self,
        robots: &[FilterRobot],
        reach: impl Fn(usize) -> Reach,
        u: &mut [[f64; 2]],
        ws: &mut FilterWorkspace,
    ) -> FilterOutcome {
        let n = robots.len();
        ws.held.clear();
        ws.held.resize(n, false);
        if n < 2 {
            return FilterOutcome::default();
        }
        let (rmax, vmax) = robots.iter().fold((0.0f64, 0.0f64), |(r, v), x| {
            (r.max(x.radius), v.max(x.max_speed))
        });
        let cut = self.cutoff(2.0 * rmax, 2.0 * vmax);
        ws.points.clear();
        ws.points.extend(robots.iter().map(|r| r.point));
        ws.grid.build(&ws.points, cut);
        ws.rows.clear();
        ws.parent.clear();
        ws.parent.extend(0..n);
        ws.hot.clear();
        ws.hot.resize(n, false);
        let mut violated = false;
        {
            let (rows, parent, hot) = (&mut ws.rows, &mut ws.parent, &mut ws.hot);
            let gamma = self.gamma;
            ws.grid.for_each_pair(&ws.points, cut, |i, j, d2| {
                let (a, b) = (&robots[i], &robots[j]);
                let r = a.radius + b.radius + self.margin;
                let h = d2 - r * r;
                // Exact pruning: the row cannot bind for any reachable commands when
                // γ h > 2 |d| (v_i + v_j), i.e. (both sides positive) γ² h² > 4 d² (v_i + v_j)².
                let v = a.max_speed + b.max_speed;
                if h > 0.0 && gamma * gamma * h * h > 4.0 * d2 * v * v {
                    return;
                }
                let d = [a.point[0] - b.point[0], a.point[1] - b.point[1]];
                let row = Row {
                    key: ((i.min(j) as u64) << 32) | i.max(j) as u64,
                    i,
                    j,
                    gi: [2.0 * d[0], 2.0 * d[1]],
                    gj: [-2.0 * d[0], -2.0 * d[1]],
                    b: -gamma * h,
                    norm2: 8.0 * d2,
                    barrier: true,
                };
                if row.slack(u) < 0.0 {
                    violated = true;
                    hot[i] = true;
                    hot[j] = true;
                }
                let (ri, rj) = (find(parent, i), find(parent, j));
                if ri != rj {
                    parent[ri] = rj;
                }
                rows.push(row);
            });
        }
        if !violated {
            ws.warm.clear();
            return FilterOutcome {
                barrier_rows: ws.rows.len(),
                ..FilterOutcome::default()
            };
        }
        // Keep only the components that hold a violated row: the others are feasible as they
        // are, and their commands are the QP's solution already.
        for i in 0..n {
            if ws.hot[i] {
                let r = find(&mut ws.parent, i);
                ws.hot[r] = true;
            }
        }
        let mut involved = vec![false; n];
        for (i, inv) in involved.iter_mut().enumerate() {
            *inv = ws.hot[find(&mut ws.parent, i)];
        }
        ws.rows.retain(|r| involved[r.i]);
        let barrier_rows = ws.rows.len();
        ws.polys.clear();
        ws.bounded.clear();
        ws.bounded.resize(n, false);
        for (i, _) in involved.iter().enumerate().filter(|(_, &x)| x) {
            ws.polys.push((i, reach(i)));
        }
        ws.nominal.clear();
        ws.nominal.extend_from_slice(u);
        // Warm start: the multipliers a row had last period (the active set moves slowly).
        ws.lambda.clear();
        for r in &ws.rows {
            ws.lambda.push(warm(&ws.warm, r.key));
        }
        let mut sweeps = 0;
        let (mut status, mut viol) = self.bounded_qp(ws, u, &mut sweeps);
        if let Deadlock::RightHand { gain } = self.deadlock {
            if gain > 0.0 {
                ws.push.clear();
                ws.push.resize(n, [0.0; 2]);
                let mut any = false;
                for (r, &l) in ws.rows.iter().zip(&ws.lambda) {
                    if !r.barrier || l <= 0.0 {
                        continue;
                    }
                    let d = [r.gi[0] * 0.5, r.gi[1] * 0.5]; // P_i − P_j
                    let m = (d[0] * d[0] + d[1] * d[1]).sqrt();
                    if m <= 0.0 {
                        continue;
                    }
                    // ê_ij (towards j) = −d/|d|; R(−π/2) (x, y) = (y, −x).
                    for (k, e) in [(r.i, [-d[0] / m, -d[1] / m]), (r.j, [d[0] / m, d[1] / m])] {
                        let nu = ws.nominal[k];
                        let approach = (nu[0] * e[0] + nu[1] * e[1]).max(0.0);
                        if approach > 0.0 {
                            ws.push[k][0] += gain * approach * e[1];
                            ws.push[k][1] -= gain * approach * e[0];
                            any = true;
                        }
                    }
                }
                if any {
                    for (k, p) in ws.push.iter_mut().enumerate() {
                        let m = (p[0] * p[0] + p[1] * p[1]).sqrt();
                        let cap = gain * robots[k].max_speed;
                        if m > cap {
                            p[0] *= cap / m;
                            p[1] *= cap / m;
                        }
                    }
                    let pushed: Vec<[f64; 2]> = ws
                        .nominal
                        .iter()
                        .zip(&ws.push)
                        .map(|(a, p)| [a[0] + p[0], a[1] + p[1]])
                        .collect();
                    u.copy_from_slice(&pushed);
                    let nominal = std::mem::replace(&mut ws.nominal, pushed);
                    (status, viol) = self.bounded_qp(ws, u, &mut sweeps);
                    ws.nominal = nominal;
                }
            }
        }
        ws.warm.clear();
        ws.warm.extend(
            ws.rows
                .iter()
                .zip(&ws.lambda)
                .filter(|(_, &l)| l > 0.0)
                .map(|(r, &l)| (r.key, l)),
        );
        ws.warm.sort_unstable_by_key(|&(k, _)| k);
        let mut correction = 0.0;
        for (k, (a, b)) in u.iter().zip(&ws.nominal).enumerate() {
            let d2 = (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
            correction += d2;
            ws.held[k] = d2 > 1e-24;
        }
        FilterOutcome {
            status,
            correction: correction.sqrt(),
            sweeps,
            barrier_rows,
            max_violation: viol,
        }
    }

    /// The QP from the nominal `ws.nominal` (also in `u`): the barrier rows, and the bound
    /// rows of each robot whose solution leaves its polygon, added as they are needed (a
    /// solution of the smaller problem that meets the rows left out solves the whole one).
    fn bounded_qp(
        &self,
        ws: &mut FilterWorkspace,
        u: &mut [[f64; 2]],
        sweeps: &mut usize,
    ) -> (QpStatus, f64) {
        loop {
            u.copy_from_slice(&ws.nominal);
            let out = self.solve(&ws.rows, u, &mut ws.lambda, &mut ws.start, sweeps);
            let mut added = false;
            for (i, p) in &ws.polys {
                if ws.bounded[*i] || p.contains(u[*i], 1e-12) {
                    continue;
                }
                ws.bounded[*i] = true;
                added = true;
                for (k, row) in p.rows[..p.len].iter().enumerate() {
                    let key = ((*i as u64) << 32) | (0xFFFF_FF00 + k as u64);
                    ws.rows.push(Row {
                        key,
                        i: *i,
                        j: NONE,
                        gi: [row[0], row[1]],
                        gj: [0.0, 0.0],
                        b: row[2],
                        norm2: row[0] * row[0] + row[1] * row[1],
                        barrier: false,
                    });
                    ws.lambda.push(warm(&ws.warm, key));
                }
            }
            if !added {
                return out;
            }
        }
    }

    /// Project the nominal `u` onto the rows, starting from the multipliers in `lambda`.
    /// Falls back to the relaxed rows (from zero multipliers) when the problem turns out
    /// infeasible.
    fn solve(
        &self,
        rows: &[Row],
        u: &mut [[f64; 2]],
        lambda: &mut [f64],
        start: &mut Vec<[f64; 2]>,
        sweeps: &mut usize,
    ) -> (QpStatus, f64) {
        start.clear();
        start.extend_from_slice(u);
        let (converged, s) = hildreth(rows, u, lambda, self.max_sweeps, false);
        *sweeps += s;
        let viol = max_violation(rows, u, false);
        if converged || viol <= MAX_VIOLATION {
            return (QpStatus::Solved, viol);
        }
        let negative = rows.iter().any(|r| r.barrier && r.b > 0.0);
        if !negative {
            return (QpStatus::Unconverged, viol);
        }
        u.copy_from_slice(start);
        lambda.fill(0.0);
        let (_, s) = hildreth(rows, u, lambda, self.max_sweeps, true);
        *sweeps += s;
        (QpStatus::Infeasible, max_violation(rows, u, true))
    }
}

#[inline]
fn row_b(r: &Row, relaxed: bool) -> f64 {
    if relaxed && r.barrier {
        r.b.min(0.0)
    } else {
        r.b
    }
}

fn max_violation(rows: &[Row], u: &[[f64; 2]], relaxed: bool) -> f64 {
    rows.iter()
        .map(|r| (-(r.slack(u) + r.b - row_b(r, relaxed))).max(0.0))
        .fold(0.0, f64::max)
}

/// Hildreth's dual coordinate ascent: the nominal `u` becomes its projection onto the rows
/// (`relaxed`: barrier rows ask only `ḣ ≥ 0` where `h < 0`), starting from the multipliers
/// in `lambda` (≥ 0; zeros for a cold start), which hold the solution's at the end. Returns
/// whether it converged (a sweep changed no command by more than 1e-10 m/s) and the sweeps
/// made.
fn hildreth(
    rows: &[Row],
    u: &mut [[f64; 2]],
    lambda: &mut [f64],
    max_sweeps: usize,
    relaxed: bool,
) -> (bool, usize) {
    for (r, &l) in rows.iter().zip(lambda.iter()) {
        if l != 0.0 {
            u[r.i][0] += l * r.gi[0];
            u[r.i][1] += l * r.gi[1];
            if r.j != NONE {
                u[r.j][0] += l * r.gj[0];
                u[r.j][1] += l * r.gj[1];
            }
        }
    }
    // Full sweeps alternate with sweeps over the working set (the rows with λ > 0): an
    // inactive row with slack costs a dot product per sweep and changes nothing. It stops
    // after a full sweep that changed no command by more than 1e-8 m/s, or by more than
    // 1e-6 m/s with every row met to within 1e-7 m²/s (precise enough for a command).
    let mut full = true;
    for sweep in 1..=max_sweeps {
        let mut change = 0.0f64;
        let mut viol = 0.0f64;
        for (k, r) in rows.iter().enumerate() {
            if r.norm2 <= 1e-300 || (!full && lambda[k] == 0.0) {
                continue;
            }
            let slack = r.slack(u) + r.b - row_b(r, relaxed);
            viol = viol.max(-slack);
            let new = (lambda[k] - OMEGA * slack / r.norm2).max(0.0);
            let dl = new - lambda[k];
            if dl != 0.0 {
                lambda[k] = new;
                u[r.i][0] += dl * r.gi[0];
                u[r.i][1] += dl * r.gi[1];
                if r.j != NONE {
                    u[r.j][0] += dl * r.gj[0];
                    u[r.j][1] += dl * r.gj[1];
                }
                change = change.max(dl.abs() * r.norm2.sqrt());
            }
        }
        if full && (change < 1e-8 || (change < 1e-6 && viol <= 1e-7)) {
            return (true, sweep);
        }
        full = change < 1e-8 || sweep % 8 == 0;
    }
    (false, max_sweeps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// Agreement of two QP solutions \[m/s\] (see the solver's stopping rule).
    const TOL: f64 = 5e-6;

    fn disc(x: f64, y: f64) -> FilterRobot {
        FilterRobot {
            point: [x, y],
            radius: 0.1,
            max_speed: 10.0,
        }
    }

    /// A square speed box |u_x|, |u_y| <= s.
    fn boxed(s: f64) -> Reach {
        let mut r = Reach::default();
        for g in [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]] {
            r.rows[r.len] = [g[0], g[1], -s];
            r.len += 1;
        }
        r
    }

    #[test]
    fn head_on_pair_matches_the_closed_form() {
        // Two points 1 m apart closing at 1 m/s each: h = 1 − 0.25 = 0.75, the condition
        // 2 d·(u1 − u2) ≥ −γ h with d = (−1, 0). Symmetric projection: u1x = −u2x = γ h / 4.
        let f = SafetyFilter::new(0.3, 2.0)
            .unwrap()
            .without_deadlock_breaking();
        let bots = [disc(0.0, 0.0), disc(1.0, 0.0)];
        let mut u = [[1.0, 0.0], [-1.0, 0.0]];
        let c = f.apply(
            &bots,
            |_| Reach::default(),
            &mut u,
            &mut FilterWorkspace::default(),
        );
        let h = 1.0 - 0.5f64.powi(2);
        // The solver stops once a sweep moves no command by 1e-6 m/s with every row met to
        // 1e-7 (or by 1e-8): commands agree to a few 1e-6 m/s.
        assert_abs_diff_eq!(u[0][0], 2.0 * h / 4.0, epsilon = TOL);
        assert_abs_diff_eq!(u[1][0], -2.0 * h / 4.0, epsilon = TOL);
        assert!(c.active() && c.status == QpStatus::Solved);
        // Moving apart: untouched.
        let mut u = [[-1.0, 0.0], [1.0, 0.0]];
        let c = f.apply(
            &bots,
            |_| Reach::default(),
            &mut u,
            &mut FilterWorkspace::default(),
        );
        assert!(!c.active() && c.status == QpStatus::Inactive);
    }

    /// The QP's solution by enumeration of active sets (KKT: u = û + Aᵀλ, λ ≥ 0, A u ≥ b,
    /// λ_k (a_k u − b_k) = 0), an independent route for small problems: every barrier row
    /// and every bound row written out densely from the definitions, not from the filter.
    fn brute_force(
        f: &SafetyFilter,
        bots: &[FilterRobot],
        reach: &[Reach],
        u0: &[[f64; 2]],
    ) -> Vec<[f64; 2]> {
        let n = 2 * u0.len();
        let mut a: Vec<Vec<f64>> = Vec::new();
        let mut b: Vec<f64> = Vec::new();
        for i in 0..bots.len() {
            for j in i + 1..bots.len() {
                let d = [
                    bots[i].point[0] - bots[j].point[0],
                    bots[i].point[1] - bots[j].point[1],
                ];
                let mut row = vec![0.0; n];
                row[2 * i] = 2.0 * d[0];
                row[2 * i + 1] = 2.0 * d[1];
                row[2 * j] = -2.0 * d[0];
                row[2 * j + 1] = -2.0 * d[1];
                a.push(row);
                b.push(-f.gamma() * f.barrier(&bots[i], &bots[j]));
            }
        }
        for (i, r) in reach.iter().enumerate() {
            for k in 0..r.len {
                let mut row = vec![0.0; n];
                row[2 * i] = r.rows[k][0];
                row[2 * i + 1] = r.rows[k][1];
                a.push(row);
                b.push(r.rows[k][2]);
            }
        }
        let m = a.len();
        let x0: Vec<f64> = u0.iter().flat_map(|v| *v).collect();
        let dot = |p: &[f64], q: &[f64]| p.iter().zip(q).map(|(x, y)| x * y).sum::<f64>();
        if (0..m).all(|k| dot(&a[k], &x0) >= b[k]) {
            return u0.to_vec();
        }
        let mut best: Option<(f64, Vec<f64>)> = None;
        for mask in 1u32..(1 << m) {
            let act: Vec<usize> = (0..m).filter(|k| mask & (1 << k) != 0).collect();
            let s = act.len();
            if s > n {
                continue;
            }
            let mut g = nalgebra::DMatrix::<f64>::zeros(s, s);
            let mut rhs = nalgebra::DVector::<f64>::zeros(s);
            for (p, &k) in act.iter().enumerate() {
                for (q, &l) in act.iter().enumerate() {
                    g[(p, q)] = dot(&a[k], &a[l]);
                }
                rhs[p] = b[k] - dot(&a[k], &x0);
            }
            let Some(lam) = g.lu().solve(&rhs) else {
                continue;
            };
            if lam.iter().any(|&l| !l.is_finite() || l < -1e-12) {
                continue;
            }
            let mut x = x0.clone();
            for (p, &k) in act.iter().enumerate() {
                for (xi, ai) in x.iter_mut().zip(&a[k]) {
                    *xi += lam[p] * ai;
                }
            }
            if !(0..m).all(|k| dot(&a[k], &x) >= b[k] - 1e-9) {
                continue;
            }
            let cost: f64 = x.iter().zip(&x0).map(|(p, q)| (p - q).powi(2)).sum();
            if best.as_ref().is_none_or(|(c, _)| cost < *c - 1e-15) {
                best = Some((cost, x));
            }
        }
        let x = best.map(|b| b.1).expect("a feasible QP has a KKT point");
        x.chunks(2).map(|c| [c[0], c[1]]).collect()
    }

    fn rng(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }

    #[test]
    fn hildreth_matches_active_set_enumeration_with_bounds() {
        let f = SafetyFilter::new(0.05, 1.0)
            .unwrap()
            .without_deadlock_breaking();
        let mut rnd = rng(7);
        let (mut checked, mut active, mut bound) = (0, 0, 0);
        for _case in 0..300 {
            let bots: Vec<FilterRobot> = (0..3)
                .map(|_| FilterRobot {
                    point: [0.8 * rnd(), 0.8 * rnd()],
                    radius: 0.1,
                    max_speed: 1.0,
                })
                .collect();
            if (0..3).any(|i| (i + 1..3).any(|j| f.barrier(&bots[i], &bots[j]) < 0.0)) {
                continue;
            }
            let reach: Vec<Reach> = (0..3).map(|_| boxed(0.3 + 0.4 * rnd().abs())).collect();
            // Nominal commands inside each box (a pre-clipped nominal, as the controller
            // gives).
            // Half of them head for the origin, where they meet.
            let u0: Vec<[f64; 2]> = reach
                .iter()
                .zip(&bots)
                .map(|(r, b)| {
                    let s = -r.rows[0][2];
                    if rnd() > 0.0 {
                        let m = b.point[0].abs().max(b.point[1].abs()).max(1e-9);
                        [-s * b.point[0] / m, -s * b.point[1] / m]
                    } else {
                        [s * rnd(), s * rnd()]
                    }
                })
                .collect();
            let mut u = u0.clone();
            let out = f.apply(&bots, |i| reach[i], &mut u, &mut FilterWorkspace::default());
            active += usize::from(out.active());
            checked += 1;
            let want = brute_force(&f, &bots, &reach, &u0);
            for (a, b) in u.iter().zip(&want) {
                assert_abs_diff_eq!(a[0], b[0], epsilon = TOL);
                assert_abs_diff_eq!(a[1], b[1], epsilon = TOL);
            }
            if out.active() {
                assert_eq!(out.status, QpStatus::Solved);
                bound += usize::from(u.iter().zip(&reach).any(|(v, r)| !r.contains(*v, -1e-6)));
            }
        }
        assert!(
            checked > 50 && active > 20 && bound > 3,
            "{checked} cases, {active} active, {bound} at a bound"
        );
    }

    #[test]
    fn deadlock_rule_turns_a_head_on_pair_right_and_stays_bounded() {
        let f = SafetyFilter::new(0.3, 2.0).unwrap();
        let bots = [disc(0.0, 0.0), disc(1.0, 0.0)];
        let mut u = [[1.0, 0.0], [-1.0, 0.0]];
        let out = f.apply(
            &bots,
            |_| boxed(1.0),
            &mut u,
            &mut FilterWorkspace::default(),
        );
        assert_eq!(out.status, QpStatus::Solved);
        // Each turned to its own right: robot 0 (moving +x) to −y, robot 1 (moving −x) to +y.
        assert!(u[0][1] < -0.1 && u[1][1] > 0.1, "{u:?}");
        // The barrier holds: 2 d·(u1 − u2) ≥ −γ h, d = (−1, 0).
        let h = 1.0 - 0.5f64.powi(2);
        assert!(-2.0 * (u[0][0] - u[1][0]) >= -2.0 * h - 1e-6, "{u:?}");
        // Bounded whatever the nominal: the commands stay in the reach box.
        let mut rnd = rng(11);
        for _ in 0..500 {
            let bots: Vec<FilterRobot> = (0..4)
                .map(|_| FilterRobot {
                    point: [0.6 * rnd(), 0.6 * rnd()],
                    radius: 0.05,
                    max_speed: 2.0f64.sqrt() * 0.5,
                })
                .collect();
            let mut u: Vec<[f64; 2]> = (0..4).map(|_| [0.5 * rnd(), 0.5 * rnd()]).collect();
            let out = f.apply(
                &bots,
                |_| boxed(0.5),
                &mut u,
                &mut FilterWorkspace::default(),
            );
            if out.status == QpStatus::Solved {
                for v in &u {
                    assert!(
                        v[0].abs() <= 0.5 + 1e-6 && v[1].abs() <= 0.5 + 1e-6,
                        "{v:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn cutoff_is_where_no_reachable_command_can_bind() {
        let f = SafetyFilter::new(0.05, 2.0).unwrap();
        let (r, v) = (0.46, 0.9);
        let d = f.cutoff(r, v);
        let h = |d: f64| d * d - (r + 0.05f64).powi(2);
        // At d*, γ h = 2 d V exactly; beyond, γ h > 2 d V.
        assert_abs_diff_eq!(2.0 * h(d), 2.0 * d * v, epsilon = 1e-12);
        assert!(2.0 * h(d * 1.01) > 2.0 * d * 1.01 * v);
    }

    #[test]
    fn infeasible_periods_are_reported_and_relaxed() {
        // Three robots squeezed inside the margin, each boxed to a tiny speed: the barrier
        // rows ask for separation faster than the boxes allow.
        let f = SafetyFilter::new(0.2, 50.0)
            .unwrap()
            .without_deadlock_breaking();
        let bots = [disc(0.0, 0.0), disc(0.3, 0.0), disc(0.15, 0.26)];
        let mut u = [[0.0, 0.0]; 3];
        u[0] = [0.001, 0.0];
        let out = f.apply(
            &bots,
            |_| boxed(0.01),
            &mut u,
            &mut FilterWorkspace::default(),
        );
        assert_eq!(out.status, QpStatus::Infeasible);
        // The relaxed rows hold: no pair approaches further.
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            let d = [
                bots[i].point[0] - bots[j].point[0],
                bots[i].point[1] - bots[j].point[1],
            ];
            let hd = 2.0 * (d[0] * (u[i][0] - u[j][0]) + d[1] * (u[i][1] - u[j][1]));
            assert!(hd >= -1e-6, "{hd}");
        }
        assert!(SafetyFilter::new(-0.1, 1.0).is_err());
        assert!(SafetyFilter::new(0.1, 0.0).is_err());
        assert!(SafetyFilter::new(0.1, 1.0)
            .unwrap()
            .with_deadlock(Deadlock::RightHand { gain: 2.0 })
            .is_err());
    }

    /// The Robotarium's single-integrator certificate (`si_barrier_cert`, linear class-K,
    /// no input bounds) on four agents swapping corners, integrated for 300 steps: at every
    /// step the filtered velocities (warm-started from the previous step's multipliers, as
    /// in a run) equal the enumerated QP solution and every barrier stays ≥ 0.
    #[test]
    fn single_integrator_swap_matches_the_qp_at_every_step() {
        let f = SafetyFilter::new(0.05, 3.0)
            .unwrap()
            .without_deadlock_breaking();
        let mut x = [[-1.0, -1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, 1.02]];
        let goal = [[1.0, 1.0], [-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0]];
        let dt = 0.01;
        let mut active = 0;
        let free = [Reach::default(); 4];
        let mut ws = FilterWorkspace::default();
        for _ in 0..300 {
            let bots: Vec<FilterRobot> = x.iter().map(|p| disc(p[0], p[1])).collect();
            let u0: Vec<[f64; 2]> = x
                .iter()
                .zip(&goal)
                .map(|(p, g)| [g[0] - p[0], g[1] - p[1]])
                .collect();
            let mut u = u0.clone();
            active += usize::from(
                f.apply(&bots, |_| Reach::default(), &mut u, &mut ws)
                    .active(),
            );
            let want = brute_force(&f, &bots, &free, &u0);
            for (a, b) in u.iter().zip(&want) {
                assert_abs_diff_eq!(a[0], b[0], epsilon = TOL);
                assert_abs_diff_eq!(a[1], b[1], epsilon = TOL);
            }
            for (p, v) in x.iter_mut().zip(&u) {
                p[0] += dt * v[0];
                p[1] += dt * v[1];
            }
            for i in 0..4 {
                for j in i + 1..4 {
                    // Euler steps of a continuous guarantee: allow O(dt²) below the margin.
                    assert!(f.barrier(&disc(x[i][0], x[i][1]), &disc(x[j][0], x[j][1])) > -1e-3);
                }
            }
        }
        assert!(active > 10, "{active}");
    }
}
