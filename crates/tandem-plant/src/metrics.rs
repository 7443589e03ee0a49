//! Time-domain metrics of a step response and of a load-disturbance response.
//!
//! Integral criteria use the trapezoidal rule on the sampled error `e = r − y`:
//! `IAE = ∫|e| dt`, `ISE = ∫e² dt`, `ITAE = ∫ t |e| dt` (t from the step).

use serde::{Deserialize, Serialize};

/// Metrics of a response to a reference step of amplitude `r` applied at `t[0]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepMetrics {
    /// 10–90 % rise time \[s\] (linear interpolation between samples); `None` if 90 % is never
    /// reached.
    pub rise_time_s: Option<f64>,
    /// Time after which `|y − r| <= band |r|` for good \[s\]; `None` if not settled by the end.
    pub settling_time_s: Option<f64>,
    /// Settling band used, as a fraction of `|r|` (0.02 = 2 %).
    pub settling_band: f64,
    /// Overshoot above the reference \[%\], 0 when the response never exceeds it.
    pub overshoot_pct: f64,
    /// Peak output value \[rad/s\].
    pub peak: f64,
    /// Time of the peak \[s\].
    pub peak_time_s: f64,
    /// `r − y(t_end)` \[rad/s\].
    pub steady_state_error: f64,
    /// Integral of absolute error \[rad\].
    pub iae: f64,
    /// Integral of squared error \[rad²/s\].
    pub ise: f64,
    /// Integral of time-weighted absolute error \[rad·s\].
    pub itae: f64,
    /// Largest |u| over the run \[V\].
    pub peak_control_effort: f64,
}

/// Integral criteria `(IAE, ISE, ITAE)` of the error samples `e` at times `t` (trapezoidal),
/// with time measured from `t0`.
fn integrals(t: &[f64], e: &[f64], t0: f64) -> (f64, f64, f64) {
    let (mut iae, mut ise, mut itae) = (0.0, 0.0, 0.0);
    for i in 1..t.len().min(e.len()) {
        let dt = t[i] - t[i - 1];
        let (a, b) = (e[i - 1].abs(), e[i].abs());
        iae += 0.5 * dt * (a + b);
        ise += 0.5 * dt * (a * a + b * b);
        itae += 0.5 * dt * ((t[i - 1] - t0) * a + (t[i] - t0) * b);
    }
    (iae, ise, itae)
}

/// First time the normalised output `yn` crosses `level` upwards (linear interpolation).
fn crossing(t: &[f64], yn: &[f64], level: f64) -> Option<f64> {
    if yn.first().is_some_and(|&y| y >= level) {
        return t.first().copied();
    }
    (1..yn.len()).find_map(|i| {
        (yn[i - 1] < level && yn[i] >= level)
            .then(|| t[i - 1] + (t[i] - t[i - 1]) * (level - yn[i - 1]) / (yn[i] - yn[i - 1]))
    })
}

/// Time after which `|dev| <= tol` for good (interpolated), `Some(t[0])` if always inside,
/// `None` if outside at the end.
fn settle(t: &[f64], dev: impl Fn(usize) -> f64, tol: f64) -> Option<f64> {
    let n = t.len();
    let last_out = (0..n).rev().find(|&i| dev(i) > tol);
    match last_out {
        None => t.first().copied(),
        Some(i) if i + 1 == n => None,
        Some(i) => {
            let (a, b) = (dev(i), dev(i + 1));
            Some(t[i] + (t[i + 1] - t[i]) * (a - tol) / (a - b))
        }
    }
}

impl StepMetrics {
    /// Metrics of output `y` and control `u` sampled at `t`, for a reference step of
    /// amplitude `r` (non-zero) applied at `t[0]`; `band` is the settling band (e.g. 0.02).
    /// Works for negative steps by normalising with `r`. Returns `None` for empty input or
    /// `r = 0`.
    #[must_use]
    pub fn from_response(t: &[f64], y: &[f64], u: &[f64], r: f64, band: f64) -> Option<Self> {
        let n = t.len().min(y.len());
        if n < 2 || r == 0.0 || !r.is_finite() {
            return None;
        }
        let (t, y) = (&t[..n], &y[..n]);
        let yn: Vec<f64> = y.iter().map(|v| v / r).collect();
        let rise = match (crossing(t, &yn, 0.1), crossing(t, &yn, 0.9)) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        };
        let (imax, ymax) =
            yn.iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |acc, (i, v)| if v > acc.1 { (i, v) } else { acc },
                );
        let e: Vec<f64> = y.iter().map(|v| r - v).collect();
        let (iae, ise, itae) = integrals(t, &e, t[0]);
        Some(Self {
            rise_time_s: rise,
            settling_time_s: settle(t, |i| (yn[i] - 1.0).abs(), band).map(|s| s - t[0]),
            settling_band: band,
            overshoot_pct: ((ymax - 1.0) * 100.0).max(0.0),
            peak: y[imax],
            peak_time_s: t[imax] - t[0],
            steady_state_error: r - y[n - 1],
            iae,
            ise,
            itae,
            peak_control_effort: u.iter().fold(0.0, |m: f64, v| m.max(v.abs())),
        })
    }
}

/// Metrics of the response to a load (input) disturbance step of amplitude `d` at `t[0]`, with
/// the reference held at `r`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DisturbanceMetrics {
    /// Largest `|y − r|` \[rad/s\].
    pub peak_deviation: f64,
    /// Time of the largest deviation after the disturbance \[s\].
    pub peak_time_s: f64,
    /// Time after which `|y − r| <= band |k d|` for good \[s\] (`k d` is the deviation the
    /// disturbance would cause without control); `None` if not recovered by the end.
    pub recovery_time_s: Option<f64>,
    /// Integral of absolute error \[rad\].
    pub iae: f64,
    /// Integral of squared error \[rad²/s\].
    pub ise: f64,
    /// `y(t_end) − r` \[rad/s\].
    pub final_deviation: f64,
}

impl DisturbanceMetrics {
    /// Metrics of `y` sampled at `t` with reference `r`, after a disturbance whose open-loop
    /// effect is `kd = k d` (non-zero); `band` as in [`StepMetrics`].
    #[must_use]
    pub fn from_response(t: &[f64], y: &[f64], r: f64, kd: f64, band: f64) -> Option<Self> {
        let n = t.len().min(y.len());
        if n < 2 || kd == 0.0 || !kd.is_finite() {
            return None;
        }
        let e: Vec<f64> = y[..n].iter().map(|v| v - r).collect();
        let (imax, peak) = e
            .iter()
            .map(|v| v.abs())
            .enumerate()
            .fold((0, 0.0), |acc, (i, v)| if v > acc.1 { (i, v) } else { acc });
        let (iae, ise, _) = integrals(&t[..n], &e, t[0]);
        Some(Self {
            peak_deviation: peak,
            peak_time_s: t[imax] - t[0],
            recovery_time_s: settle(&t[..n], |i| e[i].abs(), band * kd.abs()).map(|s| s - t[0]),
            iae,
            ise,
            final_deviation: e[n - 1],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_step_metrics_match_closed_form() {
        // y = 1 − e^{−t/τ}: rise 10–90 % = τ ln 9, 2 % settling = τ ln 50, IAE = τ, ISE = τ/2,
        // ITAE = τ², no overshoot.
        let tau = 0.2;
        let dt = 1e-5;
        let t: Vec<f64> = (0..600_000).map(|i| i as f64 * dt).collect(); // 6 s = 30 τ: tail e^{-30} negligible
        let y: Vec<f64> = t.iter().map(|t| 1.0 - (-t / tau).exp()).collect();
        let u = vec![1.0; t.len()];
        let m = StepMetrics::from_response(&t, &y, &u, 1.0, 0.02).unwrap();
        assert!((m.rise_time_s.unwrap() - tau * 9f64.ln()).abs() < 1e-8);
        assert!((m.settling_time_s.unwrap() - tau * 50f64.ln()).abs() < 1e-8);
        assert!((m.iae - tau).abs() < 1e-8);
        assert!((m.ise - tau / 2.0).abs() < 1e-8);
        assert!((m.itae - tau * tau).abs() < 1e-8);
        assert!(m.overshoot_pct.abs() < 1e-12);
        // Negative step: the same metrics.
        let yn: Vec<f64> = y.iter().map(|v| -2.0 * v).collect();
        let m2 = StepMetrics::from_response(&t, &yn, &u, -2.0, 0.02).unwrap();
        assert!((m2.rise_time_s.unwrap() - m.rise_time_s.unwrap()).abs() < 1e-9);
    }

    #[test]
    fn second_order_overshoot_matches_closed_form() {
        // Underdamped unit step: overshoot = exp(−ζπ/√(1−ζ²)), peak time π/(ωn√(1−ζ²)).
        let (z, wn) = (0.3_f64, 10.0_f64);
        let wd = wn * (1.0 - z * z).sqrt();
        let dt = 1e-5;
        let t: Vec<f64> = (0..200_000).map(|i| i as f64 * dt).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                1.0 - (-z * wn * t).exp()
                    * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
            })
            .collect();
        let m = StepMetrics::from_response(&t, &y, &[], 1.0, 0.02).unwrap();
        let os = 100.0 * (-z * std::f64::consts::PI / (1.0 - z * z).sqrt()).exp();
        assert!(
            (m.overshoot_pct - os).abs() < 1e-4,
            "{} vs {os}",
            m.overshoot_pct
        );
        assert!((m.peak_time_s - std::f64::consts::PI / wd).abs() < 2e-5);
    }

    #[test]
    fn unsettled_and_degenerate_inputs() {
        let t = [0.0, 1.0, 2.0];
        let y = [0.0, 0.5, 0.7];
        let m = StepMetrics::from_response(&t, &y, &[], 1.0, 0.02).unwrap();
        assert!(m.settling_time_s.is_none());
        assert!(m.rise_time_s.is_none());
        assert!(StepMetrics::from_response(&t, &y, &[], 0.0, 0.02).is_none());
        assert!(StepMetrics::from_response(&[], &[], &[], 1.0, 0.02).is_none());
    }

    #[test]
    fn disturbance_metrics() {
        // e(t) = t e^{−t}: peak at t = 1 of e^{−1}; IAE = 1.
        let dt = 1e-4;
        let t: Vec<f64> = (0..400_000).map(|i| i as f64 * dt).collect();
        let y: Vec<f64> = t.iter().map(|t| t * (-t).exp()).collect();
        let m = DisturbanceMetrics::from_response(&t, &y, 0.0, 1.0, 0.02).unwrap();
        assert!((m.peak_deviation - (-1f64).exp()).abs() < 1e-8);
        assert!((m.peak_time_s - 1.0).abs() < 1e-3);
        assert!((m.iae - 1.0).abs() < 1e-6);
        assert!(m.recovery_time_s.unwrap() > 5.0);
    }
}
