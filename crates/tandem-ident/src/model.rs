//! The identified model: `y(t) = y0 + k x(t)`, with `x` the response of `e^{−hs}/(Ts+1)` to the
//! input deviation `u − u0` held constant between samples (zero-order hold), starting at rest.
//!
//! `u0` is the first input sample: the record is assumed to start in steady state at that
//! operating point (log a little before exciting the plant). The delay is exact: the delayed
//! input switches at `t_i + h`, between samples, and each piece is integrated in closed form,
//! `x ← v + (x − v) e^{−Δ/T}`.

use tandem_plant::{DelayedFopdt, Fopdt};

/// Relative spread of sample intervals below which the grid counts as uniform.
const UNIFORM_TOL: f64 = 1e-9;

/// `true` when all sample intervals are equal to within rounding.
#[must_use]
pub fn is_uniform(t: &[f64]) -> bool {
    if t.len() < 3 {
        return true;
    }
    let d0 = t[1] - t[0];
    t.windows(2)
        .all(|w| ((w[1] - w[0]) - d0).abs() <= UNIFORM_TOL * d0.abs() * (t.len() as f64))
}

/// Unit-gain response `x(t_j)` of `e^{−hs}/(Ts+1)` to the ZOH input `du` on grid `t` (any
/// spacing), from rest; `T > 0`, `h >= 0`. Writes into `out` (resized).
pub fn unit_response(t: &[f64], du: &[f64], h: f64, tc: f64, out: &mut Vec<f64>) {
    let n = t.len().min(du.len());
    out.clear();
    out.resize(n, 0.0);
    if n == 0 {
        return;
    }
    if is_uniform(&t[..n]) && n > 1 {
        if let Ok(p) = Fopdt::new(1.0, h, tc) {
            if let Ok(mut g) = DelayedFopdt::new(&p, t[1] - t[0], 0.0, 0.0) {
                for j in 1..n {
                    out[j] = g.step(du[j - 1]);
                }
                return;
            }
        }
    }
    // General grid: merge sample times with the delayed switching times t_i + h.
    let mut x = 0.0;
    let mut now = t[0];
    let mut v = 0.0; // delayed input currently acting
    let mut p = 0; // next switch index: at t[p] + h the delayed input becomes du[p]
    let advance = |x: f64, v: f64, dt: f64| v + (x - v) * (-dt / tc).exp();
    for j in 1..n {
        let target = t[j];
        while p < n && t[p] + h < target {
            let s = t[p] + h;
            if s > now {
                x = advance(x, v, s - now);
                now = s;
            }
            v = du[p];
            p += 1;
        }
        x = advance(x, v, target - now);
        now = target;
        out[j] = x;
    }
}

/// Exact ZOH discretisation of `e^{−hs}/(Ts+1)` at period `dt` with the delay split as
/// `h = m dt + θ`, `0 <= θ < dt` (the modified z-transform, Jury 1964):
///
/// `x_j = a x_{j−1} + b1 du_{j−1−m} + b2 du_{j−2−m}`, `a = e^{−dt/T}`,
/// `b1 = 1 − e^{−(dt−θ)/T}`, `b2 = e^{−(dt−θ)/T} − a`, with `du_i = 0` for `i < 0` (rest).
///
/// This is the estimator's fast path on uniform grids. It is an independent route from
/// [`unit_response`] (which steps `tandem_plant::DelayedFopdt` or merges switching events),
/// and the two are tested against each other and against the closed-form step response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZohDelay {
    /// Whole samples of delay `m`.
    pub m: usize,
    /// Pole `a = e^{−dt/T}`.
    pub a: f64,
    /// Weight of `du_{j−1−m}`.
    pub b1: f64,
    /// Weight of `du_{j−2−m}`.
    pub b2: f64,
}

impl ZohDelay {
    /// Coefficients for period `dt > 0`, delay `h >= 0`, time constant `tc > 0` \[s\].
    #[must_use]
    pub fn new(dt: f64, h: f64, tc: f64) -> Self {
        let ratio = (h / dt).max(0.0);
        let m = ratio.floor();
        let theta = (h - m * dt).clamp(0.0, dt);
        let a = (-dt / tc).exp();
        let e1 = (-(dt - theta) / tc).exp();
        Self {
            m: if m.is_finite() {
                m as usize
            } else {
                usize::MAX
            },
            a,
            b1: 1.0 - e1,
            b2: e1 - a,
        }
    }

    /// Call `f(j, x_j)` for every sample `j` of the unit-gain response to `du`, in order,
    /// without storing it.
    #[inline]
    pub fn for_each(&self, du: &[f64], mut f: impl FnMut(usize, f64)) {
        let n = du.len();
        let m = self.m;
        let start = m.saturating_add(1).min(n);
        for j in 0..start {
            f(j, 0.0);
        }
        if start >= n {
            return;
        }
        // j = m + 1: only du_0 has arrived.
        let mut x = self.b1 * du[0];
        f(start, x);
        let (a, b1, b2) = (self.a, self.b1, self.b2);
        for j in start + 1..n {
            x = a * x + b1 * du[j - 1 - m] + b2 * du[j - 2 - m];
            f(j, x);
        }
    }

    /// Sums `(Σx, Σx², Σx·w)` of the response against weights `w` (same length as `du`) in one
    /// pass, without storing the response: the kernel of variable projection.
    #[must_use]
    pub fn sums(&self, du: &[f64], w: &[f64]) -> (f64, f64, f64) {
        let n = du.len().min(w.len());
        let m = self.m;
        if m >= n.saturating_sub(1) {
            return (0.0, 0.0, 0.0);
        }
        let (a, b1, b2) = (self.a, self.b1, self.b2);
        let (mut x, mut prev) = (0.0, 0.0);
        let (mut sx, mut sxx, mut sxw) = (0.0, 0.0, 0.0);
        // x_j for j = m+1 .. n−1 uses du_{j−1−m} (= d) and du_{j−2−m} (= prev).
        for (&d, &wj) in du[..n - m - 1].iter().zip(&w[m + 1..n]) {
            x = a * x + b1 * d + b2 * prev;
            prev = d;
            sx += x;
            sxx += x * x;
            sxw += x * wj;
        }
        (sx, sxx, sxw)
    }

    /// [`ZohDelay::sums`] for four time constants sharing one delay (`m` equal) in one pass:
    /// four independent recursions interleaved, so the CPU overlaps their latencies.
    /// Falls back to four passes when the delays differ.
    #[must_use]
    pub fn sums4(z: &[ZohDelay; 4], du: &[f64], w: &[f64]) -> [(f64, f64, f64); 4] {
        let m = z[0].m;
        if z.iter().any(|q| q.m != m) {
            return std::array::from_fn(|i| z[i].sums(du, w));
        }
        let n = du.len().min(w.len());
        if m >= n.saturating_sub(1) {
            return [(0.0, 0.0, 0.0); 4];
        }
        let a: [f64; 4] = std::array::from_fn(|i| z[i].a);
        let b1: [f64; 4] = std::array::from_fn(|i| z[i].b1);
        let b2: [f64; 4] = std::array::from_fn(|i| z[i].b2);
        let mut x = [0.0f64; 4];
        let mut s = [[0.0f64; 3]; 4];
        let mut prev = 0.0;
        for (&d, &wj) in du[..n - m - 1].iter().zip(&w[m + 1..n]) {
            for i in 0..4 {
                x[i] = a[i] * x[i] + b1[i] * d + b2[i] * prev;
                s[i][0] += x[i];
                s[i][1] += x[i] * x[i];
                s[i][2] += x[i] * wj;
            }
            prev = d;
        }
        std::array::from_fn(|i| (s[i][0], s[i][1], s[i][2]))
    }

    /// The response into `out` (resized to `du.len()`).
    pub fn fill(&self, du: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.resize(du.len(), 0.0);
        self.for_each(du, |j, x| out[j] = x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn general_path_matches_uniform_path_and_closed_form() {
        // Two independent routes on the same uniform grid: merged-event integration vs the
        // DelayedFopdt recurrence; and the closed-form step k(1 − e^{−(t−h)/T}).
        let t: Vec<f64> = (0..2000).map(|i| i as f64 * 1e-3).collect();
        let du: Vec<f64> = t
            .iter()
            .map(|&t| if t >= 0.1 { 1.0 } else { 0.0 })
            .collect();
        let (h, tc) = (0.0847, 0.056);
        let mut fast = Vec::new();
        unit_response(&t, &du, h, tc, &mut fast);
        // Force the general path by perturbing one interval far below the sample period.
        let mut t2 = t.clone();
        t2[1999] += 1e-7;
        let mut slow = Vec::new();
        unit_response(&t2, &du, h, tc, &mut slow);
        for j in 0..1999 {
            approx::assert_abs_diff_eq!(fast[j], slow[j], epsilon = 1e-12);
            // The step applied at the sample t = 0.1 acts from 0.1 + h.
            let exact = if t[j] < 0.1 + h {
                0.0
            } else {
                1.0 - (-(t[j] - 0.1 - h) / tc).exp()
            };
            approx::assert_abs_diff_eq!(fast[j], exact, epsilon = 1e-12);
        }
    }

    #[test]
    fn non_uniform_grid_is_exact() {
        // Irregular samples of a step applied at t = 0.05: compare with the closed form.
        let mut t = vec![0.0];
        let mut s = 0.0;
        for i in 0..500 {
            s += 1e-3 * (1.0 + 0.5 * ((i * 7919) % 13) as f64 / 13.0);
            t.push(s);
        }
        let t0 = t.iter().copied().find(|&x| x >= 0.05).unwrap();
        let du: Vec<f64> = t
            .iter()
            .map(|&x| if x >= 0.05 { 2.0 } else { 0.0 })
            .collect();
        let mut x = Vec::new();
        unit_response(&t, &du, 0.031, 0.04, &mut x);
        for (j, &tj) in t.iter().enumerate() {
            let exact = if tj < t0 + 0.031 {
                0.0
            } else {
                2.0 * (1.0 - (-(tj - t0 - 0.031) / 0.04).exp())
            };
            approx::assert_abs_diff_eq!(x[j], exact, epsilon = 1e-12);
        }
    }

    #[test]
    fn zoh_delay_matches_both_other_routes() {
        // Whole, fractional and sub-sample delays; a multi-level input.
        let t: Vec<f64> = (0..3000).map(|i| i as f64 * 2e-3).collect();
        let du: Vec<f64> = t
            .iter()
            .map(|&t| ((t * 3.7).sin() * 4.0).round() / 2.0)
            .collect();
        for &(h, tc) in &[
            (0.0, 0.05),
            (7e-4, 0.02),
            (0.01, 0.3),
            (0.0333, 0.004),
            (1.9, 0.5),
        ] {
            let mut a = Vec::new();
            ZohDelay::new(2e-3, h, tc).fill(&du, &mut a);
            let mut b = Vec::new();
            unit_response(&t, &du, h, tc, &mut b);
            let mut t2 = t.clone();
            t2[2999] += 1e-7; // forces the merged-event integrator
            let mut c = Vec::new();
            unit_response(&t2, &du, h, tc, &mut c);
            for j in 0..2999 {
                approx::assert_abs_diff_eq!(a[j], b[j], epsilon = 1e-11);
                approx::assert_abs_diff_eq!(a[j], c[j], epsilon = 1e-11);
            }
            // Four at once equal four single passes.
            let zs: [ZohDelay; 4] =
                std::array::from_fn(|i| ZohDelay::new(2e-3, h, tc * (1.0 + i as f64)));
            let w0: Vec<f64> = (0..3000).map(|i| (i as f64 * 0.11).sin()).collect();
            let four = ZohDelay::sums4(&zs, &du, &w0);
            for i in 0..4 {
                let one = zs[i].sums(&du, &w0);
                approx::assert_relative_eq!(four[i].0, one.0, max_relative = 1e-14);
                approx::assert_relative_eq!(four[i].1, one.1, max_relative = 1e-14);
                approx::assert_relative_eq!(four[i].2, one.2, max_relative = 1e-14);
            }
            // The one-pass sums equal the sums of the stored response.
            let w: Vec<f64> = (0..3000).map(|i| (i as f64 * 0.37).cos()).collect();
            let (sx, sxx, sxw) = ZohDelay::new(2e-3, h, tc).sums(&du, &w);
            approx::assert_relative_eq!(sx, a.iter().sum::<f64>(), max_relative = 1e-12);
            let s2: f64 = a.iter().map(|x| x * x).sum();
            approx::assert_relative_eq!(sxx, s2, max_relative = 1e-12);
            let s3: f64 = a.iter().zip(&w).map(|(x, w)| x * w).sum();
            approx::assert_relative_eq!(sxw, s3, max_relative = 1e-10, epsilon = 1e-9);
        }
    }
}
