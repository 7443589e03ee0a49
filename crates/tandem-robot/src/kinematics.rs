//! Differential-drive kinematics of an off-axle point P (the paper's eq. (1)).
//!
//! A robot with wheel radius `r` \[m\] and wheel separation `2l` \[m\] is controlled at the
//! point P at distance `a` \[m\] ahead of the midpoint of its wheel axle:
//!
//! `ẋ = v cos φ − a ω sin φ`, `ẏ = v sin φ + a ω cos φ`, `φ̇ = ω`,
//!
//! with `v` \[m/s\] the axle-midpoint speed and `ω` \[rad/s\] the turn rate. The wheel speeds
//! are `ω_R = (v + l ω)/r`, `ω_L = (v − l ω)/r` \[rad/s\].

use serde::{Deserialize, Serialize};

use crate::error::{finite, positive, RobotError};

/// Geometry of a differential-drive robot controlled at an off-axle point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DiffDrive {
    wheel_radius: f64,
    half_track: f64,
    point_offset: f64,
    #[serde(skip)]
    inv_radius: f64,
    #[serde(skip)]
    inv_offset: f64,
    #[serde(skip)]
    r_over_2l: f64,
}

impl DiffDrive {
    /// `wheel_radius` r \[m\] > 0, `half_track` l \[m\] > 0 (half the wheel separation),
    /// `point_offset` a \[m\] finite and non-zero (P on the axle, `a = 0`, cannot move
    /// sideways, so eq. (1) has no inverse).
    pub fn new(wheel_radius: f64, half_track: f64, point_offset: f64) -> Result<Self, RobotError> {
        positive("wheel_radius", wheel_radius)?;
        positive("half_track", half_track)?;
        finite("point_offset", point_offset)?;
        if point_offset == 0.0 {
            return Err(RobotError::OutOfRange {
                name: "point_offset".into(),
                value: point_offset,
                accepted: "a != 0 (the point P must lie off the wheel axle for eq. (1) to be \
                           invertible)"
                    .into(),
            });
        }
        Ok(Self {
            wheel_radius,
            half_track,
            point_offset,
            inv_radius: 1.0 / wheel_radius,
            inv_offset: 1.0 / point_offset,
            r_over_2l: 0.5 * wheel_radius / half_track,
        })
    }

    /// Wheel radius r \[m\].
    #[inline]
    #[must_use]
    pub fn wheel_radius(&self) -> f64 {
        self.wheel_radius
    }
    /// Half the wheel separation, l \[m\].
    #[inline]
    #[must_use]
    pub fn half_track(&self) -> f64 {
        self.half_track
    }
    /// Offset a of the controlled point ahead of the axle \[m\].
    #[inline]
    #[must_use]
    pub fn point_offset(&self) -> f64 {
        self.point_offset
    }

    /// Eq. (1): velocity `(ẋ, ẏ)` \[m/s\] of P for heading φ \[rad\] and body rates `(v, ω)`.
    #[inline]
    #[must_use]
    pub fn point_velocity(&self, phi: f64, v: f64, w: f64) -> (f64, f64) {
        let (s, c) = phi.sin_cos();
        self.point_velocity_sc(s, c, v, w)
    }

    /// [`point_velocity`](Self::point_velocity) with `sin φ, cos φ` given.
    #[inline]
    #[must_use]
    pub fn point_velocity_sc(&self, s: f64, c: f64, v: f64, w: f64) -> (f64, f64) {
        let a = self.point_offset;
        (v * c - a * w * s, v * s + a * w * c)
    }

    /// Inverse of eq. (1): the body rates `(v, ω)` that move P at `(ẋ, ẏ)`:
    /// `v = cos φ ẋ + sin φ ẏ`, `ω = (−sin φ ẋ + cos φ ẏ)/a`.
    #[inline]
    #[must_use]
    pub fn inverse(&self, phi: f64, xd: f64, yd: f64) -> (f64, f64) {
        let (s, c) = phi.sin_cos();
        self.inverse_sc(s, c, xd, yd)
    }

    /// [`inverse`](Self::inverse) with `sin φ, cos φ` given.
    #[inline]
    #[must_use]
    pub fn inverse_sc(&self, s: f64, c: f64, xd: f64, yd: f64) -> (f64, f64) {
        (c * xd + s * yd, (c * yd - s * xd) * self.inv_offset)
    }

    /// Wheel speeds `(ω_R, ω_L)` \[rad/s\] for body rates `(v, ω)`.
    #[inline]
    #[must_use]
    pub fn wheel_speeds(&self, v: f64, w: f64) -> (f64, f64) {
        let lw = self.half_track * w;
        ((v + lw) * self.inv_radius, (v - lw) * self.inv_radius)
    }

    /// Body rates `(v, ω)` from wheel speeds: `v = r(ω_R + ω_L)/2`, `ω = r(ω_R − ω_L)/(2l)`.
    #[inline]
    #[must_use]
    pub fn body_rates(&self, wr: f64, wl: f64) -> (f64, f64) {
        (
            0.5 * self.wheel_radius * (wr + wl),
            self.r_over_2l * (wr - wl),
        )
    }

    /// Position of P for an axle-midpoint pose.
    #[inline]
    #[must_use]
    pub fn point_of(&self, pose: &Pose) -> (f64, f64) {
        let (s, c) = pose.phi.sin_cos();
        (
            pose.x + self.point_offset * c,
            pose.y + self.point_offset * s,
        )
    }

    /// Axle-midpoint pose for P at `(x, y)` with heading φ.
    #[must_use]
    pub fn pose_from_point(&self, x: f64, y: f64, phi: f64) -> Pose {
        let (s, c) = phi.sin_cos();
        Pose {
            x: x - self.point_offset * c,
            y: y - self.point_offset * s,
            phi,
        }
    }
}

/// Pose of the axle midpoint: position \[m\] and heading \[rad\] (not wrapped: it is
/// integrated continuously).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// x \[m\].
    pub x: f64,
    /// y \[m\].
    pub y: f64,
    /// Heading φ \[rad\].
    pub phi: f64,
}

/// A pose with its heading's sine and cosine cached (the hot loop needs them every step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CachedPose {
    /// The pose.
    pub pose: Pose,
    /// `sin φ`.
    pub s: f64,
    /// `cos φ`.
    pub c: f64,
    since_sync: u32,
}

/// Below this `|Δφ|` per step the rotation uses its Taylor series (truncation < 1e-19).
const TAYLOR_MAX: f64 = 0.03;
/// Recompute `sin φ, cos φ` from φ after this many incremental rotations (drift ~1e-13).
const RESYNC: u32 = 1024;

/// `(sin x / x, (cos x − 1)/x, sin x, cos x − 1)` for `|x| <= TAYLOR_MAX`, without
/// cancellation (series truncated after the x⁶ and x⁷ terms).
#[inline]
fn small_rotation(x: f64) -> (f64, f64, f64, f64) {
    // Multiplications by reciprocals: a division costs several times more in this loop.
    const I6: f64 = 1.0 / 6.0;
    const I20: f64 = 1.0 / 20.0;
    const I42: f64 = 1.0 / 42.0;
    const I12: f64 = 1.0 / 12.0;
    const I30: f64 = 1.0 / 30.0;
    const I56: f64 = 1.0 / 56.0;
    let x2 = x * x;
    let sinc = 1.0 - x2 * I6 * (1.0 - x2 * I20 * (1.0 - x2 * I42));
    let cosc = -0.5 * x * (1.0 - x2 * I12 * (1.0 - x2 * I30 * (1.0 - x2 * I56)));
    (sinc, cosc, sinc * x, cosc * x)
}

impl CachedPose {
    /// Cache the heading's sine and cosine.
    #[must_use]
    pub fn new(pose: Pose) -> Self {
        let (s, c) = pose.phi.sin_cos();
        Self {
            pose,
            s,
            c,
            since_sync: 0,
        }
    }

    /// Advance the unicycle `ẋ = v cos φ, ẏ = v sin φ, φ̇ = ω` by `dt` \[s\] with constant
    /// `(v, ω)`, exactly along the arc:
    /// `Δx = v dt (sin φ₁ − sin φ₀)/Δφ`, `Δy = −v dt (cos φ₁ − cos φ₀)/Δφ`, `Δφ = ω dt`.
    /// With `sin φ₁ − sin φ₀ = sin φ₀ (cos Δφ − 1) + cos φ₀ sin Δφ` and the Taylor series of
    /// `sin Δφ/Δφ` and `(cos Δφ − 1)/Δφ` for small steps, there is no cancellation as `ω → 0`
    /// and no trigonometric call in the common case (the heading's sine and cosine are
    /// rotated, and recomputed from φ every 1024 steps).
    #[inline(always)]
    pub fn advance(&mut self, v: f64, w: f64, dt: f64) {
        let dphi = w * dt;
        let (s, c) = (self.s, self.c);
        if dphi.abs() > TAYLOR_MAX {
            // Large turn per step: the differences of sines are well conditioned.
            self.pose.phi += dphi;
            let (s1, c1) = self.pose.phi.sin_cos();
            let q = v / w;
            self.pose.x += q * (s1 - s);
            self.pose.y -= q * (c1 - c);
            (self.s, self.c) = (s1, c1);
            self.since_sync = 0;
            return;
        }
        let (sinc, cosc, sd, cm1) = small_rotation(dphi);
        let vdt = v * dt;
        self.pose.x += vdt * (s * cosc + c * sinc);
        self.pose.y += vdt * (s * sinc - c * cosc);
        self.pose.phi += dphi;
        self.since_sync += 1;
        if self.since_sync >= RESYNC {
            (self.s, self.c) = self.pose.phi.sin_cos();
            self.since_sync = 0;
        } else {
            self.s = s + (s * cm1 + c * sd);
            self.c = c + (c * cm1 - s * sd);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn rejects_bad_geometry() {
        assert!(DiffDrive::new(0.0, 0.1, 0.1).is_err());
        assert!(DiffDrive::new(0.03, -0.1, 0.1).is_err());
        let e = DiffDrive::new(0.03, 0.1, 0.0).unwrap_err().to_string();
        assert!(e.contains("point_offset"), "{e}");
        assert!(DiffDrive::new(0.03, 0.1, f64::NAN).is_err());
    }

    #[test]
    fn constant_rates_trace_the_closed_form_circle() {
        // v, ω constant: the axle midpoint moves on a circle of radius v/ω about
        // (x0 − (v/ω) sin φ0, y0 + (v/ω) cos φ0).
        let (v, w, phi0) = (0.3, 0.7, 0.4);
        let mut p = CachedPose::new(Pose {
            x: 1.0,
            y: -2.0,
            phi: phi0,
        });
        let rho = v / w;
        let (cx, cy) = (1.0 - rho * phi0.sin(), -2.0 + rho * phi0.cos());
        for _ in 0..10_000 {
            p.advance(v, w, 1e-3);
        }
        let phi = phi0 + w * 10.0;
        assert_abs_diff_eq!(p.pose.x, cx + rho * phi.sin(), epsilon = 1e-11);
        assert_abs_diff_eq!(p.pose.y, cy - rho * phi.cos(), epsilon = 1e-11);
        // Straight line limit.
        let mut q = CachedPose::new(Pose {
            x: 0.0,
            y: 0.0,
            phi: 0.3,
        });
        q.advance(2.0, 0.0, 0.5);
        assert_abs_diff_eq!(q.pose.x, 0.3f64.cos(), epsilon = 1e-15);
        assert_abs_diff_eq!(q.pose.y, 0.3f64.sin(), epsilon = 1e-15);
    }
}
