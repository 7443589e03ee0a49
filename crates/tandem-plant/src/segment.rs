//! Streaming step and disturbance metrics over a piecewise-cubic response.
//!
//! A response is fed one segment at a time: on `[t0, t0 + dt]` the output is the cubic Hermite
//! interpolant of its end values and end slopes, `p(s) = c0 + c1 s + c2 s² + c3 s³`,
//! `s = (t − t0)/dt`, with `c0 = y0`, `c1 = dt y0'`, `c2 = 3(y1 − y0) − dt(2y0' + y1')`,
//! `c3 = 2(y0 − y1) + dt(y0' + y1')`. Peaks, band crossings and integrals are then computed on
//! the cubic itself (critical points from its derivative, crossings by bisection on monotone
//! pieces, integrals in closed form between sign changes), so their error is the interpolation
//! error `O(dt⁴)` of a smooth response and nothing is kept but running totals: memory is `O(1)`
//! whatever the horizon.

use crate::metrics::{DisturbanceMetrics, StepMetrics};

/// One cubic Hermite piece of a response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start time \[s\].
    pub t0: f64,
    /// Length \[s\], > 0.
    pub dt: f64,
    /// Power-basis coefficients in `s = (t − t0)/dt`.
    pub c: [f64; 4],
}

impl Segment {
    /// The Hermite cubic through `(t0, y0)` and `(t0 + dt, y1)` with slopes `d0`, `d1` \[1/s\].
    #[must_use]
    pub fn hermite(t0: f64, dt: f64, y0: f64, y1: f64, d0: f64, d1: f64) -> Self {
        let (m0, m1) = (dt * d0, dt * d1);
        Self {
            t0,
            dt,
            c: [
                y0,
                m0,
                3.0 * (y1 - y0) - 2.0 * m0 - m1,
                2.0 * (y0 - y1) + m0 + m1,
            ],
        }
    }

    /// Value at `s ∈ [0, 1]`.
    #[inline]
    #[must_use]
    pub fn at(&self, s: f64) -> f64 {
        let c = &self.c;
        c[0] + s * (c[1] + s * (c[2] + s * c[3]))
    }

    /// Derivative `dp/dt` at `s` \[1/s\].
    #[must_use]
    pub fn slope(&self, s: f64) -> f64 {
        let c = &self.c;
        (c[1] + s * (2.0 * c[2] + 3.0 * s * c[3])) / self.dt
    }

    /// The segment's break points: `0`, the critical points of `p` inside `(0, 1)` in
    /// increasing order, and `1`. `p` is monotone between consecutive break points.
    fn breaks(&self) -> ([f64; 4], usize) {
        let (a, b, c) = (3.0 * self.c[3], 2.0 * self.c[2], self.c[1]);
        let mut out = [0.0, 1.0, 1.0, 1.0];
        let mut n = 1;
        let mut push = |s: f64| {
            if s > 0.0 && s < 1.0 {
                out[n] = s;
                n += 1;
            }
        };
        let scale = a.abs().max(b.abs()).max(c.abs());
        if scale == 0.0 {
        } else if a.abs() <= 1e-14 * scale {
            if b != 0.0 {
                push(-c / b);
            }
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                let q = -0.5 * (b + b.signum() * disc.sqrt());
                let (mut r1, mut r2) = (q / a, if q == 0.0 { 0.0 } else { c / q });
                if r1 > r2 {
                    std::mem::swap(&mut r1, &mut r2);
                }
                push(r1);
                if r2 > r1 {
                    push(r2);
                }
            }
        }
        out[n] = 1.0;
        (out, n + 1)
    }

    /// Largest and smallest values over the segment, with where they occur (`s`).
    fn extremes(&self) -> ((f64, f64), (f64, f64)) {
        let (b, n) = self.breaks();
        let mut hi = (f64::NEG_INFINITY, 0.0);
        let mut lo = (f64::INFINITY, 0.0);
        for &s in &b[..n] {
            let v = self.at(s);
            if v > hi.0 {
                hi = (v, s);
            }
            if v < lo.0 {
                lo = (v, s);
            }
        }
        (hi, lo)
    }

    /// The `s` in `[a, b]` (where `p` is monotone) at which `p = level`, by bisection; the
    /// caller guarantees `p(a)` and `p(b)` bracket `level`.
    fn solve(&self, mut a: f64, mut b: f64, level: f64) -> f64 {
        let fa_below = self.at(a) < level;
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if (self.at(m) < level) == fa_below {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    }

    /// First `s` where `p(s) >= level`, if any.
    fn first_at_or_above(&self, level: f64) -> Option<f64> {
        let (b, n) = self.breaks();
        if self.at(0.0) >= level {
            return Some(0.0);
        }
        for w in b[..n].windows(2) {
            if self.at(w[1]) >= level {
                return Some(self.solve(w[0], w[1], level));
            }
        }
        None
    }

    /// Last `s` where `|p(s) − center| > tol`, if any.
    fn last_outside(&self, center: f64, tol: f64) -> Option<f64> {
        let out = |s: f64| (self.at(s) - center).abs() > tol;
        if out(1.0) {
            return Some(1.0);
        }
        let (b, n) = self.breaks();
        for w in b[..n].windows(2).rev() {
            let (a, e) = (w[0], w[1]);
            if out(a) {
                let va = self.at(a);
                let level = if va > center {
                    center + tol
                } else {
                    center - tol
                };
                return Some(self.solve(a, e, level));
            }
        }
        None
    }

    /// Sub-intervals of `[0, 1]` on which `p` keeps one sign, as `(a, b, sign)`.
    fn sign_pieces(&self, out: &mut Vec<(f64, f64)>) {
        out.clear();
        let (b, n) = self.breaks();
        // At most 3 monotone pieces, so at most 3 sign changes: 5 cuts, on the stack (this
        // runs once per integration step).
        let mut cuts = [0.0f64; 5];
        let mut m = 1;
        for w in b[..n].windows(2) {
            let (fa, fb) = (self.at(w[0]), self.at(w[1]));
            if (fa < 0.0 && fb > 0.0) || (fa > 0.0 && fb < 0.0) {
                cuts[m] = self.solve(w[0], w[1], 0.0);
                m += 1;
            }
        }
        cuts[m] = 1.0;
        for w in cuts[..=m].windows(2) {
            if w[1] > w[0] {
                out.push((w[0], w[1]));
            }
        }
    }
}

/// `∫_a^b q(s) ds` for ascending coefficients `q`.
fn poly_integral(q: &[f64], a: f64, b: f64) -> f64 {
    let prim = |s: f64| {
        q.iter()
            .enumerate()
            .rev()
            .fold(0.0, |acc, (i, c)| acc * s + c / (i as f64 + 1.0))
            * s
    };
    prim(b) - prim(a)
}

/// Running `(∫|e|, ∫e², ∫(t − t_start)|e|)` of a piecewise cubic `e`.
#[derive(Debug, Clone, Default)]
struct Integrals {
    iae: f64,
    ise: f64,
    itae: f64,
    pieces: Vec<(f64, f64)>,
}

impl Integrals {
    fn add(&mut self, e: &Segment, t_start: f64) {
        let c = e.c;
        let sq = [
            c[0] * c[0],
            2.0 * c[0] * c[1],
            c[1] * c[1] + 2.0 * c[0] * c[2],
            2.0 * (c[0] * c[3] + c[1] * c[2]),
            c[2] * c[2] + 2.0 * c[1] * c[3],
            2.0 * c[2] * c[3],
            c[3] * c[3],
        ];
        self.ise += e.dt * poly_integral(&sq, 0.0, 1.0);
        // (t − t_start) = τ0 + s dt with τ0 = t0 − t_start.
        let tau0 = e.t0 - t_start;
        let tp = [
            tau0 * c[0],
            tau0 * c[1] + e.dt * c[0],
            tau0 * c[2] + e.dt * c[1],
            tau0 * c[3] + e.dt * c[2],
            e.dt * c[3],
        ];
        let mut pieces = std::mem::take(&mut self.pieces);
        e.sign_pieces(&mut pieces);
        for &(a, b) in &pieces {
            let sign = if e.at(0.5 * (a + b)) < 0.0 { -1.0 } else { 1.0 };
            self.iae += sign * e.dt * poly_integral(&c, a, b);
            self.itae += sign * e.dt * poly_integral(&tp, a, b);
        }
        self.pieces = pieces;
    }
}

/// Streaming metrics of a unit-normalised reference step response `y/r`.
#[derive(Debug, Clone)]
pub struct StepTracker {
    r: f64,
    band: f64,
    t_start: f64,
    started: bool,
    peak: (f64, f64),
    t10: Option<f64>,
    t90: Option<f64>,
    /// `Some(t)`: inside the band since `t`; `None`: currently outside.
    settled_since: Option<f64>,
    ints: Integrals,
    u_peak: f64,
    y_end: f64,
}

impl StepTracker {
    /// Tracker for a step of amplitude `r` (non-zero, finite) and settling band `band`
    /// (fraction of `|r|`), starting at `t_start` \[s\].
    #[must_use]
    pub fn new(r: f64, band: f64, t_start: f64) -> Self {
        Self {
            r,
            band,
            t_start,
            started: false,
            peak: (f64::NEG_INFINITY, t_start),
            t10: None,
            t90: None,
            settled_since: None,
            ints: Integrals::default(),
            u_peak: 0.0,
            y_end: 0.0,
        }
    }

    /// Add the output segment `y` (in output units) and the control values at its ends.
    pub fn push(&mut self, y: &Segment, u0: f64, u1: f64) {
        let inv = 1.0 / self.r;
        let yn = Segment {
            c: y.c.map(|c| c * inv),
            ..*y
        };
        if !self.started {
            self.started = true;
            if (yn.at(0.0) - 1.0).abs() <= self.band {
                self.settled_since = Some(yn.t0);
            }
        }
        let t_of = |s: f64| yn.t0 + s * yn.dt;
        let ((hi, s_hi), _) = yn.extremes();
        if hi > self.peak.0 {
            self.peak = (hi, t_of(s_hi));
        }
        if self.t10.is_none() {
            self.t10 = yn.first_at_or_above(0.1).map(t_of);
        }
        if self.t90.is_none() {
            self.t90 = yn.first_at_or_above(0.9).map(t_of);
        }
        match yn.last_outside(1.0, self.band) {
            Some(s) if s >= 1.0 => self.settled_since = None,
            Some(s) => self.settled_since = Some(t_of(s)),
            None => {}
        }
        let mut e = Segment {
            c: y.c.map(|c| -c),
            ..*y
        };
        e.c[0] += self.r;
        self.ints.add(&e, self.t_start);
        self.u_peak = self.u_peak.max(u0.abs()).max(u1.abs());
        self.y_end = y.at(1.0);
    }

    /// Overshoot so far \[%\].
    #[must_use]
    pub fn overshoot_pct(&self) -> f64 {
        ((self.peak.0 - 1.0) * 100.0).max(0.0)
    }

    /// The response is outside the settling band at the end of the last segment.
    #[must_use]
    pub fn outside_band(&self) -> bool {
        self.started && self.settled_since.is_none()
    }

    /// The metrics so far; `None` before the first segment.
    #[must_use]
    pub fn finish(&self) -> Option<StepMetrics> {
        if !self.started {
            return None;
        }
        Some(StepMetrics {
            rise_time_s: match (self.t10, self.t90) {
                (Some(a), Some(b)) => Some(b - a),
                _ => None,
            },
            settling_time_s: self.settled_since.map(|t| t - self.t_start),
            settling_band: self.band,
            overshoot_pct: ((self.peak.0 - 1.0) * 100.0).max(0.0),
            peak: self.peak.0 * self.r,
            peak_time_s: self.peak.1 - self.t_start,
            steady_state_error: self.r - self.y_end,
            iae: self.ints.iae,
            ise: self.ints.ise,
            itae: self.ints.itae,
            peak_control_effort: self.u_peak,
        })
    }
}

/// Streaming metrics of a load-disturbance response, deviation `y − r`.
#[derive(Debug, Clone)]
pub struct DisturbanceTracker {
    r: f64,
    tol: f64,
    t_start: f64,
    started: bool,
    peak: (f64, f64),
    settled_since: Option<f64>,
    ints: Integrals,
    e_end: f64,
}

impl DisturbanceTracker {
    /// Tracker for reference `r`, open-loop disturbance effect `kd` (non-zero) and band
    /// `band` (recovery when `|y − r| <= band |kd|`), starting at `t_start` \[s\].
    #[must_use]
    pub fn new(r: f64, kd: f64, band: f64, t_start: f64) -> Self {
        Self {
            r,
            tol: band * kd.abs(),
            t_start,
            started: false,
            peak: (0.0, t_start),
            settled_since: None,
            ints: Integrals::default(),
            e_end: 0.0,
        }
    }

    /// Add the output segment `y`.
    pub fn push(&mut self, y: &Segment) {
        let mut e = *y;
        e.c[0] -= self.r;
        if !self.started {
            self.started = true;
            if e.at(0.0).abs() <= self.tol {
                self.settled_since = Some(e.t0);
            }
        }
        let t_of = |s: f64| e.t0 + s * e.dt;
        let ((hi, s_hi), (lo, s_lo)) = e.extremes();
        let (m, s) = if hi.abs() >= lo.abs() {
            (hi.abs(), s_hi)
        } else {
            (lo.abs(), s_lo)
        };
        if m > self.peak.0 {
            self.peak = (m, t_of(s));
        }
        match e.last_outside(0.0, self.tol) {
            Some(s) if s >= 1.0 => self.settled_since = None,
            Some(s) => self.settled_since = Some(t_of(s)),
            None => {}
        }
        self.ints.add(&e, self.t_start);
        self.e_end = e.at(1.0);
    }

    /// The metrics so far; `None` before the first segment.
    #[must_use]
    pub fn finish(&self) -> Option<DisturbanceMetrics> {
        if !self.started {
            return None;
        }
        Some(DisturbanceMetrics {
            peak_deviation: self.peak.0,
            peak_time_s: self.peak.1 - self.t_start,
            recovery_time_s: self.settled_since.map(|t| t - self.t_start),
            iae: self.ints.iae,
            ise: self.ints.ise,
            final_deviation: self.e_end,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Feed `f` (with derivative `df`) on a uniform grid of `n` pieces over `[0, t_end]`.
    fn feed(f: impl Fn(f64) -> f64, df: impl Fn(f64) -> f64, t_end: f64, n: usize) -> StepMetrics {
        let dt = t_end / n as f64;
        let mut tr = StepTracker::new(1.0, 0.02, 0.0);
        for i in 0..n {
            let (a, b) = (i as f64 * dt, (i + 1) as f64 * dt);
            tr.push(&Segment::hermite(a, dt, f(a), f(b), df(a), df(b)), 0.0, 0.0);
        }
        tr.finish().unwrap()
    }

    #[test]
    fn first_order_closed_forms_on_a_coarse_grid() {
        // y = 1 − e^{−t/τ}: rise τ ln 9, 2 % settling τ ln 50, IAE τ, ISE τ/2, ITAE τ².
        // 300 pieces over 30 τ: a step of τ/10, where sampled metrics would be off by ~1 %.
        let tau = 0.2;
        let m = feed(
            |t| 1.0 - (-t / tau).exp(),
            |t| (-t / tau).exp() / tau,
            30.0 * tau,
            300,
        );
        assert_relative_eq!(m.rise_time_s.unwrap(), tau * 9f64.ln(), max_relative = 1e-5);
        assert_relative_eq!(
            m.settling_time_s.unwrap(),
            tau * 50f64.ln(),
            max_relative = 1e-5
        );
        assert_relative_eq!(m.iae, tau, max_relative = 1e-6);
        assert_relative_eq!(m.ise, tau / 2.0, max_relative = 1e-6);
        assert_relative_eq!(m.itae, tau * tau, max_relative = 1e-6);
        assert!(m.overshoot_pct < 1e-9, "{}", m.overshoot_pct);
    }

    #[test]
    fn second_order_peak_and_iae_with_sign_changes() {
        // Underdamped unit step: overshoot exp(−ζπ/√(1−ζ²)), peak time π/ω_d.
        let (z, wn) = (0.3_f64, 10.0_f64);
        let wd = wn * (1.0 - z * z).sqrt();
        let y = |t: f64| {
            1.0 - (-z * wn * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
        };
        // dy/dt = (ωn/√(1−ζ²)) e^{−ζωn t} sin(ω_d t).
        let dy = |t: f64| wn / (1.0 - z * z).sqrt() * (-z * wn * t).exp() * (wd * t).sin();
        let m = feed(y, dy, 4.0, 400);
        let os = 100.0 * (-z * std::f64::consts::PI / (1.0 - z * z).sqrt()).exp();
        assert_relative_eq!(m.overshoot_pct, os, max_relative = 1e-5);
        assert_relative_eq!(
            m.peak_time_s,
            std::f64::consts::PI / wd,
            max_relative = 1e-4
        );
        // Independent IAE: dense trapezoid on 4e6 samples.
        let n = 4_000_000;
        let h = 4.0 / n as f64;
        let iae: f64 = (0..n)
            .map(|i| {
                0.5 * h * ((1.0 - y(i as f64 * h)).abs() + (1.0 - y((i + 1) as f64 * h)).abs())
            })
            .sum();
        assert_relative_eq!(m.iae, iae, max_relative = 1e-6);
    }

    #[test]
    fn disturbance_peak_and_recovery() {
        // e = t e^{−t}: peak e^{−1} at t = 1, IAE 1, recovery where t e^{−t} = 0.02.
        let mut tr = DisturbanceTracker::new(0.0, 1.0, 0.02, 0.0);
        let f = |t: f64| t * (-t).exp();
        let df = |t: f64| (1.0 - t) * (-t).exp();
        let dt = 0.05;
        for i in 0..800 {
            let (a, b) = (i as f64 * dt, (i + 1) as f64 * dt);
            tr.push(&Segment::hermite(a, dt, f(a), f(b), df(a), df(b)));
        }
        let m = tr.finish().unwrap();
        assert_relative_eq!(m.peak_deviation, (-1f64).exp(), max_relative = 1e-6);
        assert_relative_eq!(m.peak_time_s, 1.0, max_relative = 1e-3);
        assert_relative_eq!(m.iae, 1.0, max_relative = 1e-6);
        let rec = m.recovery_time_s.unwrap();
        assert_relative_eq!(f(rec), 0.02, max_relative = 1e-5);
        assert!(rec > 5.0);
    }
}
