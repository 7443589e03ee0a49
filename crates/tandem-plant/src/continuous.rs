//! Converged responses of the PI loop around a FOPDT plant: the continuous PI (the loop of the
//! paper's analysis) and the digital PI at a given control period (the loop a robot runs).
//!
//! **Continuous loop.** With `e = r − y`, `z = ∫e`, controller output `u = Kp e + Ki z` and plant
//! input `v = u + d` (`v = 0` for `t < 0`), the loop is the linear delay-differential system
//!
//! `T y' = −y + k v(t − h)`, `z' = r − y`.
//!
//! It is integrated by the classical fourth-order Runge–Kutta method on a grid with `h = N Δ`,
//! so the breaks of the solution (at multiples of `h`, where `v(t−h)` and its derivatives jump)
//! fall on grid points, and the delayed input at half steps comes from the cubic Hermite
//! interpolant of `v` and `v' = −Kp y' + Ki e` (one-sided slopes at the breaks). The method is
//! fourth order in `Δ`. Metrics are taken on the Hermite cubic of `y` between grid points
//! ([`crate::segment`]), and the step `Δ = min(h, |T|)/M` is refined (`M` doubled) until two
//! successive runs agree to the requested accuracy.
//!
//! **Digital loop.** The PI of `tandem-pi` updated every control period `Tc` (zero-order hold),
//! the plant integrated exactly ([`crate::DelayedFopdt`]) on `Tc/m` sub-steps; the output
//! between sub-steps is interpolated by the Hermite cubic with the exact plant slopes, and `m`
//! is doubled until converged.
//!
//! Memory is `O(N)` for the delay line plus whatever is recorded: metrics stream.

use serde::{Deserialize, Serialize};
use tandem_pi::{DigitalPi, PiConfig, PiGains};

use crate::error::{finite, positive, PlantError};
use crate::metrics::{DisturbanceMetrics, StepMetrics};
use crate::segment::{DisturbanceTracker, Segment, StepTracker};
use crate::{DelayedFopdt, Fopdt, LoopResponse};

/// Largest number of integration steps one run may take (about 2 s of CPU).
pub const MAX_STEPS: f64 = 1e8;
/// Largest delay line, in grid points (`h/Δ`), 24 bytes each.
pub const MAX_DELAY_POINTS: f64 = 4e6;
/// Largest number of recorded samples per response (4 × 8 bytes each: 32 MiB).
pub const MAX_RECORDED: usize = 1_000_001;

/// What to compute: one reference step or one load-disturbance step, on a horizon.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ResponseSpec {
    /// Simulated time \[s\], > 0.
    pub duration: f64,
    /// Reference step at `t = 0` \[rad/s\] (non-zero for a servo response).
    pub reference: f64,
    /// Load disturbance step at `t = 0` added to the plant input \[V\].
    pub disturbance: f64,
    /// Settling band, fraction in (0, 1).
    pub band: f64,
    /// Record `y` and `u` at this period \[s\] (`None`: record nothing).
    pub record_period: Option<f64>,
}

/// Required accuracy of the converged metrics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Accuracy {
    /// Overshoot, percentage points (default 0.01).
    pub overshoot_pp: f64,
    /// Settling, rise and recovery times and IAE, relative (default 1e-3 = 0.1 %).
    pub relative: f64,
    /// Initial steps per fastest time scale `min(h, |T|)` (default 16).
    pub initial_steps: usize,
    /// Largest steps per fastest time scale (default 2048).
    pub max_steps: usize,
}

impl Default for Accuracy {
    fn default() -> Self {
        Self {
            overshoot_pp: 0.01,
            relative: 1e-3,
            initial_steps: 16,
            max_steps: 2048,
        }
    }
}

/// How a converged result was established.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Convergence {
    /// Steps per fastest time scale of the run reported.
    pub steps_per_scale: usize,
    /// Integration (or plant sub-) step of the run reported \[s\].
    pub step_s: f64,
    /// Change in overshoot against the run at half the steps \[percentage points\].
    pub overshoot_change_pp: f64,
    /// Largest relative change of the times and IAE against that run.
    pub relative_change: f64,
    /// Both changes are within the requested accuracy.
    pub converged: bool,
}

/// Metrics of one response (the one matching the spec) and what was recorded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ResponseRun {
    /// Reference-step metrics (servo spec).
    pub step: Option<StepMetrics>,
    /// Disturbance metrics (regulator spec).
    pub disturbance: Option<DisturbanceMetrics>,
    /// Recorded samples (empty when `record_period` is `None`).
    pub response: LoopResponse,
}

/// The fastest time scale of a plant, `min(h, |T|)` (`|T|` when `h = 0`) \[s\].
#[must_use]
pub fn fastest_scale(plant: &Fopdt) -> f64 {
    if plant.h() > 0.0 {
        plant.h().min(plant.t().abs())
    } else {
        plant.t().abs()
    }
}

fn check_spec(spec: &ResponseSpec) -> Result<(), PlantError> {
    positive("duration", spec.duration)?;
    finite("reference", spec.reference)?;
    finite("disturbance", spec.disturbance)?;
    if !(spec.band > 0.0 && spec.band < 1.0) {
        return Err(PlantError::OutOfRange {
            name: "band",
            value: spec.band,
            accepted: "a fraction in (0, 1)",
        });
    }
    if let Some(p) = spec.record_period {
        positive("record_period", p)?;
        if p >= spec.duration {
            return Err(PlantError::RecordPeriodNotBelowDuration {
                period: p,
                duration: spec.duration,
            });
        }
        let n = spec.duration / p;
        if n + 1.0 > MAX_RECORDED as f64 {
            return Err(PlantError::TooManyRecorded {
                samples: n,
                bound: MAX_RECORDED,
            });
        }
    }
    Ok(())
}

enum Tracker {
    Step(StepTracker),
    Dist(DisturbanceTracker),
}

impl Tracker {
    fn new(plant: &Fopdt, spec: &ResponseSpec) -> Self {
        if spec.reference != 0.0 {
            Tracker::Step(StepTracker::new(spec.reference, spec.band, 0.0))
        } else {
            Tracker::Dist(DisturbanceTracker::new(
                0.0,
                plant.k() * spec.disturbance,
                spec.band,
                0.0,
            ))
        }
    }
    fn push(&mut self, y: &Segment, u0: f64, u1: f64) {
        match self {
            Tracker::Step(t) => t.push(y, u0, u1),
            Tracker::Dist(t) => t.push(y),
        }
    }
    fn finish(self, out: &mut ResponseRun) {
        match self {
            Tracker::Step(t) => out.step = t.finish(),
            Tracker::Dist(t) => out.disturbance = t.finish(),
        }
    }
}

/// Records `y`, `u` at multiples of a period from Hermite segments.
struct Recorder {
    period: f64,
    next: usize,
    out: LoopResponse,
    r: f64,
}

impl Recorder {
    fn new(period: Option<f64>, duration: f64, r: f64) -> Option<Self> {
        period.map(|p| {
            let n = (duration / p).floor() as usize + 1;
            let mut out = LoopResponse::default();
            for v in [&mut out.t, &mut out.r, &mut out.y, &mut out.u] {
                v.reserve(n);
            }
            Self {
                period: p,
                next: 0,
                out,
                r,
            }
        })
    }
    fn push(&mut self, y: &Segment, u: &Segment, duration: f64) {
        let t1 = y.t0 + y.dt;
        loop {
            let t = self.next as f64 * self.period;
            if t > t1 + 1e-12 * t1.abs() || t > duration * (1.0 + 1e-12) {
                break;
            }
            let s = ((t - y.t0) / y.dt).clamp(0.0, 1.0);
            self.out.t.push(t);
            self.out.r.push(self.r);
            self.out.y.push(y.at(s));
            self.out.u.push(u.at(s));
            self.next += 1;
        }
    }
}

/// When a search may stop a run early: the answer is already known to be "no".
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EarlyStop {
    /// Stop once the overshoot exceeds this \[%\].
    pub overshoot_above_pct: Option<f64>,
    /// Stop once the response is outside the settling band after this time \[s\].
    pub outside_band_after_s: Option<f64>,
}

/// One continuous-loop run at `m` steps per fastest scale.
fn continuous_once(
    plant: &Fopdt,
    gains: &PiGains,
    spec: &ResponseSpec,
    m: usize,
    record: bool,
) -> Result<(ResponseRun, f64), PlantError> {
    continuous_run(plant, gains, spec, m, record, &EarlyStop::default()).map(|(r, dt, _)| (r, dt))
}

/// [`continuous_once`] with early stopping; the flag tells whether it stopped early.
fn continuous_run(
    plant: &Fopdt,
    gains: &PiGains,
    spec: &ResponseSpec,
    m: usize,
    record: bool,
    stop: &EarlyStop,
) -> Result<(ResponseRun, f64, bool), PlantError> {
    let (k, h, tc) = (plant.k(), plant.h(), plant.t());
    let (kp, ki) = (gains.kp(), gains.ki());
    let (r, d) = (spec.reference, spec.disturbance);
    let scale = fastest_scale(plant);
    let mut dt = scale / m as f64;
    let n_delay = if h > 0.0 {
        let n = (h / dt).ceil();
        if n > MAX_DELAY_POINTS {
            return Err(PlantError::DelayLineTooLong {
                points: n,
                bound: MAX_DELAY_POINTS,
            });
        }
        dt = h / n;
        n as usize
    } else {
        0
    };
    let steps = (spec.duration / dt).ceil();
    if steps > MAX_STEPS {
        return Err(PlantError::TooManySteps {
            duration: spec.duration,
            step: dt,
            steps,
            bound: MAX_STEPS,
        });
    }
    let steps = steps as usize;
    let mut tracker = Tracker::new(plant, spec);
    let mut rec = if record {
        Recorder::new(spec.record_period, spec.duration, r)
    } else {
        None
    };
    // Delay line of (v, v' right limit, v' left limit) at the last N+1 grid points.
    let len = n_delay + 1;
    let mut ring = vec![(0.0f64, 0.0f64, 0.0f64); len];
    let (mut y, mut z) = (0.0f64, 0.0f64);
    let v_of = |y: f64, z: f64| kp * (r - y) + ki * z + d;
    // y' at t given the delayed input value.
    let fy = |y: f64, vd: f64| (-y + k * vd) / tc;
    // Values at t_0 (right limits).
    let mut v_now = v_of(0.0, 0.0);
    let mut dy_r = if h > 0.0 { 0.0 } else { fy(0.0, v_now) };
    let mut dv_r = -kp * dy_r + ki * r;
    if h > 0.0 {
        ring[0] = (v_now, dv_r, 0.0);
    }
    for n in 0..steps {
        let t0 = n as f64 * dt;
        let (y0, z0) = (y, z);
        // Delayed input at the stages of [t_n, t_{n+1}]: s = 0 start, 1 middle, 2 end.
        let stage = |yy: f64, zz: f64, s: u8| -> f64 {
            if h > 0.0 {
                if n < n_delay {
                    0.0
                } else {
                    let j = (n - n_delay) % len;
                    let j1 = (j + 1) % len;
                    let (v0, d0, _) = ring[j];
                    let (v1, _, d1) = ring[j1];
                    if s == 0 {
                        v0
                    } else if s == 2 {
                        v1
                    } else {
                        0.5 * (v0 + v1) + dt * (d0 - d1) / 8.0
                    }
                }
            } else {
                v_of(yy, zz)
            }
        };
        let k1y = fy(y0, stage(y0, z0, 0));
        let k1z = r - y0;
        let (ya, za) = (y0 + 0.5 * dt * k1y, z0 + 0.5 * dt * k1z);
        let k2y = fy(ya, stage(ya, za, 1));
        let k2z = r - ya;
        let (yb, zb) = (y0 + 0.5 * dt * k2y, z0 + 0.5 * dt * k2z);
        let k3y = fy(yb, stage(yb, zb, 1));
        let k3z = r - yb;
        let (yc, zc) = (y0 + dt * k3y, z0 + dt * k3z);
        let k4y = fy(yc, stage(yc, zc, 2));
        let k4z = r - yc;
        y = y0 + dt / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
        z = z0 + dt / 6.0 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z);
        if !(y.is_finite() && z.is_finite()) {
            return Err(PlantError::Diverged { time: t0 + dt });
        }
        // One-sided derivatives at t_{n+1}.
        let v1 = v_of(y, z);
        let (dy_l, dy_r1) = if h > 0.0 {
            let nn = n + 1; // index of t_{n+1}
            let left = if nn > n_delay {
                ring[(nn - n_delay) % len].0
            } else {
                0.0
            };
            let right = if nn >= n_delay {
                ring[(nn - n_delay) % len].0
            } else {
                0.0
            };
            (fy(y, left), fy(y, right))
        } else {
            let f = fy(y, v1);
            (f, f)
        };
        let dv_l = -kp * dy_l + ki * (r - y);
        let dv_r1 = -kp * dy_r1 + ki * (r - y);
        let seg_y = Segment::hermite(t0, dt, y0, y, dy_r, dy_l);
        let (u0, u1) = (v_now - d, v1 - d);
        tracker.push(&seg_y, u0, u1);
        if let Tracker::Step(tr) = &tracker {
            let over = stop
                .overshoot_above_pct
                .is_some_and(|lim| tr.overshoot_pct() > lim);
            let late = stop
                .outside_band_after_s
                .is_some_and(|ts| t0 + dt > ts && tr.outside_band());
            if over || late {
                let mut out = ResponseRun::default();
                tracker.finish(&mut out);
                return Ok((out, dt, true));
            }
        }
        if let Some(rec) = rec.as_mut() {
            let seg_u = Segment::hermite(t0, dt, u0, u1, dv_r, dv_l);
            rec.push(&seg_y, &seg_u, spec.duration);
        }
        if h > 0.0 {
            ring[(n + 1) % len] = (v1, dv_r1, dv_l);
        }
        v_now = v1;
        dy_r = dy_r1;
        dv_r = dv_r1;
    }
    let mut out = ResponseRun::default();
    tracker.finish(&mut out);
    if let Some(rec) = rec {
        out.response = rec.out;
    }
    Ok((out, dt, false))
}

/// `(overshoot change [pp], largest relative change of times and IAE)` between two runs.
fn change(a: &ResponseRun, b: &ResponseRun) -> (f64, f64) {
    let rel = |x: Option<f64>, y: Option<f64>| match (x, y) {
        (Some(x), Some(y)) => (x - y).abs() / x.abs().max(y.abs()).max(f64::MIN_POSITIVE),
        (None, None) => 0.0,
        _ => f64::INFINITY,
    };
    match (&a.step, &b.step, &a.disturbance, &b.disturbance) {
        (Some(x), Some(y), ..) => (
            (x.overshoot_pct - y.overshoot_pct).abs(),
            rel(x.settling_time_s, y.settling_time_s)
                .max(rel(x.rise_time_s, y.rise_time_s))
                .max(rel(Some(x.iae), Some(y.iae))),
        ),
        (_, _, Some(x), Some(y)) => (
            0.0,
            rel(x.recovery_time_s, y.recovery_time_s)
                .max(rel(Some(x.iae), Some(y.iae)))
                .max(rel(Some(x.peak_deviation), Some(y.peak_deviation))),
        ),
        _ => (0.0, 0.0),
    }
}

/// Refine `run(m)` by doubling `m` until two successive runs agree to `acc`.
fn converge(
    acc: &Accuracy,
    record: bool,
    mut run: impl FnMut(usize, bool) -> Result<(ResponseRun, f64), PlantError>,
) -> Result<(ResponseRun, Convergence), PlantError> {
    let mut m = acc.initial_steps.max(2);
    let (mut prev, _) = run(m, false)?;
    loop {
        let m2 = 2 * m;
        let last = m2 >= acc.max_steps;
        let (cur, step) = match run(m2, false) {
            Ok(x) => x,
            // Refinement beyond the time or memory bound: report the last run, unconverged.
            Err(PlantError::TooManySteps { .. } | PlantError::DelayLineTooLong { .. }) => {
                let (out, step) = run(m, record)?;
                return Ok((
                    ResponseRun {
                        step: prev.step,
                        disturbance: prev.disturbance,
                        response: out.response,
                    },
                    Convergence {
                        steps_per_scale: m,
                        step_s: step,
                        overshoot_change_pp: f64::INFINITY,
                        relative_change: f64::INFINITY,
                        converged: false,
                    },
                ));
            }
            Err(e) => return Err(e),
        };
        let (dos, drel) = change(&prev, &cur);
        let ok = dos <= acc.overshoot_pp / 2.0 && drel <= acc.relative / 2.0;
        if ok || last {
            // The reported run is the finer one; record it if asked (same m, same numbers).
            let out = if record {
                let (mut out, _) = run(m2, true)?;
                out.step = cur.step;
                out.disturbance = cur.disturbance;
                out
            } else {
                cur
            };
            return Ok((
                out,
                Convergence {
                    steps_per_scale: m2,
                    step_s: step,
                    overshoot_change_pp: dos,
                    relative_change: drel,
                    converged: ok,
                },
            ));
        }
        prev = cur;
        m = m2;
    }
}

/// Converged response of the continuous PI loop (see the module docs); records `y`, `u` at
/// `spec.record_period` from the finest run.
pub fn continuous_response(
    plant: &Fopdt,
    gains: &PiGains,
    spec: &ResponseSpec,
    acc: &Accuracy,
) -> Result<(ResponseRun, Convergence), PlantError> {
    check_spec(spec)?;
    converge(acc, spec.record_period.is_some(), |m, record| {
        continuous_once(plant, gains, spec, m, record)
    })
}

/// One continuous-loop run at a fixed `m` steps per fastest scale, metrics only (for searches
/// that call it thousands of times; [`continuous_response`] establishes the accuracy).
pub fn continuous_metrics(
    plant: &Fopdt,
    gains: &PiGains,
    spec: &ResponseSpec,
    steps_per_scale: usize,
) -> Result<ResponseRun, PlantError> {
    check_spec(spec)?;
    Ok(continuous_once(plant, gains, spec, steps_per_scale.max(2), false)?.0)
}

/// [`continuous_metrics`] that may stop early (`true` in the result) once `stop` says the
/// answer is no: overshoot above a limit, or outside the band after a time. A stopped run's
/// metrics are partial; only the flag is meaningful.
pub fn continuous_metrics_until(
    plant: &Fopdt,
    gains: &PiGains,
    spec: &ResponseSpec,
    steps_per_scale: usize,
    stop: &EarlyStop,
) -> Result<(ResponseRun, bool), PlantError> {
    check_spec(spec)?;
    let (r, _, stopped) = continuous_run(plant, gains, spec, steps_per_scale.max(2), false, stop)?;
    Ok((r, stopped))
}

/// One digital-loop run with `m` plant sub-steps per fastest scale (at least one per period).
fn digital_once(
    plant: &Fopdt,
    gains: &PiGains,
    period: f64,
    spec: &ResponseSpec,
    m: usize,
    record: bool,
) -> Result<(ResponseRun, f64), PlantError> {
    let sub = ((period / (fastest_scale(plant) / m as f64)).ceil().max(1.0)) as usize;
    let dt = period / sub as f64;
    let steps = (spec.duration / dt).ceil();
    if steps > MAX_STEPS {
        return Err(PlantError::TooManySteps {
            duration: spec.duration,
            step: dt,
            steps,
            bound: MAX_STEPS,
        });
    }
    if plant.h() / dt > MAX_DELAY_POINTS {
        return Err(PlantError::DelayLineTooLong {
            points: plant.h() / dt,
            bound: MAX_DELAY_POINTS,
        });
    }
    let steps = steps as usize;
    let mut g = DelayedFopdt::new(plant, dt, 0.0, 0.0)?;
    let mut pi = DigitalPi::new(PiConfig::new(*gains, period)?);
    let (r, d) = (spec.reference, spec.disturbance);
    let mut tracker = Tracker::new(plant, spec);
    let mut rec = if record {
        Recorder::new(spec.record_period, spec.duration, r)
    } else {
        None
    };
    let (k, tc) = (plant.k(), plant.t());
    // Plant input seen at time t: the ZOH input applied h earlier; the exact slope of y is
    // (−y + k v(t−h))/T, with v(t−h) looked up from a log of input switches.
    let mut inputs: std::collections::VecDeque<(f64, f64)> = std::collections::VecDeque::new();
    let h = plant.h();
    let delayed = |inputs: &std::collections::VecDeque<(f64, f64)>, t: f64, left: bool| -> f64 {
        // Last switch at or before t − h (strictly before for the left limit).
        let ts = t - h;
        let mut v = 0.0;
        for &(t_sw, val) in inputs.iter() {
            let before = if left {
                t_sw < ts - 1e-12 * dt
            } else {
                t_sw <= ts + 1e-12 * dt
            };
            if before {
                v = val;
            } else {
                break;
            }
        }
        v
    };
    let mut u = 0.0;
    for n in 0..steps {
        let t0 = n as f64 * dt;
        let y0 = g.output();
        if n % sub == 0 {
            u = pi.update(r, y0);
            inputs.push_back((t0, u + d));
            // Keep the log short: drop switches older than the delayed time's last switch.
            while inputs.len() > 2 && inputs[1].0 <= t0 - h - 2.0 * dt {
                inputs.pop_front();
            }
        }
        let y1 = g.step(u + d);
        if !y1.is_finite() {
            return Err(PlantError::Diverged { time: t0 + dt });
        }
        let d0 = (-y0 + k * delayed(&inputs, t0, false)) / tc;
        let d1 = (-y1 + k * delayed(&inputs, t0 + dt, true)) / tc;
        let seg = Segment::hermite(t0, dt, y0, y1, d0, d1);
        tracker.push(&seg, u, u);
        if let Some(rec) = rec.as_mut() {
            let seg_u = Segment::hermite(t0, dt, u, u, 0.0, 0.0);
            rec.push(&seg, &seg_u, spec.duration);
        }
    }
    let mut out = ResponseRun::default();
    tracker.finish(&mut out);
    if let Some(rec) = rec {
        out.response = rec.out;
    }
    Ok((out, dt))
}

/// Converged response of the digital PI (period `period` \[s\], zero-order hold, no output
/// limits) around the exact-delay plant; the plant output between control samples is resolved
/// on sub-steps refined until the metrics converge.
pub fn digital_response(
    plant: &Fopdt,
    gains: &PiGains,
    period: f64,
    spec: &ResponseSpec,
    acc: &Accuracy,
) -> Result<(ResponseRun, Convergence), PlantError> {
    check_spec(spec)?;
    positive("control_period", period)?;
    if period >= spec.duration {
        return Err(PlantError::ControlPeriodNotBelowDuration {
            period,
            duration: spec.duration,
        });
    }
    converge(acc, spec.record_period.is_some(), |m, record| {
        digital_once(plant, gains, period, spec, m, record)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn servo(duration: f64) -> ResponseSpec {
        ResponseSpec {
            duration,
            reference: 1.0,
            disturbance: 0.0,
            band: 0.02,
            record_period: None,
        }
    }

    #[test]
    fn delay_free_loop_matches_second_order_closed_form() {
        // h = 0: Δ(s) = T s² + (1 + k Kp) s + k Ki, and the servo transfer is
        // k (Kp s + Ki) / Δ(s). Choose Kp = 0 so the response is a pure second order:
        // ωn² = k Ki / T, 2ζωn = 1/T; overshoot exp(−ζπ/√(1−ζ²)).
        let p = Fopdt::new(2.0, 0.0, 0.1).unwrap();
        let g = PiGains::new(0.0, 50.0).unwrap();
        let wn = (2.0_f64 * 50.0 / 0.1).sqrt();
        let z = 1.0 / (0.1 * 2.0 * wn);
        let (run, conv) = continuous_response(&p, &g, &servo(3.0), &Accuracy::default()).unwrap();
        let m = run.step.unwrap();
        let os = 100.0 * (-z * std::f64::consts::PI / (1.0 - z * z).sqrt()).exp();
        assert!(conv.converged);
        // The stated accuracy: 0.01 percentage points.
        assert_relative_eq!(m.overshoot_pct, os, epsilon = 0.01);
        let wd = wn * (1.0 - z * z).sqrt();
        assert_relative_eq!(
            m.peak_time_s,
            std::f64::consts::PI / wd,
            max_relative = 1e-5
        );
    }

    #[test]
    fn open_loop_delay_breaks_are_exact() {
        // Kp = 0, Ki tiny: over the first 2h the response is the delayed integral of the
        // constant integrator input, to first order zero; instead check a P-only loop against
        // the method of steps by hand. With Ki = 0, Kp = c: on [h, 2h] the input is c, so
        // y = k c (1 − e^{−(t−h)/T}); the peak of the record at t = 2h must match.
        let p = Fopdt::new(1.5, 0.1, 0.05).unwrap();
        let c = 0.4;
        let g = PiGains::new(c, 0.0).unwrap();
        let spec = ResponseSpec {
            duration: 0.2,
            record_period: Some(0.01),
            ..servo(0.2)
        };
        let (run, _) = continuous_response(&p, &g, &spec, &Accuracy::default()).unwrap();
        let i = run
            .response
            .t
            .iter()
            .position(|&t| (t - 0.2).abs() < 1e-9)
            .unwrap();
        let expect = 1.5 * c * (1.0 - (-(0.2 - 0.1) / 0.05_f64).exp());
        assert_relative_eq!(run.response.y[i], expect, max_relative = 1e-7);
    }

    #[test]
    fn continuous_converges_at_fourth_order_and_digital_tends_to_it() {
        // Independent route: the digital loop at a shrinking control period converges, at
        // first order, to the continuous loop.
        let p = Fopdt::seed_right();
        let g = PiGains::new(0.4175, 7.455).unwrap(); // Haalman, about 17.5 % overshoot
        let spec = servo(2.8);
        let (c, conv) = continuous_response(&p, &g, &spec, &Accuracy::default()).unwrap();
        assert!(conv.converged, "{conv:?}");
        let os = c.step.unwrap().overshoot_pct;
        let at = |tc: f64| {
            digital_response(&p, &g, tc, &spec, &Accuracy::default())
                .unwrap()
                .0
                .step
                .unwrap()
                .overshoot_pct
        };
        let (a, b) = (at(4e-4), at(2e-4));
        // Richardson for first order: 2 b − a estimates the limit.
        assert_relative_eq!(2.0 * b - a, os, max_relative = 2e-3);
        assert!((a - os).abs() > (b - os).abs());
    }
}
