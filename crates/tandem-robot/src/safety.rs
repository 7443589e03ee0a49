//! A collision-avoidance safety filter: control barrier functions on the robot bodies,
//! one per pair, solved as a small QP every control period.
//!
//! Body `i` is a disc of radius `r_i` centred at `B_i`, whose velocity is a linear map of the
//! controlled point's velocity, `Ḃ_i = M_i u_i` (for a differential robot with P at distance
//! `a` ahead of the axle, `M = t tᵀ`, `t` the heading: the axle centre only moves along the
//! heading; see [`body_map`]). For each pair the barrier
//!
//! `h_ij = |B_i − B_j|² − (r_i + r_j + margin)²`
//!
//! must satisfy `ḣ_ij ≥ −γ h_ij`, i.e. `2 (B_i − B_j)ᵀ (M_i u_i − M_j u_j) ≥ −γ h_ij`, which
//! keeps `h_ij ≥ 0` forward invariant (Ames et al., "Control barrier function based quadratic
//! programs for safety critical systems", IEEE TAC 62(8), 2017, doi:10.1109/TAC.2016.2638961).
//! The filtered velocities are the closest to the nominal ones that satisfy every pair:
//!
//! `min Σ |u_i − û_i|²  subject to  A u ≥ b`,
//!
//! the same QP as the Robotarium's single-integrator barrier certificates (`M_i = I`), solved
//! here by Hildreth's dual coordinate ascent (exact for this identity-Hessian QP: each dual
//! step is an exact minimisation along one multiplier; Hildreth 1957, see Luenberger & Ye,
//! *Linear and Nonlinear Programming*, §14). `u = 0` is always feasible while every
//! `h_ij ≥ 0`, so the QP always has a solution; the filter only slows robots down or steers
//! them, never demands the impossible.

use serde::Serialize;

use crate::error::{finite, RobotError};

/// The filter's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SafetyFilter {
    margin: f64,
    gamma: f64,
    gyroscopic: bool,
}

/// One body for the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Centre `B` \[m\].
    pub center: [f64; 2],
    /// Radius \[m\].
    pub radius: f64,
    /// `M` in `Ḃ = M u` (row-major).
    pub map: [[f64; 2]; 2],
}

/// What the filter did at one update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Correction {
    /// Some velocity changed.
    pub active: bool,
    /// `sqrt(Σ |u_i − û_i|²)` \[m/s\].
    pub norm: f64,
}

/// The body velocity map `M` of a body centred `b` ahead of the kinematic centre of a robot
/// with heading `(c, s) = (cos φ, sin φ)` whose point P is `a` ahead: `Ḃ = (t tᵀ + (b/a) n nᵀ) Ṗ`
/// with `t = (c, s)`, `n = (−s, c)`. (A differential robot's body is centred on its axle,
/// `b = 0`; a car's on its wheelbase.)
#[must_use]
pub fn body_map(c: f64, s: f64, a: f64, b: f64) -> [[f64; 2]; 2] {
    let f = b / a;
    [
        [c * c + f * s * s, c * s - f * s * c],
        [c * s - f * s * c, s * s + f * c * c],
    ]
}

/// Reusable buffers of the QP (no allocation per control update once warm).
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    rows: Vec<Row>,
    lambda: Vec<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Row {
    i: usize,
    j: usize,
    gi: [f64; 2],
    gj: [f64; 2],
    b: f64,
    norm2: f64,
}

impl SafetyFilter {
    /// `margin` \[m\] ≥ 0 beyond the sum of the radii, `gamma` \[1/s\] > 0 (how fast a pair
    /// may approach its limit).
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
            gyroscopic: true,
        })
    }

    /// The plain QP, without the gyroscopic deadlock-breaking term.
    #[must_use]
    pub fn without_deadlock_breaking(mut self) -> Self {
        self.gyroscopic = false;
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

    /// The barrier `h` of two bodies \[m²\].
    #[must_use]
    pub fn barrier(&self, a: &Body, b: &Body) -> f64 {
        let (dx, dy) = (a.center[0] - b.center[0], a.center[1] - b.center[1]);
        let r = a.radius + b.radius + self.margin;
        dx * dx + dy * dy - r * r
    }

    /// Replace the nominal velocities `u` by the closest ones that satisfy every pair's
    /// barrier condition.
    pub fn apply(&self, bodies: &[Body], u: &mut [[f64; 2]], ws: &mut Workspace) -> Correction {
        ws.rows.clear();
        let mut violated = false;
        for i in 0..bodies.len() {
            for j in i + 1..bodies.len() {
                let (bi, bj) = (&bodies[i], &bodies[j]);
                let d = [bi.center[0] - bj.center[0], bi.center[1] - bj.center[1]];
                let h = self.barrier(bi, bj);
                // a_ij = 2 [M_iᵀ d ; −M_jᵀ d]
                let mt = |m: &[[f64; 2]; 2]| {
                    [
                        2.0 * (m[0][0] * d[0] + m[1][0] * d[1]),
                        2.0 * (m[0][1] * d[0] + m[1][1] * d[1]),
                    ]
                };
                let gi = mt(&bi.map);
                let g = mt(&bj.map);
                let gj = [-g[0], -g[1]];
                let norm2 = gi[0] * gi[0] + gi[1] * gi[1] + gj[0] * gj[0] + gj[1] * gj[1];
                let row = Row {
                    i,
                    j,
                    gi,
                    gj,
                    b: -self.gamma * h,
                    norm2,
                };
                violated |= row.slack(u) < 0.0;
                ws.rows.push(row);
            }
        }
        if !violated {
            return Correction::default();
        }
        let nominal: Vec<[f64; 2]> = u.to_vec();
        project(&ws.rows, u, &mut ws.lambda);
        if self.gyroscopic {
            let perp = |g: [f64; 2], l: f64| [-l * g[1], l * g[0]];
            let mut any = false;
            for (r, &l) in ws.rows.iter().zip(&ws.lambda) {
                if l > 0.0 {
                    any = true;
                    let (a, b) = (perp(r.gi, l), perp(r.gj, l));
                    u[r.i][0] += a[0];
                    u[r.i][1] += a[1];
                    u[r.j][0] += b[0];
                    u[r.j][1] += b[1];
                }
            }
            if any {
                project(&ws.rows, u, &mut ws.lambda);
            }
        }
        let norm = u
            .iter()
            .zip(&nominal)
            .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
            .sum::<f64>()
            .sqrt();
        Correction {
            active: norm > 0.0,
            norm,
        }
    }
}

/// Hildreth's dual coordinate ascent: `u` becomes the projection of `u` onto `A u ≥ b`;
/// `lambda` holds the multipliers.
fn project(rows: &[Row], u: &mut [[f64; 2]], lambda: &mut Vec<f64>) {
    lambda.clear();
    lambda.resize(rows.len(), 0.0);
    for _sweep in 0..500 {
        let mut change = 0.0f64;
        for (k, r) in rows.iter().enumerate() {
            if r.norm2 <= 1e-300 {
                continue;
            }
            let step = -r.slack(u) / r.norm2;
            let new = (lambda[k] + step).max(0.0);
            let dl = new - lambda[k];
            if dl != 0.0 {
                lambda[k] = new;
                u[r.i][0] += dl * r.gi[0];
                u[r.i][1] += dl * r.gi[1];
                u[r.j][0] += dl * r.gj[0];
                u[r.j][1] += dl * r.gj[1];
                change = change.max(dl.abs() * r.norm2.sqrt());
            }
        }
        if change < 1e-13 {
            break;
        }
    }
}

impl Row {
    /// `a u − b`: ≥ 0 when the pair's condition holds.
    #[inline]
    fn slack(&self, u: &[[f64; 2]]) -> f64 {
        self.gi[0] * u[self.i][0]
            + self.gi[1] * u[self.i][1]
            + self.gj[0] * u[self.j][0]
            + self.gj[1] * u[self.j][1]
            - self.b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    const I: [[f64; 2]; 2] = [[1.0, 0.0], [0.0, 1.0]];

    fn disc(x: f64, y: f64) -> Body {
        Body {
            center: [x, y],
            radius: 0.1,
            map: I,
        }
    }

    #[test]
    fn head_on_pair_matches_the_closed_form() {
        // Two discs 1 m apart closing at 1 m/s each: h = 1 − 0.25 = 0.75, the condition
        // 2 d·(u1 − u2) ≥ −γ h with d = (−1, 0): 2 (−u1x + u2x) ≥ −γ h. Symmetric projection:
        // u1x = −u2x = γ h / 4.
        let f = SafetyFilter::new(0.3, 2.0)
            .unwrap()
            .without_deadlock_breaking();
        let bodies = [disc(0.0, 0.0), disc(1.0, 0.0)];
        let mut u = [[1.0, 0.0], [-1.0, 0.0]];
        let c = f.apply(&bodies, &mut u, &mut Workspace::default());
        let h = 1.0 - 0.5f64.powi(2);
        assert_abs_diff_eq!(u[0][0], 2.0 * h / 4.0, epsilon = 1e-12);
        assert_abs_diff_eq!(u[1][0], -2.0 * h / 4.0, epsilon = 1e-12);
        assert!(c.active);
        // Moving apart: untouched.
        let mut u = [[-1.0, 0.0], [1.0, 0.0]];
        assert!(!f.apply(&bodies, &mut u, &mut Workspace::default()).active);
    }

    /// The QP's solution by enumeration of active sets (KKT: u = û + Aᵀλ, λ ≥ 0, A u ≥ b,
    /// λ_k (a_k u − b_k) = 0), an independent route for small problems.
    fn brute_force(f: &SafetyFilter, bodies: &[Body], u0: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let mut ws = Workspace::default();
        let mut probe = u0.to_vec();
        // Build the rows (the filter's own assembly is checked by the closed form above).
        let _ = f.apply(bodies, &mut probe, &mut ws);
        let rows = ws.rows.clone();
        let m = rows.len();
        let flat = |u: &[[f64; 2]]| u.iter().flat_map(|v| *v).collect::<Vec<f64>>();
        let n = 2 * u0.len();
        let dense = |r: &Row| {
            let mut a = vec![0.0; n];
            a[2 * r.i] = r.gi[0];
            a[2 * r.i + 1] = r.gi[1];
            a[2 * r.j] = r.gj[0];
            a[2 * r.j + 1] = r.gj[1];
            a
        };
        let a: Vec<Vec<f64>> = rows.iter().map(dense).collect();
        let x0 = flat(u0);
        let mut best: Option<(f64, Vec<f64>)> = None;
        for mask in 0u32..(1 << m) {
            let act: Vec<usize> = (0..m).filter(|k| mask & (1 << k) != 0).collect();
            let s = act.len();
            // (A_S A_Sᵀ) λ = b_S − A_S x0
            let mut g = nalgebra::DMatrix::<f64>::zeros(s, s);
            let mut rhs = nalgebra::DVector::<f64>::zeros(s);
            for (p, &k) in act.iter().enumerate() {
                for (q, &l) in act.iter().enumerate() {
                    g[(p, q)] = a[k].iter().zip(&a[l]).map(|(x, y)| x * y).sum();
                }
                rhs[p] = rows[k].b - a[k].iter().zip(&x0).map(|(x, y)| x * y).sum::<f64>();
            }
            let lam = if s == 0 {
                nalgebra::DVector::<f64>::zeros(0)
            } else {
                match g.lu().solve(&rhs) {
                    Some(l) if l.iter().all(|v| v.is_finite()) => l,
                    _ => continue,
                }
            };
            if lam.iter().any(|&l| l < -1e-12) {
                continue;
            }
            let mut x = x0.clone();
            for (p, &k) in act.iter().enumerate() {
                for (xi, ai) in x.iter_mut().zip(&a[k]) {
                    *xi += lam[p] * ai;
                }
            }
            let feasible = (0..m)
                .all(|k| a[k].iter().zip(&x).map(|(p, q)| p * q).sum::<f64>() >= rows[k].b - 1e-9);
            if !feasible {
                continue;
            }
            let cost: f64 = x.iter().zip(&x0).map(|(p, q)| (p - q).powi(2)).sum();
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((cost, x));
            }
        }
        let x = best.map(|b| b.1).unwrap_or(x0);
        x.chunks(2).map(|c| [c[0], c[1]]).collect()
    }

    #[test]
    fn hildreth_matches_active_set_enumeration() {
        let f = SafetyFilter::new(0.05, 5.0)
            .unwrap()
            .without_deadlock_breaking();
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let (mut checked, mut active) = (0, 0);
        for _case in 0..400 {
            let mut bodies: Vec<Body> = (0..4)
                .map(|_| {
                    let phi = 3.0 * rnd();
                    Body {
                        center: [0.8 * rnd(), 0.8 * rnd()],
                        radius: 0.1,
                        map: if rnd() > 0.0 {
                            I
                        } else {
                            body_map(phi.cos(), phi.sin(), 0.1, 0.0)
                        },
                    }
                })
                .collect();
            // Keep only configurations that start safe (h >= 0 for every pair).
            if (0..4).any(|i| (i + 1..4).any(|j| f.barrier(&bodies[i], &bodies[j]) < 0.0)) {
                continue;
            }
            bodies.truncate(4);
            let u0: Vec<[f64; 2]> = (0..4).map(|_| [rnd(), rnd()]).collect();
            let mut u = u0.clone();
            active += usize::from(f.apply(&bodies, &mut u, &mut Workspace::default()).active);
            checked += 1;
            let want = brute_force(&f, &bodies, &u0);
            for (a, b) in u.iter().zip(&want) {
                assert_abs_diff_eq!(a[0], b[0], epsilon = 1e-8);
                assert_abs_diff_eq!(a[1], b[1], epsilon = 1e-8);
            }
        }
        assert!(
            checked > 50 && active > 20,
            "{checked} cases, {active} active"
        );
    }

    #[test]
    fn body_map_moves_the_axle_along_the_heading() {
        // A differential robot at heading 0.7 with P 0.1 m ahead: Ḃ = (t·Ṗ) t.
        let (s, c) = 0.7f64.sin_cos();
        let m = body_map(c, s, 0.1, 0.0);
        let p = [0.3, -0.2];
        let b = [
            m[0][0] * p[0] + m[0][1] * p[1],
            m[1][0] * p[0] + m[1][1] * p[1],
        ];
        let v = c * p[0] + s * p[1];
        assert_abs_diff_eq!(b[0], v * c, epsilon = 1e-15);
        assert_abs_diff_eq!(b[1], v * s, epsilon = 1e-15);
        assert!(SafetyFilter::new(-0.1, 1.0).is_err());
        assert!(SafetyFilter::new(0.1, 0.0).is_err());
    }

    #[test]
    fn deadlock_breaking_turns_a_head_on_pair_and_keeps_the_barrier() {
        let f = SafetyFilter::new(0.3, 2.0).unwrap();
        let bodies = [disc(0.0, 0.0), disc(1.0, 0.0)];
        let mut u = [[1.0, 0.0], [-1.0, 0.0]];
        f.apply(&bodies, &mut u, &mut Workspace::default());
        // Turned aside in opposite directions (they pass each other)...
        assert!(u[0][1].abs() > 0.1 && u[0][1] * u[1][1] < 0.0, "{u:?}");
        // ...and the pair's condition holds: 2 d·(u1 − u2) ≥ −γ h, d = (−1, 0).
        let h = 1.0 - 0.5f64.powi(2);
        assert!(-2.0 * (u[0][0] - u[1][0]) >= -2.0 * h - 1e-12, "{u:?}");
    }

    /// The Robotarium's single-integrator certificate (`si_barrier_cert`, linear class-K,
    /// `M = I`) on four agents swapping corners, integrated for 300 steps: at every step the
    /// filtered velocities equal the enumerated QP solution and every barrier stays ≥ 0.
    #[test]
    fn single_integrator_swap_matches_the_qp_at_every_step() {
        let f = SafetyFilter::new(0.05, 3.0)
            .unwrap()
            .without_deadlock_breaking();
        let mut x = [[-1.0, -1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, 1.02]];
        let goal = [[1.0, 1.0], [-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0]];
        let dt = 0.01;
        let mut active = 0;
        for _ in 0..300 {
            let bodies: Vec<Body> = x.iter().map(|p| disc(p[0], p[1])).collect();
            let u0: Vec<[f64; 2]> = x
                .iter()
                .zip(&goal)
                .map(|(p, g)| [g[0] - p[0], g[1] - p[1]])
                .collect();
            let mut u = u0.clone();
            active += usize::from(f.apply(&bodies, &mut u, &mut Workspace::default()).active);
            let want = brute_force(&f, &bodies, &u0);
            for (a, b) in u.iter().zip(&want) {
                assert_abs_diff_eq!(a[0], b[0], epsilon = 1e-8);
                assert_abs_diff_eq!(a[1], b[1], epsilon = 1e-8);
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
