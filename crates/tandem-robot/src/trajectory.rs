//! Desired trajectories with analytic derivatives: the formation centre's path in the plane,
//! and scalar time functions for the desired distance and bearing.

use serde::{Deserialize, Serialize};

use crate::error::{coordinate, finite, positive, RobotError};
use crate::strict::Rows;

/// A planar path `c(t)` \[m\] with its analytic velocity `ċ(t)` \[m/s\].
///
/// Deserialises from a table tagged by `kind` (`sine`, `line`, `circle`, `lemniscate`,
/// `waypoints`); unknown kinds and fields are refused by name. Call
/// [`PlanarPath::validate`] after deserialising.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlanarPath {
    /// The paper's path: `x = x0 + speed·t`, `y = y0 + amplitude·sin(omega·t)`.
    Sine {
        /// Start `(x0, y0)` \[m\] (default the origin).
        #[serde(default)]
        start: [f64; 2],
        /// Forward speed \[m/s\].
        speed: f64,
        /// Lateral amplitude \[m\].
        amplitude: f64,
        /// Angular frequency \[rad/s\].
        omega: f64,
    },
    /// `c(t) = start + velocity·t`.
    Line {
        /// Start \[m\] (default the origin).
        #[serde(default)]
        start: [f64; 2],
        /// Constant velocity \[m/s\].
        velocity: [f64; 2],
    },
    /// `c(t) = center + radius (cos(ω t + phase), sin(ω t + phase))`.
    Circle {
        /// Centre \[m\] (default the origin).
        #[serde(default)]
        center: [f64; 2],
        /// Radius \[m\].
        radius: f64,
        /// Angular rate \[rad/s\] (sign sets the direction).
        omega: f64,
        /// Phase at t = 0 \[rad\] (default 0).
        #[serde(default)]
        phase: f64,
    },
    /// Lemniscate of Gerono (a figure eight):
    /// `c(t) = center + scale (sin(ω t), sin(ω t) cos(ω t))`.
    Lemniscate {
        /// Centre \[m\] (default the origin).
        #[serde(default)]
        center: [f64; 2],
        /// Half-width \[m\].
        scale: f64,
        /// Angular rate \[rad/s\].
        omega: f64,
    },
    /// Timed waypoints joined by a natural cubic spline per axis (C² smooth); before the
    /// first time the path waits at the first point, after the last at the last point.
    Waypoints {
        /// `[[t, x, y], ...]` \[s, m, m\], times strictly increasing.
        points: PlanarSpline,
    },
}

impl PlanarPath {
    /// Check the parameters: finite, positions within ±[`crate::error::MAX_COORDINATE`],
    /// radius and scale > 0. Error names are the field names (`speed`, `radius`, ...).
    pub fn validate(&self) -> Result<(), RobotError> {
        let point = |name: &str, p: &[f64; 2]| -> Result<(), RobotError> {
            coordinate(&format!("{name}[0]"), p[0])?;
            coordinate(&format!("{name}[1]"), p[1]).map(|_| ())
        };
        match self {
            Self::Sine {
                start,
                speed,
                amplitude,
                omega,
            } => {
                point("start", start)?;
                finite("speed", *speed)?;
                coordinate("amplitude", *amplitude)?;
                finite("omega", *omega).map(|_| ())
            }
            Self::Line { start, velocity } => {
                point("start", start)?;
                finite("velocity[0]", velocity[0])?;
                finite("velocity[1]", velocity[1]).map(|_| ())
            }
            Self::Circle {
                center,
                radius,
                omega,
                phase,
            } => {
                point("center", center)?;
                finite("omega", *omega)?;
                finite("phase", *phase)?;
                coordinate("radius", positive("radius", *radius)?).map(|_| ())
            }
            Self::Lemniscate {
                center,
                scale,
                omega,
            } => {
                point("center", center)?;
                finite("omega", *omega)?;
                coordinate("scale", positive("scale", *scale)?).map(|_| ())
            }
            Self::Waypoints { .. } => Ok(()),
        }
    }

    /// Position `c(t)` \[m\] and velocity `ċ(t)` \[m/s\].
    #[inline]
    #[must_use]
    pub fn eval(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        match *self {
            Self::Line { start, velocity } => (
                [start[0] + velocity[0] * t, start[1] + velocity[1] * t],
                velocity,
            ),
            Self::Waypoints { ref points } => points.eval(t),
            _ => {
                let (omega, phase) = self.angle().unwrap_or((0.0, 0.0));
                let (s, c) = (omega * t + phase).sin_cos();
                self.periodic_at(t, s, c)
            }
        }
    }

    /// Acceleration `c̈(t)` \[m/s²\] (analytic; for waypoints the spline's second
    /// derivative, 0 outside the knots).
    #[must_use]
    pub fn accel(&self, t: f64) -> [f64; 2] {
        match *self {
            Self::Line { .. } => [0.0, 0.0],
            Self::Sine {
                amplitude, omega, ..
            } => [0.0, -amplitude * omega * omega * (omega * t).sin()],
            Self::Circle {
                radius,
                omega,
                phase,
                ..
            } => {
                let (s, c) = (omega * t + phase).sin_cos();
                let w2 = omega * omega;
                [-radius * w2 * c, -radius * w2 * s]
            }
            Self::Lemniscate { scale, omega, .. } => {
                let (s, c) = (omega * t).sin_cos();
                let w2 = omega * omega;
                [-scale * w2 * s, -4.0 * scale * w2 * s * c]
            }
            Self::Waypoints { ref points } => [points.x.second(t), points.y.second(t)],
        }
    }

    /// `(ω, phase)` of the angle `θ = ω t + phase` of the periodic kinds.
    fn angle(&self) -> Option<(f64, f64)> {
        match *self {
            Self::Sine { omega, .. } | Self::Lemniscate { omega, .. } => Some((omega, 0.0)),
            Self::Circle { omega, phase, .. } => Some((omega, phase)),
            _ => None,
        }
    }

    /// Position and velocity of a periodic kind from `sin θ, cos θ` (the other kinds: `eval`).
    #[inline(always)]
    fn periodic_at(&self, t: f64, s: f64, c: f64) -> ([f64; 2], [f64; 2]) {
        match *self {
            Self::Sine {
                start,
                speed,
                amplitude,
                omega,
            } => (
                [start[0] + speed * t, start[1] + amplitude * s],
                [speed, amplitude * omega * c],
            ),
            Self::Circle {
                center,
                radius,
                omega,
                ..
            } => (
                [center[0] + radius * c, center[1] + radius * s],
                [-radius * omega * s, radius * omega * c],
            ),
            Self::Lemniscate {
                center,
                scale,
                omega,
            } => (
                [center[0] + scale * s, center[1] + scale * s * c],
                [scale * omega * c, scale * omega * (c * c - s * s)],
            ),
            _ => self.eval(t),
        }
    }
}

/// Evaluates a [`PlanarPath`] on the uniform grid `t_n = n·dt`, as the cascade does every
/// control period. For the periodic kinds the angle `θ_n = ω t_n + φ` advances by a fixed
/// rotation `(sin ωdt, cos ωdt)` instead of a new `sin_cos` per step, and is recomputed from
/// `θ_n` every 256 steps, so the values equal [`PlanarPath::eval`] to ~1e-14 at a fraction of
/// the cost. Any other `n` than the next one is evaluated directly.
#[derive(Debug, Clone)]
pub struct PathStepper<'a> {
    path: &'a PlanarPath,
    dt: f64,
    /// `(omega, phase)` of the periodic kinds.
    angle: Option<(f64, f64)>,
    next: u64,
    s: f64,
    c: f64,
    sd: f64,
    cd: f64,
}

impl<'a> PathStepper<'a> {
    /// A stepper for `path` on the grid `n·dt`.
    #[must_use]
    pub fn new(path: &'a PlanarPath, dt: f64) -> Self {
        let angle = path.angle();
        let (sd, cd) = angle.map_or((0.0, 1.0), |(w, _)| (w * dt).sin_cos());
        Self {
            path,
            dt,
            angle,
            next: u64::MAX,
            s: 0.0,
            c: 1.0,
            sd,
            cd,
        }
    }

    /// Position and velocity at `t = n·dt`.
    #[inline(always)]
    pub fn at(&mut self, n: u64) -> ([f64; 2], [f64; 2]) {
        let t = n as f64 * self.dt;
        let Some((omega, phase)) = self.angle else {
            return self.path.eval(t);
        };
        if n == self.next && !n.is_multiple_of(256) {
            let (s, c) = (self.s, self.c);
            self.s = s * self.cd + c * self.sd;
            self.c = c * self.cd - s * self.sd;
        } else {
            (self.s, self.c) = (omega * t + phase).sin_cos();
        }
        self.next = n.wrapping_add(1);
        self.path.periodic_at(t, self.s, self.c)
    }
}

/// A scalar time function `f(t)` with analytic derivative, for the desired `D` \[m\] and
/// `Φ_C` \[rad\].
///
/// Deserialises from a bare number (a constant) or a table tagged by `kind` (`constant`,
/// `line`, `sine`, `waypoints`). Call [`Scalar::validate`] after deserialising.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Scalar {
    /// `f = value`.
    Constant {
        /// The value.
        value: f64,
    },
    /// `f = start + rate·t`.
    Line {
        /// Value at t = 0.
        start: f64,
        /// Rate per second.
        rate: f64,
    },
    /// `f = offset + amplitude·sin(omega·t + phase)`.
    Sine {
        /// Mean value.
        offset: f64,
        /// Amplitude.
        amplitude: f64,
        /// Angular frequency \[rad/s\].
        omega: f64,
        /// Phase \[rad\] (default 0).
        #[serde(default)]
        phase: f64,
    },
    /// Timed values `[[t, value], ...]` joined by a natural cubic spline.
    Waypoints {
        /// The spline.
        points: Spline,
    },
}

/// The tagged-table form of [`Scalar`] (serde's derive for the table; [`Scalar`]'s own
/// `Deserialize` also takes a bare number).
#[derive(Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum ScalarTable {
    Constant {
        value: f64,
    },
    Line {
        start: f64,
        rate: f64,
    },
    Sine {
        offset: f64,
        amplitude: f64,
        omega: f64,
        #[serde(default)]
        phase: f64,
    },
    Waypoints {
        points: Spline,
    },
}

impl<'de> Deserialize<'de> for Scalar {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Scalar;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a number or a time-function table { kind = \"constant\" | \"line\" | \
                     \"sine\" | \"waypoints\", ... }",
                )
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Scalar, E> {
                Ok(Scalar::Constant { value: v })
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Scalar, E> {
                Ok(Scalar::Constant { value: v as f64 })
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Scalar, E> {
                Ok(Scalar::Constant { value: v as f64 })
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Scalar, A::Error> {
                let t =
                    ScalarTable::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(match t {
                    ScalarTable::Constant { value } => Scalar::Constant { value },
                    ScalarTable::Line { start, rate } => Scalar::Line { start, rate },
                    ScalarTable::Sine {
                        offset,
                        amplitude,
                        omega,
                        phase,
                    } => Scalar::Sine {
                        offset,
                        amplitude,
                        omega,
                        phase,
                    },
                    ScalarTable::Waypoints { points } => Scalar::Waypoints { points },
                })
            }
        }
        d.deserialize_any(V)
    }
}

impl Scalar {
    /// Value and derivative at `t`.
    #[inline]
    #[must_use]
    pub fn eval(&self, t: f64) -> (f64, f64) {
        match *self {
            Self::Constant { value } => (value, 0.0),
            Self::Line { start, rate } => (start + rate * t, rate),
            Self::Sine {
                offset,
                amplitude,
                omega,
                phase,
            } => {
                let (s, c) = (omega * t + phase).sin_cos();
                (offset + amplitude * s, amplitude * omega * c)
            }
            Self::Waypoints { ref points } => points.eval(t),
        }
    }

    /// Check the parameters are finite.
    pub fn validate(&self, name: &str) -> Result<(), RobotError> {
        match *self {
            Self::Constant { value } => finite(name, value).map(|_| ()),
            Self::Line { start, rate } => {
                finite(name, start)?;
                finite(name, rate).map(|_| ())
            }
            Self::Sine {
                offset,
                amplitude,
                omega,
                phase,
            } => {
                for v in [offset, amplitude, omega, phase] {
                    finite(name, v)?;
                }
                Ok(())
            }
            Self::Waypoints { .. } => Ok(()),
        }
    }
}

/// Natural cubic spline through `(t_i, y_i)`, strictly increasing `t_i`; constant outside.
///
/// (De)serialises as its knots `[[t, y], ...]`, validated by [`Spline::new`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Rows<2>", into = "Vec<[f64; 2]>")]
pub struct Spline {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl Spline {
    /// Build from at least two knots; `name` labels errors. Solves the tridiagonal system
    /// for the knot curvatures with `m_0 = m_n = 0` (natural end conditions).
    pub fn new(t: &[f64], y: &[f64], name: &str) -> Result<Self, RobotError> {
        if t.len() != y.len() || t.len() < 2 {
            return Err(RobotError::Invalid {
                name: name.to_string(),
                reason: format!("needs at least 2 waypoints, got {}", t.len().min(y.len())),
            });
        }
        for (i, (&ti, &yi)) in t.iter().zip(y).enumerate() {
            finite(&format!("{name}[{i}] time"), ti)?;
            finite(&format!("{name}[{i}] value"), yi)?;
            if i > 0 && ti <= t[i - 1] {
                return Err(RobotError::Invalid {
                    name: format!("{name}[{i}]"),
                    reason: format!(
                        "waypoint times must increase strictly, got {ti} after {}",
                        t[i - 1]
                    ),
                });
            }
        }
        let n = t.len();
        let mut m = vec![0.0; n];
        if n > 2 {
            // Thomas algorithm on the interior equations.
            let k = n - 2;
            let mut c = vec![0.0; k];
            let mut d = vec![0.0; k];
            for i in 0..k {
                let (h0, h1) = (t[i + 1] - t[i], t[i + 2] - t[i + 1]);
                let a = h0;
                let b = 2.0 * (h0 + h1);
                let cc = h1;
                let rhs = 6.0 * ((y[i + 2] - y[i + 1]) / h1 - (y[i + 1] - y[i]) / h0);
                if i == 0 {
                    c[i] = cc / b;
                    d[i] = rhs / b;
                } else {
                    let den = b - a * c[i - 1];
                    c[i] = cc / den;
                    d[i] = (rhs - a * d[i - 1]) / den;
                }
            }
            for i in (0..k).rev() {
                m[i + 1] = d[i] - if i + 1 < k { c[i] * m[i + 2] } else { 0.0 };
            }
        }
        Ok(Self {
            t: t.to_vec(),
            y: y.to_vec(),
            m,
        })
    }

    /// Second derivative at `t` (0 outside the knots, where the spline is constant).
    #[must_use]
    pub fn second(&self, t: f64) -> f64 {
        let n = self.t.len();
        if t <= self.t[0] || t >= self.t[n - 1] {
            return 0.0;
        }
        let i = self
            .t
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(n - 2);
        let h = self.t[i + 1] - self.t[i];
        let (a, b) = ((self.t[i + 1] - t) / h, (t - self.t[i]) / h);
        a * self.m[i] + b * self.m[i + 1]
    }

    /// The knots `[t, y]`.
    #[must_use]
    pub fn knots(&self) -> Vec<[f64; 2]> {
        self.t.iter().zip(&self.y).map(|(&t, &y)| [t, y]).collect()
    }

    /// Value and derivative at `t`.
    #[must_use]
    pub fn eval(&self, t: f64) -> (f64, f64) {
        let n = self.t.len();
        if t <= self.t[0] {
            return (self.y[0], 0.0);
        }
        if t >= self.t[n - 1] {
            return (self.y[n - 1], 0.0);
        }
        let i = self
            .t
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(n - 2);
        let h = self.t[i + 1] - self.t[i];
        let (a, b) = ((self.t[i + 1] - t) / h, (t - self.t[i]) / h);
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        let (y0, y1) = (self.y[i], self.y[i + 1]);
        let val = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let der = (y1 - y0) / h + ((1.0 - 3.0 * a * a) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0;
        (val, der)
    }
}

impl TryFrom<Rows<2>> for Spline {
    type Error = RobotError;
    fn try_from(Rows(points): Rows<2>) -> Result<Self, RobotError> {
        let t: Vec<f64> = points.iter().map(|p| p[0]).collect();
        let y: Vec<f64> = points.iter().map(|p| p[1]).collect();
        Self::new(&t, &y, "points")
    }
}

impl From<Spline> for Vec<[f64; 2]> {
    fn from(s: Spline) -> Self {
        s.knots()
    }
}

/// Timed planar waypoints `[[t, x, y], ...]` joined by one natural cubic [`Spline`] per
/// axis; (de)serialises as those rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Rows<3>", into = "Vec<[f64; 3]>")]
pub struct PlanarSpline {
    x: Spline,
    y: Spline,
}

impl PlanarSpline {
    /// Build from at least two rows `[t, x, y]` with strictly increasing `t` and positions
    /// within ±[`crate::error::MAX_COORDINATE`]; errors name `points[i]`.
    pub fn new(points: &[[f64; 3]]) -> Result<Self, RobotError> {
        for (i, p) in points.iter().enumerate() {
            coordinate(&format!("points[{i}] x"), p[1])?;
            coordinate(&format!("points[{i}] y"), p[2])?;
        }
        let t: Vec<f64> = points.iter().map(|p| p[0]).collect();
        let x: Vec<f64> = points.iter().map(|p| p[1]).collect();
        let y: Vec<f64> = points.iter().map(|p| p[2]).collect();
        Ok(Self {
            x: Spline::new(&t, &x, "points")?,
            y: Spline::new(&t, &y, "points")?,
        })
    }

    /// Position \[m\] and velocity \[m/s\] at `t`.
    #[must_use]
    pub fn eval(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        let (px, vx) = self.x.eval(t);
        let (py, vy) = self.y.eval(t);
        ([px, py], [vx, vy])
    }
}

impl TryFrom<Rows<3>> for PlanarSpline {
    type Error = RobotError;
    fn try_from(Rows(points): Rows<3>) -> Result<Self, RobotError> {
        Self::new(&points)
    }
}

impl From<PlanarSpline> for Vec<[f64; 3]> {
    fn from(s: PlanarSpline) -> Self {
        s.x.t
            .iter()
            .zip(&s.x.y)
            .zip(&s.y.y)
            .map(|((&t, &x), &y)| [t, x, y])
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn fd_check(f: impl Fn(f64) -> ([f64; 2], [f64; 2]), t: f64) {
        let h = 1e-6;
        let (a, _) = f(t - h);
        let (b, _) = f(t + h);
        let (_, v) = f(t);
        for i in 0..2 {
            let fd = (b[i] - a[i]) / (2.0 * h);
            assert_abs_diff_eq!(fd, v[i], epsilon = 1e-7);
        }
    }

    #[test]
    fn analytic_velocities_match_finite_differences() {
        let x = Spline::new(&[0.0, 2.0, 5.0, 9.0], &[0.0, 1.0, -0.5, 2.0], "x").unwrap();
        let y = Spline::new(&[0.0, 2.0, 5.0, 9.0], &[0.0, 0.3, 1.0, 1.5], "y").unwrap();
        let paths = [
            PlanarPath::Sine {
                start: [0.0, 0.0],
                speed: 0.1,
                amplitude: 0.5,
                omega: 0.1,
            },
            PlanarPath::Line {
                start: [1.0, 2.0],
                velocity: [0.2, -0.1],
            },
            PlanarPath::Circle {
                center: [0.0, 1.0],
                radius: 2.0,
                omega: 0.3,
                phase: 0.2,
            },
            PlanarPath::Lemniscate {
                center: [0.0, 0.0],
                scale: 1.5,
                omega: 0.2,
            },
            PlanarPath::Waypoints {
                points: PlanarSpline { x, y },
            },
        ];
        for p in &paths {
            for t in [0.3, 1.7, 3.3, 6.1, 8.5] {
                fd_check(|t| p.eval(t), t);
            }
        }
    }

    #[test]
    fn stepper_equals_direct_evaluation() {
        for p in [
            PlanarPath::Sine {
                start: [0.5, -1.0],
                speed: 0.1,
                amplitude: 0.5,
                omega: 0.1,
            },
            PlanarPath::Circle {
                center: [0.0, 1.0],
                radius: 2.0,
                omega: -0.3,
                phase: 0.2,
            },
            PlanarPath::Lemniscate {
                center: [0.0, 0.0],
                scale: 1.5,
                omega: 0.7,
            },
            PlanarPath::Line {
                start: [1.0, 2.0],
                velocity: [0.2, -0.1],
            },
        ] {
            let dt = 1e-3;
            let mut st = PathStepper::new(&p, dt);
            let mut worst: f64 = 0.0;
            for n in (0..300_000u64).chain([5, 7, 299_999]) {
                let (a, b) = st.at(n);
                let (c, d) = p.eval(n as f64 * dt);
                for i in 0..2 {
                    worst = worst.max((a[i] - c[i]).abs()).max((b[i] - d[i]).abs());
                }
            }
            // The direct evaluation itself rounds ω t (ulp(210 rad) ≈ 3e-14 at the end), so the
            // two routes agree to a few ulp of the angle times the path's scale.
            assert!(worst < 1e-12, "{p:?}: {worst}");
        }
    }

    #[test]
    fn spline_interpolates_and_is_c2() {
        let ts = [0.0, 1.0, 2.5, 4.0];
        let ys = [1.0, 3.0, 2.0, 0.0];
        let s = Spline::new(&ts, &ys, "w").unwrap();
        for (t, y) in ts.iter().zip(&ys) {
            assert_abs_diff_eq!(s.eval(*t).0, y, epsilon = 1e-12);
        }
        // Derivative continuous across an interior knot.
        let (_, dl) = s.eval(1.0 - 1e-9);
        let (_, dr) = s.eval(1.0 + 1e-9);
        assert_abs_diff_eq!(dl, dr, epsilon = 1e-6);
        // A straight line through collinear points is reproduced exactly.
        let l = Spline::new(&[0.0, 1.0, 3.0], &[0.0, 2.0, 6.0], "l").unwrap();
        assert_abs_diff_eq!(l.eval(2.2).0, 4.4, epsilon = 1e-12);
        assert_abs_diff_eq!(l.eval(2.2).1, 2.0, epsilon = 1e-12);
        // Hand-solved natural spline through (0,0), (1,1), (2,0): m1 = 6(−1 − 1)/(2·2) = −3, so
        // S(0.5) = 0.5 + (0.125 − 0.5)(−3)/6 = 0.6875 and S'(0.5) = 1 + (3·0.25 − 1)(−3)/6 = 1.125.
        let hat = Spline::new(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0], "hat").unwrap();
        let (v, d) = hat.eval(0.5);
        assert!(
            (v - 0.6875).abs() < 1e-15 && (d - 1.125).abs() < 1e-15,
            "{v} {d}"
        );
        assert!(Spline::new(&[0.0, 0.0], &[1.0, 2.0], "bad").is_err());
        assert!(Spline::new(&[0.0], &[1.0], "bad").is_err());
    }

    #[test]
    fn acceleration_matches_finite_differences_of_the_velocity() {
        let x = Spline::new(&[0.0, 2.0, 5.0, 9.0], &[0.0, 1.0, -0.5, 2.0], "x").unwrap();
        let y = Spline::new(&[0.0, 2.0, 5.0, 9.0], &[0.0, 0.3, 1.0, 1.5], "y").unwrap();
        let paths = [
            PlanarPath::Sine {
                start: [0.0, 0.0],
                speed: 0.1,
                amplitude: 0.5,
                omega: 0.3,
            },
            PlanarPath::Circle {
                center: [1.0, 2.0],
                radius: 2.0,
                omega: -0.4,
                phase: 0.7,
            },
            PlanarPath::Lemniscate {
                center: [0.0, 0.0],
                scale: 3.0,
                omega: 0.2,
            },
            PlanarPath::Line {
                start: [0.0, 0.0],
                velocity: [0.3, -0.1],
            },
            PlanarPath::Waypoints {
                points: PlanarSpline { x, y },
            },
        ];
        let h = 1e-5;
        for p in &paths {
            for t in [0.3, 1.1, 3.7, 6.2] {
                let a = p.accel(t);
                for (k, ak) in a.iter().enumerate() {
                    let fd = (p.eval(t + h).1[k] - p.eval(t - h).1[k]) / (2.0 * h);
                    assert_abs_diff_eq!(*ak, fd, epsilon = 1e-6);
                }
            }
        }
    }
}
