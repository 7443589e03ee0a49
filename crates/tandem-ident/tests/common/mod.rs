//! Test records made independently of the estimator's model code, and an independent
//! brute-force reference optimum.
//!
//! Records: the output is the superposition of the closed-form step responses
//! `k Δu_i (1 − e^{−(t − t_i − h)/T})` of every input change `Δu_i` at sample time `t_i`
//! (zero-order hold), evaluated at the sample times. No recursion, no discretisation, no code
//! shared with `tandem_ident::model`.
#![allow(dead_code)]

use tandem_ident::model::unit_response;

/// Noise and levels: a small LCG + Box–Muller, independent of the crate's generator.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03)
    }
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// Output at sample time `tj` of the plant at rest at `u[0]` before `t[0]`, driven by the
/// ZOH input `u` up to sample `upto` (exclusive), by superposition of step responses.
struct Superposition {
    k: f64,
    h: f64,
    tc: f64,
    /// (switch time t_i + h, Δu_i) of every change so far.
    changes: Vec<(f64, f64)>,
    /// Changes before this index have settled (e^{−40} < 5e-18): their sum is `settled`.
    first_active: usize,
    settled: f64,
    last_u: f64,
}

impl Superposition {
    fn new(k: f64, h: f64, tc: f64, u0: f64) -> Self {
        Self {
            k,
            h,
            tc,
            changes: Vec::new(),
            first_active: 0,
            settled: 0.0,
            last_u: u0,
        }
    }
    fn apply(&mut self, ti: f64, u: f64) {
        if u != self.last_u {
            self.changes.push((ti + self.h, u - self.last_u));
            self.last_u = u;
        }
    }
    fn output(&mut self, tj: f64) -> f64 {
        while self.first_active < self.changes.len() {
            let (s, d) = self.changes[self.first_active];
            if tj - s > 40.0 * self.tc {
                self.settled += d;
                self.first_active += 1;
            } else {
                break;
            }
        }
        let mut y = self.settled;
        for &(s, d) in &self.changes[self.first_active..] {
            if tj > s {
                y += d * (1.0 - (-(tj - s) / self.tc).exp());
            }
        }
        self.k * y
    }
}

/// Open-loop response of `k e^{−hs}/(Ts+1)` to the ZOH input `u`, plant at rest at `u[0]`.
pub fn open_loop(t: &[f64], u: &[f64], k: f64, h: f64, tc: f64) -> Vec<f64> {
    let mut s = Superposition::new(k, h, tc, u[0]);
    let mut y = Vec::with_capacity(t.len());
    for j in 0..t.len() {
        y.push(s.output(t[j]));
        s.apply(t[j], u[j]);
    }
    y
}

/// A closed PI loop with saturation `[u_lo, u_hi]` and conditional integration: at each
/// sample the (noisy) output is measured, then the input is computed and held.
#[allow(clippy::too_many_arguments)]
pub fn closed_loop(
    t: &[f64],
    setpoint: impl Fn(f64) -> f64,
    (k, h, tc): (f64, f64, f64),
    (kp, ki): (f64, f64),
    (u_lo, u_hi): (f64, f64),
    noise: f64,
    rng: &mut Rng,
) -> (Vec<f64>, Vec<f64>) {
    let mut s = Superposition::new(k, h, tc, 0.0);
    let (mut u, mut y) = (Vec::new(), Vec::new());
    let mut integral = 0.0;
    for j in 0..t.len() {
        let ym = s.output(t[j]) + noise * rng.normal();
        let e = setpoint(t[j]) - ym;
        let dt = if j + 1 < t.len() {
            t[j + 1] - t[j]
        } else {
            0.0
        };
        let raw = kp * e + ki * integral;
        let uj = raw.clamp(u_lo, u_hi);
        if (raw - uj).abs() < 1e-15 || (raw > u_hi && e < 0.0) || (raw < u_lo && e > 0.0) {
            integral += e * dt;
        }
        s.apply(t[j], uj);
        u.push(uj);
        y.push(ym);
    }
    (u, y)
}

/// SSE of the best `k`, `y0` for the response `x` (closed-form simple regression).
fn projected(x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let k = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let y0 = my - k * mx;
    let sse = x.iter().zip(y).map(|(a, b)| (b - y0 - k * a).powi(2)).sum();
    (k, y0, sse)
}

/// Independent reference optimum: a brute-force grid over the estimator's default box
/// (`h ∈ [0, span/2]` every quarter sample up to 64 samples, then every sample;
/// `T` at 48 log-spaced points in `[max(Δt/10, 1e-5 span), 2 span]`), then Nelder–Mead in
/// `(h, ln T)` from the 6 best cells, `k` and `y0` by regression. Uses the crate's model
/// function (itself checked against closed forms) but none of its search code.
pub fn reference_optimum(t: &[f64], u: &[f64], y: &[f64]) -> (f64, [f64; 4]) {
    let n = t.len();
    let span = t[n - 1] - t[0];
    let dt = span / (n - 1) as f64;
    let du: Vec<f64> = u.iter().map(|v| v - u[0]).collect();
    let mut x = Vec::new();
    let mut cost = |h: f64, tc: f64| {
        unit_response(t, &du, h, tc, &mut x);
        projected(&x, y)
    };
    let (tlo, thi) = ((dt / 10.0).max(1e-5 * span), 2.0 * span);
    let mut hs: Vec<f64> = (0..256).map(|i| i as f64 * dt / 4.0).collect();
    let mut h = 64.0 * dt;
    while h <= span / 2.0 {
        hs.push(h);
        h += dt;
    }
    let ts: Vec<f64> = (0..48)
        .map(|i| (tlo.ln() + (thi / tlo).ln() * i as f64 / 47.0).exp())
        .collect();
    let mut cells: Vec<(f64, f64, f64)> = Vec::new();
    for &h in &hs {
        for &tc in &ts {
            cells.push((cost(h, tc).2, h, tc));
        }
    }
    cells.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best = (f64::INFINITY, [0.0; 4]);
    for &(_, h0, t0) in cells.iter().take(6) {
        let f = |p: [f64; 2], cost: &mut dyn FnMut(f64, f64) -> (f64, f64, f64)| {
            let h = p[0].clamp(0.0, span / 2.0);
            let tc = p[1].exp().clamp(tlo, thi);
            cost(h, tc).2
        };
        // Nelder–Mead (standard coefficients 1, 2, 0.5, 0.5), 400 iterations.
        let mut s = [
            [h0, t0.ln()],
            [h0 + dt / 3.0, t0.ln()],
            [h0, t0.ln() + 0.05],
        ];
        let mut fs = [f(s[0], &mut cost), f(s[1], &mut cost), f(s[2], &mut cost)];
        for _ in 0..400 {
            let mut idx = [0, 1, 2];
            idx.sort_by(|&a, &b| fs[a].total_cmp(&fs[b]));
            let (b, m, w) = (idx[0], idx[1], idx[2]);
            let c = [(s[b][0] + s[m][0]) / 2.0, (s[b][1] + s[m][1]) / 2.0];
            let at = |a: f64| [c[0] + a * (s[w][0] - c[0]), c[1] + a * (s[w][1] - c[1])];
            let r = at(-1.0);
            let fr = f(r, &mut cost);
            if fr < fs[b] {
                let e = at(-2.0);
                let fe = f(e, &mut cost);
                (s[w], fs[w]) = if fe < fr { (e, fe) } else { (r, fr) };
            } else if fr < fs[m] {
                (s[w], fs[w]) = (r, fr);
            } else {
                let k = at(0.5);
                let fk = f(k, &mut cost);
                if fk < fs[w] {
                    (s[w], fs[w]) = (k, fk);
                } else {
                    for i in [m, w] {
                        s[i] = [(s[i][0] + s[b][0]) / 2.0, (s[i][1] + s[b][1]) / 2.0];
                        fs[i] = f(s[i], &mut cost);
                    }
                }
            }
        }
        let i = (0..3).min_by(|&a, &b| fs[a].total_cmp(&fs[b])).unwrap();
        let h = s[i][0].clamp(0.0, span / 2.0);
        let tc = s[i][1].exp().clamp(tlo, thi);
        let (k, y0, sse) = cost(h, tc);
        if sse < best.0 {
            best = (sse, [k, h, tc, y0]);
        }
    }
    best
}
