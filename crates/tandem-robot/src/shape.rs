//! Formations of N ≥ 2 robots in any shape: the paper's eq. (6)–(7) generalised.
//!
//! **Coordinates.** With the controlled points `P_1 … P_N` \[m\] stacked in `q`, the formation
//! coordinates are
//!
//! `p = (x_C, y_C, D_2, Φ_2, …, D_N, Φ_N)`,
//!
//! the centroid `C = (1/N) Σ P_i` and, for each robot `i ≥ 2`, the distance `D_i = |P_i − P_1|`
//! and bearing `Φ_i = atan2(P_i − P_1)` of robot `i` seen from robot 1. For N = 2 this is
//! exactly the paper's `(x_C, y_C, D, Φ_C)`. The bearings carry the formation's orientation
//! and, with the distances, its shape; `p` has `2N` entries, as many as `q`, and its Jacobian
//! `J = ∂p/∂q` is invertible wherever no robot sits on robot 1 (`D_i > 0`).
//!
//! **Desired formation.** Robot `i` should be at `P_i,d(t) = p_d(t) + R(θ_d(t)) o_i`, with
//! `p_d` the trajectory, `o_i` its offset in the formation frame (x forward, y left) and
//! `θ_d` the formation heading (the trajectory's tangent, or a fixed angle). Then
//! `C_d = p_d + R(θ_d) ō` (`ō` the mean offset), `D_i,d = |o_i − o_1|` and
//! `Φ_i,d = θ_d + atan2(o_i − o_1)`, with `Ċ_d = ṗ_d + θ̇_d R(θ_d + π/2) ō`, `Ḋ_i,d = 0` and
//! `Φ̇_i,d = θ̇_d`.
//!
//! **Law.** `q̇_ref = J⁻¹ (ṗ_d + K e)`, `e = p_d − p` (bearings wrapped), `K` positive
//! diagonal. `J⁻¹` has a closed form ([`shape_law`]): the relative velocities
//! `ṙ_i = v_{D_i} u_i + D_i v_{Φ_i} u_i^⊥` (`u_i` the unit vector of bearing `Φ_i`), then
//! `Ṗ_1 = v_C − (1/N) Σ_{i≥2} ṙ_i` and `Ṗ_i = Ṗ_1 + ṙ_i`.
//!
//! **Lyapunov argument.** If each point moves at its reference (ideal inner loops), then
//! `ė = ṗ_d − J q̇ = ṗ_d − (ṗ_d + K e) = −K e`. With `V = ½ eᵀ e`, `V̇ = −eᵀ K e < 0` for
//! `e ≠ 0`, so `e → 0` exponentially, each coordinate as `e_j(0) e^{−k_j t}` (Theorem 1 of
//! the paper, for N robots), as long as `J` stays invertible (no robot reaches robot 1).

use serde::{Deserialize, Serialize};

use crate::error::{finite, RobotError};
use crate::formation::wrap_angle;

/// How the formation frame is oriented.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Orientation {
    /// Along the trajectory's tangent (held while the trajectory is at rest).
    Path,
    /// A fixed angle \[rad\].
    Fixed(f64),
}

impl<'de> Deserialize<'de> for Orientation {
    /// `"path"` or a number of radians.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Angle(f64),
            Word(String),
        }
        match Raw::deserialize(d)? {
            Raw::Angle(a) => Ok(Self::Fixed(a)),
            Raw::Word(w) if w == "path" => Ok(Self::Path),
            Raw::Word(w) => Err(serde::de::Error::custom(format!(
                "orientation must be \"path\" or an angle in radians, got \"{w}\""
            ))),
        }
    }
}

/// The number of formation coordinates of `n` robots: `2n`.
#[must_use]
pub fn coordinates_len(n: usize) -> usize {
    2 * n
}

/// Formation coordinates `p` of the points (see the module docs); `p.len() == 2 q.len()`.
pub fn coordinates(q: &[[f64; 2]], p: &mut [f64]) {
    let n = q.len() as f64;
    let (sx, sy) = q
        .iter()
        .fold((0.0, 0.0), |(a, b), pt| (a + pt[0], b + pt[1]));
    p[0] = sx / n;
    p[1] = sy / n;
    for (i, pt) in q.iter().enumerate().skip(1) {
        let (dx, dy) = (pt[0] - q[0][0], pt[1] - q[0][1]);
        p[2 * i] = (dx * dx + dy * dy).sqrt();
        p[2 * i + 1] = dy.atan2(dx);
    }
}

/// `e = p_d − p`, the bearings wrapped to (−π, π].
pub fn error(desired: &[f64], actual: &[f64], e: &mut [f64]) {
    for (j, ((d, a), e)) in desired.iter().zip(actual).zip(e.iter_mut()).enumerate() {
        *e = if j >= 3 && j % 2 == 1 {
            wrap_angle(d - a)
        } else {
            d - a
        };
    }
}

/// The law `q̇_ref = J⁻¹ (ṗ_d + K e)` in closed form; writes each point's reference
/// velocity \[m/s\] into `out`.
pub fn shape_law(
    q: &[[f64; 2]],
    e: &[f64],
    pd_dot: &[f64],
    gains: &ShapeGains,
    out: &mut [[f64; 2]],
) {
    let k = &gains.0;
    let v = |j: usize| pd_dot[j] + k[j] * e[j];
    let n = q.len();
    let (mut sum_x, mut sum_y) = (0.0, 0.0);
    for i in 1..n {
        let (dx, dy) = (q[i][0] - q[0][0], q[i][1] - q[0][1]);
        let d = (dx * dx + dy * dy).sqrt();
        let (c, s) = if d > 0.0 {
            (dx / d, dy / d)
        } else {
            (1.0, 0.0)
        };
        let (vd, vb) = (v(2 * i), d * v(2 * i + 1));
        let r = [c * vd - s * vb, s * vd + c * vb];
        out[i] = r;
        sum_x += r[0];
        sum_y += r[1];
    }
    let p1 = [v(0) - sum_x / n as f64, v(1) - sum_y / n as f64];
    out[0] = p1;
    for o in out.iter_mut().take(n).skip(1) {
        o[0] += p1[0];
        o[1] += p1[1];
    }
}

/// The Jacobian `∂p/∂q` (row-major, `2N × 2N`), for checks; `None` if some `D_i = 0`.
#[must_use]
pub fn jacobian(q: &[[f64; 2]]) -> Option<Vec<Vec<f64>>> {
    let n = q.len();
    let m = 2 * n;
    let mut j = vec![vec![0.0; m]; m];
    for i in 0..n {
        j[0][2 * i] = 1.0 / n as f64;
        j[1][2 * i + 1] = 1.0 / n as f64;
    }
    for i in 1..n {
        let (dx, dy) = (q[i][0] - q[0][0], q[i][1] - q[0][1]);
        let d2 = dx * dx + dy * dy;
        if d2 <= 0.0 {
            return None;
        }
        let d = d2.sqrt();
        let (rd, rb) = (2 * i, 2 * i + 1);
        j[rd][2 * i] = dx / d;
        j[rd][2 * i + 1] = dy / d;
        j[rd][0] = -dx / d;
        j[rd][1] = -dy / d;
        j[rb][2 * i] = -dy / d2;
        j[rb][2 * i + 1] = dx / d2;
        j[rb][0] = dy / d2;
        j[rb][1] = -dx / d2;
    }
    Some(j)
}

/// The diagonal of `K` for the `2N` shape coordinates \[1/s\], all finite and > 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeGains(Vec<f64>);

impl ShapeGains {
    /// Gains for `n` robots from one number (every coordinate) or `2n` numbers.
    pub fn new(k: &[f64], n: usize) -> Result<Self, RobotError> {
        let m = coordinates_len(n);
        let full = match k.len() {
            1 => vec![k[0]; m],
            l if l == m => k.to_vec(),
            l => {
                return Err(RobotError::Invalid {
                    name: "gains".into(),
                    reason: format!(
                        "one gain for every coordinate, or one per coordinate ({m} for {n} \
                         robots: x_C, y_C, then D_i, Phi_i for robots 2..{n}), got {l}"
                    ),
                })
            }
        };
        for (i, &v) in full.iter().enumerate() {
            finite(&format!("gains[{i}]"), v)?;
            if v <= 0.0 {
                return Err(RobotError::OutOfRange {
                    name: format!("gains[{i}]"),
                    value: v,
                    accepted: "> 0: K must be positive definite diagonal for the error \
                               e' = -K e to converge"
                        .into(),
                });
            }
        }
        Ok(Self(full))
    }

    /// Gains of the slot law for `n` robots: one number, one per robot, or one per
    /// coordinate `(x_i, y_i)` (`2n`), each finite and > 0.
    pub fn for_slots(k: &[f64], n: usize) -> Result<Self, RobotError> {
        let full: Vec<f64> = match k.len() {
            1 => vec![k[0]; 2 * n],
            l if l == n => k.iter().flat_map(|&x| [x, x]).collect(),
            l if l == 2 * n => k.to_vec(),
            l => {
                return Err(RobotError::Invalid {
                    name: "gains".into(),
                    reason: format!(
                        "one gain for every robot, one per robot ({n}), or one per coordinate \
                         ({}: x_i, y_i of each robot), got {l}",
                        2 * n
                    ),
                })
            }
        };
        Self::new(&full, n)
    }

    /// The diagonal.
    #[must_use]
    pub fn diagonal(&self) -> &[f64] {
        &self.0
    }
}

/// The desired formation: offsets and orientation, evaluated along a trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeTarget {
    offsets: Vec<[f64; 2]>,
    mean: [f64; 2],
    orientation: Orientation,
}

/// The desired formation at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heading {
    /// θ_d \[rad\].
    pub theta: f64,
    /// θ̇_d \[rad/s\].
    pub rate: f64,
}

impl ShapeTarget {
    /// Offsets `o_i` \[m\] (formation frame) and orientation; at least two robots, and no
    /// robot's offset may equal robot 1's (its bearing from robot 1 would be undefined) or
    /// another robot's (they would be asked to occupy one place).
    pub fn new(offsets: Vec<[f64; 2]>, orientation: Orientation) -> Result<Self, RobotError> {
        if offsets.len() < 2 {
            return Err(RobotError::Invalid {
                name: "robots".into(),
                reason: format!("a formation needs at least 2 robots, got {}", offsets.len()),
            });
        }
        for (i, o) in offsets.iter().enumerate() {
            crate::error::coordinate(&format!("robots[{i}].offset[0]"), o[0])?;
            crate::error::coordinate(&format!("robots[{i}].offset[1]"), o[1])?;
            for (j, p) in offsets.iter().enumerate().take(i) {
                if (o[0] - p[0]).hypot(o[1] - p[1]) < 1e-6 {
                    return Err(RobotError::Invalid {
                        name: format!("robots[{i}].offset"),
                        reason: format!(
                            "[{}, {}] is robot {j}'s offset too: two robots cannot hold one place",
                            o[0], o[1]
                        ),
                    });
                }
            }
        }
        if let Orientation::Fixed(a) = orientation {
            finite("orientation", a)?;
        }
        let n = offsets.len() as f64;
        let mean = offsets
            .iter()
            .fold([0.0, 0.0], |m, o| [m[0] + o[0] / n, m[1] + o[1] / n]);
        Ok(Self {
            offsets,
            mean,
            orientation,
        })
    }

    /// Number of robots.
    #[must_use]
    pub fn len(&self) -> usize {
        self.offsets.len()
    }

    /// Always false (at least two robots).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The offsets \[m\].
    #[must_use]
    pub fn offsets(&self) -> &[[f64; 2]] {
        &self.offsets
    }

    /// The heading from the trajectory's velocity `v` and acceleration `a`; `last` is the
    /// heading to hold when the trajectory is at rest.
    #[must_use]
    pub fn heading(&self, v: [f64; 2], a: [f64; 2], last: f64) -> Heading {
        match self.orientation {
            Orientation::Fixed(theta) => Heading { theta, rate: 0.0 },
            Orientation::Path => {
                let s2 = v[0] * v[0] + v[1] * v[1];
                if s2 < 1e-18 {
                    Heading {
                        theta: last,
                        rate: 0.0,
                    }
                } else {
                    Heading {
                        theta: v[1].atan2(v[0]),
                        rate: (v[0] * a[1] - v[1] * a[0]) / s2,
                    }
                }
            }
        }
    }

    /// Each robot's slot `P_i,d = c + R(θ) o_i` and its velocity
    /// `Ṗ_i,d = v + θ̇ R(θ + π/2) o_i`, at trajectory position `c`, velocity `v` and heading `h`.
    pub fn slots(
        &self,
        c: [f64; 2],
        v: [f64; 2],
        h: Heading,
        points: &mut [[f64; 2]],
        velocities: &mut [[f64; 2]],
    ) {
        let (s, co) = h.theta.sin_cos();
        for ((o, p), pv) in self.offsets.iter().zip(points).zip(velocities) {
            let r = [co * o[0] - s * o[1], s * o[0] + co * o[1]];
            *p = [c[0] + r[0], c[1] + r[1]];
            *pv = [v[0] - h.rate * r[1], v[1] + h.rate * r[0]];
        }
    }

    /// The orientation.
    #[must_use]
    pub fn orientation(&self) -> Orientation {
        self.orientation
    }

    /// The desired coordinates `p_d`, their rates `ṗ_d` and each robot's desired point, at
    /// trajectory position `c`, velocity `v` and heading `h`.
    pub fn desired(
        &self,
        c: [f64; 2],
        v: [f64; 2],
        h: Heading,
        pd: &mut [f64],
        pd_dot: &mut [f64],
        points: &mut [[f64; 2]],
    ) {
        let (s, co) = h.theta.sin_cos();
        let rot = |o: [f64; 2]| [co * o[0] - s * o[1], s * o[0] + co * o[1]];
        let m = rot(self.mean);
        pd[0] = c[0] + m[0];
        pd[1] = c[1] + m[1];
        // d/dt R(θ) ō = θ̇ R(θ + π/2) ō = θ̇ (−m_y, m_x).
        pd_dot[0] = v[0] - h.rate * m[1];
        pd_dot[1] = v[1] + h.rate * m[0];
        let o1 = self.offsets[0];
        for (i, o) in self.offsets.iter().enumerate() {
            let r = rot(*o);
            points[i] = [c[0] + r[0], c[1] + r[1]];
            if i > 0 {
                let (dx, dy) = (o[0] - o1[0], o[1] - o1[1]);
                pd[2 * i] = (dx * dx + dy * dy).sqrt();
                pd[2 * i + 1] = h.theta + dy.atan2(dx);
                pd_dot[2 * i] = 0.0;
                pd_dot[2 * i + 1] = h.rate;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn pts() -> Vec<[f64; 2]> {
        vec![
            [0.1, -0.2],
            [1.0, 0.4],
            [-0.6, 0.9],
            [0.3, -1.5],
            [2.0, 2.0],
        ]
    }

    #[test]
    fn two_robots_reduce_to_the_paper_pair() {
        let q = [[-0.1, -0.35], [0.05, 0.3]];
        let mut p = [0.0; 4];
        coordinates(&q, &mut p);
        let pair = crate::formation::geometry(&[q[0][0], q[0][1], q[1][0], q[1][1]]);
        assert_eq!(p, [pair.xc, pair.yc, pair.distance, pair.bearing]);
        let e = [0.01, -0.02, 0.05, 0.1];
        let pd_dot = [0.1, 0.02, 0.0, 0.0];
        let mut out = [[0.0; 2]; 2];
        shape_law(
            &q,
            &e,
            &pd_dot,
            &ShapeGains::new(&[1.0], 2).unwrap(),
            &mut out,
        );
        let k = crate::FormationGains::new([1.0; 4]).unwrap();
        let qd =
            crate::formation::control_law(&[q[0][0], q[0][1], q[1][0], q[1][1]], &e, &pd_dot, &k);
        for (a, b) in [out[0][0], out[0][1], out[1][0], out[1][1]].iter().zip(qd) {
            assert_abs_diff_eq!(*a, b, epsilon = 1e-15);
        }
    }

    #[test]
    fn law_inverts_the_finite_difference_jacobian() {
        let q = pts();
        let n = q.len();
        // J by central differences of `coordinates`.
        let h = 1e-6;
        let mut jfd = vec![vec![0.0; 2 * n]; 2 * n];
        for col in 0..2 * n {
            let (mut a, mut b) = (q.clone(), q.clone());
            a[col / 2][col % 2] += h;
            b[col / 2][col % 2] -= h;
            let (mut pa, mut pb) = (vec![0.0; 2 * n], vec![0.0; 2 * n]);
            coordinates(&a, &mut pa);
            coordinates(&b, &mut pb);
            for row in 0..2 * n {
                jfd[row][col] = (pa[row] - pb[row]) / (2.0 * h);
            }
        }
        let j = jacobian(&q).unwrap();
        for row in 0..2 * n {
            for col in 0..2 * n {
                assert_abs_diff_eq!(j[row][col], jfd[row][col], epsilon = 1e-7);
            }
        }
        // J q̇_ref = ṗ_d + K e.
        let e: Vec<f64> = (0..2 * n).map(|i| 0.1 * (i as f64).sin()).collect();
        let pd_dot: Vec<f64> = (0..2 * n).map(|i| 0.05 * (i as f64).cos()).collect();
        let gains = ShapeGains::new(&(1..=2 * n).map(|i| i as f64).collect::<Vec<_>>(), n).unwrap();
        let mut out = vec![[0.0; 2]; n];
        shape_law(&q, &e, &pd_dot, &gains, &mut out);
        for row in 0..2 * n {
            let jq: f64 = (0..2 * n).map(|c| j[row][c] * out[c / 2][c % 2]).sum();
            assert_abs_diff_eq!(jq, pd_dot[row] + gains.0[row] * e[row], epsilon = 1e-12);
        }
    }

    #[test]
    fn desired_points_have_the_desired_coordinates() {
        let t = ShapeTarget::new(
            vec![[0.0, 0.0], [-0.5, 0.5], [-0.5, -0.5], [-1.0, 1.0]],
            Orientation::Path,
        )
        .unwrap();
        let h = t.heading([0.1, 0.1], [0.0, 0.01], 0.0);
        assert_abs_diff_eq!(h.theta, std::f64::consts::FRAC_PI_4, epsilon = 1e-15);
        // θ̇ = (vx ay − vy ax)/|v|² = 0.001/0.02.
        assert_abs_diff_eq!(h.rate, 0.05, epsilon = 1e-15);
        let (mut pd, mut pdd, mut points) = (vec![0.0; 8], vec![0.0; 8], vec![[0.0; 2]; 4]);
        t.desired([2.0, 1.0], [0.1, 0.1], h, &mut pd, &mut pdd, &mut points);
        let mut p = vec![0.0; 8];
        coordinates(&points, &mut p);
        for (a, b) in p.iter().zip(&pd) {
            assert_abs_diff_eq!(*a, *b, epsilon = 1e-12);
        }
        let e = ShapeTarget::new(vec![[0.0, 0.0], [0.0, 0.0]], Orientation::Path).unwrap_err();
        assert!(e.to_string().contains("robots[1].offset"), "{e}");
        assert!(ShapeGains::new(&[1.0, 2.0, 3.0], 2).is_err());
        assert!(ShapeGains::new(&[1.0, 0.0, 3.0, 1.0], 2).is_err());
    }
}
