//! The formation laws: what each robot's point P should do, from the measured points and
//! the desired formation.
//!
//! * [`Law::Pair`] — the paper's eq. (7) for two robots: `p = (x_C, y_C, D, Φ_C)`,
//!   `q̇_ref = J⁺ (ṗ_d + K e)` ([`crate::formation`]).
//! * [`Law::Coordinates`] — eq. (7) for N robots on the coordinates of [`crate::shape`]:
//!   the centroid, then each robot's distance and bearing *seen from robot 1*. The
//!   coordinates single out robot 1, so the transients depend on the order in which the
//!   robots are listed: swapping two entries of the same scene changes every path (and can
//!   turn a clean manoeuvre into a head-on meeting). The converged formation does not
//!   depend on the order.
//! * [`Law::Slots`] — each point tracks its own slot, `u_i = Ṗ_i,d + K_i (P_i,d − P_i)`,
//!   with `P_i,d = p_d + R(θ_d) o_i` (the default for shapes).
//!
//! **Convergence of the slot law.** With ideal inner loops each point moves at its
//! command, `Ṗ_i = u_i`, so the error `e_i = P_i,d − P_i` obeys `ė_i = Ṗ_i,d − u_i = −K_i e_i`:
//! with `V = ½ Σ |e_i|²`, `V̇ = −Σ e_iᵀ K_i e_i < 0` for `e ≠ 0`, and each component decays
//! as `e(0) e^{−k t}`. With equal x and y gains the error vector keeps its direction, so
//! each robot moves along a straight line in the formation's moving frame. Nothing in the
//! law refers to another robot: it is independent of the order of the robots and has no
//! singularity (no Jacobian is inverted). Robots interact only through the safety filter.

use serde::{Deserialize, Serialize};

use crate::formation::FormationGains;
use crate::shape::{ShapeGains, ShapeTarget};
use crate::trajectory::{PathStepper, PlanarPath, Scalar};

/// A formation law and its parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum Law {
    /// The paper's two-robot law, eq. (7), with desired distance and bearing.
    Pair {
        /// Desired distance D \[m\].
        distance: Scalar,
        /// Desired bearing Φ_C \[rad\].
        bearing: Scalar,
        /// The diagonal of K for `(x_C, y_C, D, Φ_C)` \[1/s\].
        gains: FormationGains,
    },
    /// Eq. (7) on the N-robot coordinates (centroid, distances and bearings from robot 1).
    Coordinates {
        /// Offsets and orientation.
        target: ShapeTarget,
        /// The diagonal of K for `(x_C, y_C, D_2, Φ_2, …)` \[1/s\].
        gains: ShapeGains,
    },
    /// Each point tracks its own slot.
    Slots {
        /// Offsets and orientation.
        target: ShapeTarget,
        /// The diagonal of K for `(x_1, y_1, x_2, y_2, …)` \[1/s\].
        gains: ShapeGains,
    },
}

/// The family of a formation, as scenario files (`[formation] kind`) and reports name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FormationKind {
    /// The paper's two-robot law, eq. (7): `distance` and `bearing` (the default).
    #[default]
    Pair,
    /// N ≥ 2 robots holding their `offset`s in the formation frame (laws `coordinates` and
    /// `slots`).
    Shape,
}

impl FormationKind {
    /// `"pair"` or `"shape"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Pair => "pair",
            Self::Shape => "shape",
        }
    }
}

impl std::fmt::Display for FormationKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The law's name, as in scenario files and reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LawName {
    /// [`Law::Pair`].
    Pair,
    /// [`Law::Coordinates`].
    Coordinates,
    /// [`Law::Slots`].
    Slots,
}

impl LawName {
    /// `"pair"`, `"coordinates"` or `"slots"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Pair => "pair",
            Self::Coordinates => "coordinates",
            Self::Slots => "slots",
        }
    }

    /// The formation family the law belongs to.
    #[must_use]
    pub fn kind(self) -> FormationKind {
        match self {
            Self::Pair => FormationKind::Pair,
            Self::Coordinates | Self::Slots => FormationKind::Shape,
        }
    }
}

impl Law {
    /// The law's name.
    #[must_use]
    pub fn name(&self) -> LawName {
        match self {
            Self::Pair { .. } => LawName::Pair,
            Self::Coordinates { .. } => LawName::Coordinates,
            Self::Slots { .. } => LawName::Slots,
        }
    }

    /// The diagonal of K \[1/s\].
    #[must_use]
    pub fn gains(&self) -> Vec<f64> {
        match self {
            Self::Pair { gains, .. } => gains.diagonal().to_vec(),
            Self::Coordinates { gains, .. } | Self::Slots { gains, .. } => {
                gains.diagonal().to_vec()
            }
        }
    }

    /// The shape target of the N-robot laws.
    #[must_use]
    pub fn target(&self) -> Option<&ShapeTarget> {
        match self {
            Self::Pair { .. } => None,
            Self::Coordinates { target, .. } | Self::Slots { target, .. } => Some(target),
        }
    }
}

/// The slot law: `u_i = Ṗ_i,d + K_i (P_i,d − P_i)`, `K_i = diag(k_{2i}, k_{2i+1})`.
pub fn slots_law(
    q: &[[f64; 2]],
    desired: &[[f64; 2]],
    desired_velocity: &[[f64; 2]],
    gains: &ShapeGains,
    out: &mut [[f64; 2]],
) {
    let k = gains.diagonal();
    for (i, ((o, p), (d, dv))) in out
        .iter_mut()
        .zip(q)
        .zip(desired.iter().zip(desired_velocity))
        .enumerate()
    {
        *o = [
            dv[0] + k[2 * i] * (d[0] - p[0]),
            dv[1] + k[2 * i + 1] * (d[1] - p[1]),
        ];
    }
}

/// The heading a path-oriented formation holds from `t = 0`: the direction in which the
/// path first leaves rest. When the path moves at `t = 0` this is its tangent there; when
/// it starts at rest (a waypoint spline from standstill), it is the direction of the first
/// motion, found by stepping the path at `dt` up to `horizon` \[s\]. A path that never moves
/// holds 0 rad.
#[must_use]
pub fn departure_heading(path: &PlanarPath, dt: f64, horizon: f64) -> f64 {
    let mut stepper = PathStepper::new(path, dt);
    let steps = (horizon / dt).ceil().max(0.0) as u64;
    for n in 0..=steps {
        let (_, v) = stepper.at(n);
        if v[0] * v[0] + v[1] * v[1] >= 1e-18 {
            return v[1].atan2(v[0]);
        }
    }
    0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::Orientation;

    #[test]
    fn slot_law_is_independent_of_the_order() {
        let q = [[0.0, 0.0], [1.0, 0.5], [-0.4, 0.9]];
        let d = [[0.2, 0.1], [0.8, 0.8], [-1.0, 1.0]];
        let dv = [[0.1, 0.0], [0.1, 0.0], [0.1, 0.0]];
        let g = ShapeGains::new(&[0.5], 3).unwrap();
        let mut out = [[0.0; 2]; 3];
        slots_law(&q, &d, &dv, &g, &mut out);
        let perm = [2, 0, 1];
        let (qp, dp, dvp): (Vec<_>, Vec<_>, Vec<_>) = (
            perm.iter().map(|&i| q[i]).collect(),
            perm.iter().map(|&i| d[i]).collect(),
            perm.iter().map(|&i| dv[i]).collect(),
        );
        let mut outp = [[0.0; 2]; 3];
        slots_law(&qp, &dp, &dvp, &g, &mut outp);
        for (k, &i) in perm.iter().enumerate() {
            assert_eq!(outp[k], out[i]);
        }
        assert_eq!(out[0], [0.1 + 0.5 * 0.2, 0.5 * 0.1]);
    }

    #[test]
    fn a_path_from_rest_is_oriented_by_its_first_motion() {
        // Waypoints from t = 5 s: at rest before, then moving north (about 90°), not 0.
        let path: PlanarPath = serde_json::from_str(
            r#"{"kind": "waypoints", "points": [[5, 0, 0], [15, 0, 10], [25, 3, 20]]}"#,
        )
        .unwrap();
        let h = departure_heading(&path, 1e-3, 20.0);
        let (_, v) = path.eval(5.001);
        assert!((h - v[1].atan2(v[0])).abs() < 1e-6, "{h}");
        assert!(h > 1.2 && h < 1.8, "{h}");
        let still: PlanarPath =
            serde_json::from_str(r#"{"kind": "line", "velocity": [0, 0]}"#).unwrap();
        assert_eq!(departure_heading(&still, 1e-3, 5.0), 0.0);
        let _ = Orientation::Path;
    }
}
