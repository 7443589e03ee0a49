//! The two-robot formation: geometry (eq. (6)), its Jacobian and the tracking law (eq. (7)).
//!
//! With `q = (x1, y1, x2, y2)` the controlled points of the two robots \[m\],
//! `p = (x_C, y_C, D, Φ_C)`: the centre `((x1+x2)/2, (y1+y2)/2)` \[m\], the distance
//! `D = √((x2−x1)² + (y2−y1)²)` \[m\] and the bearing `Φ_C = atan2(y2 − y1, x2 − x1)` \[rad\].

use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Deserializer, Serialize};

use crate::error::{finite, RobotError};

/// Formation variables `p = (x_C, y_C, D, Φ_C)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FormationState {
    /// Centre x \[m\].
    pub xc: f64,
    /// Centre y \[m\].
    pub yc: f64,
    /// Distance between the two points \[m\].
    pub distance: f64,
    /// Bearing of robot 2 seen from robot 1 \[rad\], in (−π, π].
    pub bearing: f64,
}

impl FormationState {
    /// As a vector `(x_C, y_C, D, Φ_C)`.
    #[must_use]
    pub fn to_vector(&self) -> Vector4<f64> {
        Vector4::new(self.xc, self.yc, self.distance, self.bearing)
    }
}

/// Eq. (6): formation variables of two points `q = (x1, y1, x2, y2)` \[m\].
#[inline]
#[must_use]
pub fn geometry(q: &[f64; 4]) -> FormationState {
    let (dx, dy) = (q[2] - q[0], q[3] - q[1]);
    FormationState {
        xc: 0.5 * (q[0] + q[2]),
        yc: 0.5 * (q[1] + q[3]),
        // sqrt of the sum of squares, not hypot: no overflow risk at robot scales, and it is
        // several times cheaper in the control loop.
        distance: (dx * dx + dy * dy).sqrt(),
        bearing: dy.atan2(dx),
    }
}

/// The inverse of eq. (6): the two points of a formation state,
/// `q1 = c − (D/2)(cos Φ, sin Φ)`, `q2 = c + (D/2)(cos Φ, sin Φ)`.
#[must_use]
pub fn points(p: &FormationState) -> [f64; 4] {
    let (s, c) = p.bearing.sin_cos();
    let (hx, hy) = (0.5 * p.distance * c, 0.5 * p.distance * s);
    [p.xc - hx, p.yc - hy, p.xc + hx, p.yc + hy]
}

/// Analytic Jacobian `J = ∂p/∂q` of eq. (6); with `d = q2 − q1`:
/// rows `(½, 0, ½, 0)`, `(0, ½, 0, ½)`, `(−dx, −dy, dx, dy)/D`, `(dy, −dx, −dy, dx)/D²`.
/// Undefined at `D = 0` (returns `None`).
#[must_use]
pub fn jacobian(q: &[f64; 4]) -> Option<Matrix4<f64>> {
    let (dx, dy) = (q[2] - q[0], q[3] - q[1]);
    let d2 = dx * dx + dy * dy;
    if d2 <= 0.0 || !d2.is_finite() {
        return None;
    }
    let d = d2.sqrt();
    Some(Matrix4::new(
        0.5,
        0.0,
        0.5,
        0.0,
        0.0,
        0.5,
        0.0,
        0.5,
        -dx / d,
        -dy / d,
        dx / d,
        dy / d,
        dy / d2,
        -dx / d2,
        -dy / d2,
        dx / d2,
    ))
}

/// `J⁺` in closed form. For `D > 0`, `J` is square and invertible and `J⁺ = J⁻¹ = ∂q/∂p`,
/// the derivative of [`points`]: with `u = (cos Φ, sin Φ)`,
/// `q̇1 = ċ − (Ḋ/2) u − (D/2) Φ̇ u⊥`, `q̇2 = ċ + (Ḋ/2) u + (D/2) Φ̇ u⊥`, `u⊥ = (−sin Φ, cos Φ)`.
/// Written with `cos Φ = dx/D`, `sin Φ = dy/D` it needs no trigonometry, and it stays finite
/// as `D → 0` (the bearing column vanishes): this is the safe handling of the singular
/// neighbourhood, where a numerical pseudo-inverse of `J` would blow up with `1/D`.
#[inline]
#[must_use]
pub fn jacobian_pinv_apply(q: &[f64; 4], pdot: &[f64; 4]) -> [f64; 4] {
    let (dx, dy) = (q[2] - q[0], q[3] - q[1]);
    let d = (dx * dx + dy * dy).sqrt();
    let (c, s) = if d > 0.0 {
        (dx / d, dy / d)
    } else {
        (1.0, 0.0)
    };
    let (xc, yc, dd, db) = (pdot[0], pdot[1], pdot[2], pdot[3]);
    let hd = 0.5 * dd;
    let hb = 0.5 * d * db;
    // u Ḋ/2 + u⊥ D Φ̇/2
    let ox = c * hd - s * hb;
    let oy = s * hd + c * hb;
    [xc - ox, yc - oy, xc + ox, yc + oy]
}

/// The bearing error `wrap(Φ_d − atan2(dy, dx))` of eq. (7), computed as the angle from
/// `d = (dx, dy)` to the desired direction `u_d = (cos Φ_d, sin Φ_d)`:
/// `atan2(d × u_d, d · u_d)`. The control loop calls it every period with a desired bearing
/// that rarely changes, so `sin Φ_d, cos Φ_d` are cached, and for the small errors of a
/// tracking formation (`|d × u_d| <= 0.05 (d · u_d)`) the arctangent is its series
/// `z − z³/3 + … − z¹¹/11` (truncation below `0.05¹³/13 ≈ 1e-18` rad), with no library call;
/// larger errors take `atan2`.
#[derive(Debug, Clone, Copy)]
pub struct BearingError {
    phi_d: f64,
    s: f64,
    c: f64,
}

impl Default for BearingError {
    fn default() -> Self {
        Self {
            phi_d: f64::NAN,
            s: 0.0,
            c: 1.0,
        }
    }
}

impl BearingError {
    /// Largest `|z| = |d × u_d| / (d · u_d)` for the series.
    const SERIES_MAX: f64 = 0.05;

    /// `wrap(Φ_d − atan2(dy, dx))` \[rad\], in (−π, π]; NaN in, NaN out.
    #[inline]
    pub fn of(&mut self, phi_d: f64, dx: f64, dy: f64) -> f64 {
        if phi_d != self.phi_d {
            (self.s, self.c) = phi_d.sin_cos();
            self.phi_d = phi_d;
        }
        let cross = dx * self.s - dy * self.c;
        let dot = dx * self.c + dy * self.s;
        if dot > 0.0 && cross.abs() <= Self::SERIES_MAX * dot {
            const I3: f64 = 1.0 / 3.0;
            const I5: f64 = 1.0 / 5.0;
            const I7: f64 = 1.0 / 7.0;
            const I9: f64 = 1.0 / 9.0;
            const I11: f64 = 1.0 / 11.0;
            let z = cross / dot;
            let z2 = z * z;
            z * (1.0 - z2 * (I3 - z2 * (I5 - z2 * (I7 - z2 * (I9 - z2 * I11)))))
        } else {
            wrap_angle(phi_d - dy.atan2(dx))
        }
    }
}

/// Wrap an angle to (−π, π].
#[inline]
#[must_use]
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    let mut w = a.rem_euclid(TAU);
    if w > PI {
        w -= TAU;
    }
    w
}

/// The diagonal gain matrix `K` of eq. (7) for `(x_C, y_C, D, Φ_C)` \[1/s\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FormationGains([f64; 4]);

impl FormationGains {
    /// Theorem 1: the closed loop `ė = −K e` is asymptotically stable if and only if `K` is
    /// positive definite diagonal, so every entry must be finite and > 0.
    pub fn new(k: [f64; 4]) -> Result<Self, RobotError> {
        const NAMES: [&str; 4] = ["x_C", "y_C", "D", "Phi_C"];
        for (i, &v) in k.iter().enumerate() {
            finite(&format!("gains[{i}] ({})", NAMES[i]), v)?;
            if v <= 0.0 {
                return Err(RobotError::OutOfRange {
                    name: format!("gains[{i}] ({})", NAMES[i]),
                    value: v,
                    accepted: "> 0: Theorem 1 needs K positive definite diagonal, otherwise the \
                               error e' = -K e does not converge"
                        .into(),
                });
            }
        }
        Ok(Self(k))
    }

    /// The diagonal.
    #[must_use]
    pub fn diagonal(&self) -> [f64; 4] {
        self.0
    }
}

impl<'de> Deserialize<'de> for FormationGains {
    /// Exactly four numbers, checked by [`FormationGains::new`].
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let k: [f64; 4] = crate::strict::array(d)?;
        Self::new(k).map_err(serde::de::Error::custom)
    }
}

/// Tracking error `e = p_d − p`, the bearing component wrapped to (−π, π].
#[inline]
#[must_use]
pub fn tracking_error(desired: &FormationState, actual: &FormationState) -> [f64; 4] {
    [
        desired.xc - actual.xc,
        desired.yc - actual.yc,
        desired.distance - actual.distance,
        wrap_angle(desired.bearing - actual.bearing),
    ]
}

/// Eq. (7): `q̇_ref = J⁺ (ṗ_d + K e)` for points `q`, tracking error `e` and the desired
/// formation velocity `ṗ_d`. Returns the reference velocities of the two points \[m/s\].
#[inline]
#[must_use]
pub fn control_law(
    q: &[f64; 4],
    e: &[f64; 4],
    pd_dot: &[f64; 4],
    gains: &FormationGains,
) -> [f64; 4] {
    let k = gains.0;
    let v = [
        pd_dot[0] + k[0] * e[0],
        pd_dot[1] + k[1] * e[1],
        pd_dot[2] + k[2] * e[2],
        pd_dot[3] + k[3] * e[3],
    ];
    jacobian_pinv_apply(q, &v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn geometry_and_points_are_inverse() {
        let q = [0.3, -0.2, -0.4, 0.9];
        let back = points(&geometry(&q));
        for i in 0..4 {
            assert_abs_diff_eq!(back[i], q[i], epsilon = 1e-15);
        }
    }

    #[test]
    fn bearing_error_matches_the_atan2_route() {
        // An independent route: the difference of two library atan2 angles, wrapped.
        let mut be = BearingError::default();
        let mut worst = 0.0f64;
        let mut series = 0;
        for i in 0..=72 {
            let phi_d = -std::f64::consts::PI + f64::from(i) * std::f64::consts::TAU / 72.0;
            for err in [
                0.0, 1e-12, -3e-7, 1e-3, -0.02, 0.0499, -0.05, 0.051, 0.3, -1.0, 2.5, 3.1,
            ] {
                for d in [1e-3, 0.5, 40.0] {
                    let phi = phi_d - err;
                    let (dx, dy) = (d * phi.cos(), d * phi.sin());
                    let want = wrap_angle(phi_d - dy.atan2(dx));
                    let got = be.of(phi_d, dx, dy);
                    worst = worst.max((got - want).abs());
                    series += usize::from(f64::abs(err) < 0.049);
                }
            }
        }
        // Both routes round sin/cos/atan2 at the ulp level of angles up to π: 1e-15 rad.
        assert!(worst < 1e-15, "worst difference {worst:e} rad");
        assert!(series > 1000);
        assert!(be.of(f64::NAN, 1.0, 0.0).is_nan());
        assert!(be.of(0.0, f64::NAN, 0.0).is_nan());
    }

    /// Damped least-squares pseudo-inverse `Jᵀ (J Jᵀ + λ² I)⁻¹` (Nakamura & Hanafusa 1986), a
    /// second, numerical route to `J⁺` that cross-checks [`jacobian_pinv_apply`]; equals
    /// `J⁻¹` for `λ = 0` and invertible `J`.
    fn damped_pinv(j: &Matrix4<f64>, lambda: f64) -> Option<Matrix4<f64>> {
        let jjt = j * j.transpose() + Matrix4::identity() * (lambda * lambda);
        jjt.try_inverse().map(|m| j.transpose() * m)
    }

    #[test]
    fn closed_form_pinv_matches_numerical_inverse_and_is_finite_at_d0() {
        let q = [0.1, 0.2, 0.7, -0.3];
        let j = jacobian(&q).unwrap();
        let inv = j.try_inverse().unwrap();
        let dl = damped_pinv(&j, 0.0).unwrap();
        let v = [0.3, -0.1, 0.05, 0.2];
        let a = jacobian_pinv_apply(&q, &v);
        let b = inv * Vector4::from(v);
        let c = dl * Vector4::from(v);
        for i in 0..4 {
            assert_abs_diff_eq!(a[i], b[i], epsilon = 1e-13);
            assert_abs_diff_eq!(a[i], c[i], epsilon = 1e-12);
        }
        // D = 0: J is undefined, the law stays finite.
        let q0 = [0.5, 0.5, 0.5, 0.5];
        assert!(jacobian(&q0).is_none());
        assert!(jacobian_pinv_apply(&q0, &v).iter().all(|x| x.is_finite()));
    }

    #[test]
    fn gains_must_be_positive() {
        assert!(FormationGains::new([1.0, 2.0, 0.5, 3.0]).is_ok());
        let e = FormationGains::new([1.0, 0.0, 1.0, 1.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("gains[1]") && e.contains("Theorem 1"), "{e}");
        assert!(FormationGains::new([1.0, 1.0, f64::NAN, 1.0]).is_err());
    }

    #[test]
    fn wrap() {
        use std::f64::consts::PI;
        assert_abs_diff_eq!(wrap_angle(3.0 * PI), PI, epsilon = 1e-12);
        assert_abs_diff_eq!(wrap_angle(-PI), PI, epsilon = 1e-12);
        assert_abs_diff_eq!(wrap_angle(0.5 - 4.0 * PI), 0.5, epsilon = 1e-12);
    }
}
