//! Exact-delay sampled-data simulation of FOPDT plants and of the PI loop around them.
//!
//! With a zero-order-hold input of period `dt` and `h = (m + f) dt` (`m` whole samples,
//! `0 <= f < 1`), the plant sees input `u[n−m−1]` for the first `f dt` of the interval
//! `[t_n, t_{n+1})` and `u[n−m]` for the rest. Integrating `T ẏ = −y + k u(t−h)` exactly over
//! both pieces gives
//!
//! `y[n+1] = e₁e₂ y[n] + k e₂ (1−e₁) u[n−m−1] + k (1−e₂) u[n−m]`,
//! `e₁ = e^{−f dt/T}`, `e₂ = e^{−(1−f) dt/T}`,
//!
//! which is exact (no rounding of the delay to samples, no Padé approximation).

use serde::{Deserialize, Serialize};

use crate::error::{finite, positive, PlantError};
use crate::Fopdt;

/// A FOPDT plant stepped with a zero-order-hold input at a fixed period, exact in the delay.
#[derive(Debug, Clone)]
pub struct DelayedFopdt {
    c_y: f64,
    c_a: f64,
    c_b: f64,
    buf: Vec<f64>,
    w: usize,
    y: f64,
}

impl DelayedFopdt {
    /// Plant at rest at an operating point: past inputs all `u_init` \[V\], output `y_init`
    /// \[rad/s\] (pass `y_init = k u_init` for a steady state). `dt` \[s\] finite, > 0.
    pub fn new(plant: &Fopdt, dt: f64, u_init: f64, y_init: f64) -> Result<Self, PlantError> {
        positive("dt", dt)?;
        finite("u_init", u_init)?;
        finite("y_init", y_init)?;
        let ratio = plant.h() / dt;
        if ratio > 1e8 {
            return Err(PlantError::OutOfRange {
                name: "dt",
                value: dt,
                accepted: "dt >= h / 1e8 (the delay line would not fit in memory)",
            });
        }
        // Snap to a whole number of samples when h/dt is one up to rounding noise.
        let mut m = ratio.floor();
        let mut f = ratio - m;
        if 1.0 - f < 1e-9 {
            m += 1.0;
            f = 0.0;
        } else if f < 1e-9 {
            f = 0.0;
        }
        let m = m as usize;
        let (k, t) = (plant.k(), plant.t());
        // 1 − e^{−x} computed as −expm1(−x) keeps accuracy for x ≪ 1.
        let one_minus = |x: f64| -(-x).exp_m1();
        let (x1, x2) = (f * dt / t, (1.0 - f) * dt / t);
        let (e1, e2) = ((-x1).exp(), (-x2).exp());
        Ok(Self {
            c_y: e1 * e2,
            c_a: k * e2 * one_minus(x1),
            c_b: k * one_minus(x2),
            buf: vec![u_init; m + 2],
            w: 0,
            y: y_init,
        })
    }

    /// Output `y(t_n)` \[rad/s\] at the current sample.
    #[inline]
    #[must_use]
    pub fn output(&self) -> f64 {
        self.y
    }

    /// Hold input `u` \[V\] over `[t_n, t_{n+1})` and return `y(t_{n+1})`.
    #[inline]
    pub fn step(&mut self, u: f64) -> f64 {
        let len = self.buf.len();
        self.buf[self.w] = u;
        // Ring of length m+2: u[n−m] sits two slots ahead of the write slot, u[n−m−1] one.
        let ia = if self.w + 1 == len { 0 } else { self.w + 1 };
        let ib = if ia + 1 == len { 0 } else { ia + 1 };
        self.y = self.c_y * self.y + self.c_a * self.buf[ia] + self.c_b * self.buf[ib];
        self.w = ia;
        self.y
    }
}

/// What to simulate around a PI loop: a reference step and an input (load) disturbance step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoopSpec {
    /// Simulated time \[s\], > 0.
    pub duration: f64,
    /// Sample period of the digital PI and of the simulation \[s\], > 0.
    pub dt: f64,
    /// Reference step amplitude applied at `t = 0` \[rad/s\].
    pub reference: f64,
    /// Load disturbance step added to the plant input \[V\].
    pub disturbance: f64,
    /// Time of the disturbance step \[s\] (rounded up to the next sample).
    pub disturbance_time: f64,
}

impl LoopSpec {
    /// Unit reference step, no disturbance.
    #[must_use]
    pub fn servo(duration: f64, dt: f64) -> Self {
        Self {
            duration,
            dt,
            reference: 1.0,
            disturbance: 0.0,
            disturbance_time: 0.0,
        }
    }

    /// Unit load disturbance at `t = 0`, zero reference.
    #[must_use]
    pub fn regulator(duration: f64, dt: f64) -> Self {
        Self {
            duration,
            dt,
            reference: 0.0,
            disturbance: 1.0,
            disturbance_time: 0.0,
        }
    }

    /// Default horizon for a plant: `20 (h + |T|)` with `dt = (h + |T|) / 2000`, so metrics are
    /// scale-invariant (the seed-right plant gets 2.8 s at 70 µs).
    #[must_use]
    pub fn default_for(plant: &Fopdt) -> (f64, f64) {
        let scale = plant.h() + plant.t().abs();
        (20.0 * scale, scale / 2000.0)
    }
}

/// A simulated loop: samples at `t_n = n dt`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LoopResponse {
    /// Sample times \[s\].
    pub t: Vec<f64>,
    /// Reference \[rad/s\].
    pub r: Vec<f64>,
    /// Plant output (wheel speed) \[rad/s\].
    pub y: Vec<f64>,
    /// Controller output, after saturation \[V\] (the disturbance is added after it).
    pub u: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_loop_max_error(plant: &Fopdt, dt: f64, steps: usize) -> f64 {
        let mut g = DelayedFopdt::new(plant, dt, 0.0, 0.0).unwrap();
        let mut worst: f64 = 0.0;
        for n in 1..=steps {
            let y = g.step(1.0);
            worst = worst.max((y - plant.open_loop_step(n as f64 * dt)).abs());
        }
        worst
    }

    #[test]
    fn open_loop_matches_closed_form_for_whole_and_fractional_delays() {
        // Independent route: k (1 - e^{-(t-h)/T}), exact for a step (a ZOH signal).
        for &(h, dt) in &[(0.084, 1e-4), (0.084, 3.7e-4), (0.0954, 1e-3), (0.0, 1e-3)] {
            let p = Fopdt::new(1.0646, h, 0.056).unwrap();
            let e = open_loop_max_error(&p, dt, 3000);
            assert!(e < 1e-12, "h={h} dt={dt}: {e}");
        }
        // Delay shorter than one sample.
        let p = Fopdt::new(2.0, 3e-4, 0.01).unwrap();
        assert!(open_loop_max_error(&p, 1e-3, 100) < 1e-12);
        // Unstable plant, T < 0: the exponential grows; compare relative error.
        let p = Fopdt::new(1.0, 0.02, -0.5).unwrap();
        let mut g = DelayedFopdt::new(&p, 7e-4, 0.0, 0.0).unwrap();
        for n in 1..=2000 {
            let y = g.step(1.0);
            let exact = p.open_loop_step(n as f64 * 7e-4);
            assert!((y - exact).abs() <= 1e-10 * exact.abs().max(1.0));
        }
    }
}
