//! Checking a [`CascadeConfig`] once, into a [`ValidCascade`] that [`super::simulate`]
//! accepts without checking again.
//!
//! Error names are [`CascadeConfig`] field paths (`step`, `gains[2]`, `robots[1].point`,
//! `thresholds.max_position_error`), so a front end maps them to its own keys.

use super::CascadeConfig;
use crate::error::{coordinate, finite, positive, RobotError};

/// Most rows a run records. Rows stream to a sink, so this bounds the size of the output
/// (about 300 bytes of CSV a row, so 3 GB at the bound), not memory.
pub const MAX_ROWS: u64 = 10_000_000;

/// Most integration steps of one run (about 10 minutes of compute at 2 µs a step).
pub const MAX_STEPS: f64 = 1e9;

/// Distance of the two points below which the bearing is undefined \[m\].
pub const SINGULAR_DISTANCE: f64 = 1e-3;

/// A configuration that passed every check, with its step counts.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidCascade {
    config: CascadeConfig,
    steps: usize,
    steps_per_control: usize,
    steps_per_sample: usize,
}

impl ValidCascade {
    /// The checked configuration.
    #[must_use]
    pub fn config(&self) -> &CascadeConfig {
        &self.config
    }

    /// Integration steps of the run.
    #[must_use]
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Integration steps per control period.
    #[must_use]
    pub fn steps_per_control(&self) -> usize {
        self.steps_per_control
    }

    /// Integration steps per recorded sample.
    #[must_use]
    pub fn steps_per_sample(&self) -> usize {
        self.steps_per_sample
    }

    /// Rows the run records: `steps / steps_per_sample + 1`.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.steps / self.steps_per_sample + 1
    }
}

/// Steps per period, when `period` is a whole multiple of `step`.
fn multiple(name: &str, period: f64, step: f64) -> Result<usize, RobotError> {
    positive(name, period)?;
    let n = (period / step).round();
    if n < 1.0 || (n * step - period).abs() > 1e-9 * period.max(step) {
        return Err(RobotError::StepNotMultiple {
            name: name.to_string(),
            period,
            step,
        });
    }
    Ok(n as usize)
}

/// Steps of a run and per control period and sample, each checked: positive, whole
/// multiples of the step, at most [`MAX_STEPS`] steps and [`MAX_ROWS`] rows.
pub(crate) fn multiple_steps(
    duration: f64,
    step: f64,
    control_period: f64,
    sample_period: f64,
) -> Result<(usize, usize, usize), RobotError> {
    positive("duration", duration)?;
    positive("step", step)?;
    let steps = (duration / step).round();
    if steps > MAX_STEPS {
        return Err(RobotError::TooManySteps {
            name: "step".into(),
            steps,
            max: MAX_STEPS,
        });
    }
    if (steps * step - duration).abs() > 1e-9 * duration || steps < 1.0 {
        return Err(RobotError::StepNotMultiple {
            name: "duration".into(),
            period: duration,
            step,
        });
    }
    let steps = steps as usize;
    let nc = multiple("control_period", control_period, step)?;
    if nc > steps {
        return Err(RobotError::OutOfRange {
            name: "control_period".into(),
            value: control_period,
            accepted: format!("<= duration = {} s", duration),
        });
    }
    let ns = multiple("sample_period", sample_period, step)?;
    if ns > steps {
        return Err(RobotError::OutOfRange {
            name: "sample_period".into(),
            value: sample_period,
            accepted: format!(
                "<= duration = {} s (a longer period records only the first row)",
                duration
            ),
        });
    }
    let rows = (steps / ns + 1) as u64;
    if rows > MAX_ROWS {
        // The smallest multiple of the step whose row count fits: steps / n + 1 <= MAX_ROWS.
        let n_min = steps.div_ceil((MAX_ROWS - 1) as usize);
        return Err(RobotError::TooManyRows {
            name: "sample_period".into(),
            rows,
            max: MAX_ROWS,
            min_period: n_min as f64 * step,
        });
    }
    Ok((steps, nc, ns))
}

/// The checks every run shares: its periods ([`multiple_steps`]), its gains against the
/// control period, and its trajectory. Returns the step counts.
pub(crate) fn run_checks(
    [duration, step, control_period, sample_period]: [f64; 4],
    gains: &[f64],
    trajectory: &crate::PlanarPath,
) -> Result<(usize, usize, usize), RobotError> {
    let counts = multiple_steps(duration, step, control_period, sample_period)?;
    // Sampled every Tc with the rates held, eq. (7) gives e[n+1] ≈ (1 − k Tc) e[n]: Theorem 1
    // (continuous time) holds for the sampled law only while k Tc < 2.
    for (i, k) in gains.iter().enumerate() {
        if k * control_period >= 2.0 {
            return Err(RobotError::GainTooHighForPeriod {
                name: format!("gains[{i}]"),
                gain: *k,
                control_period,
            });
        }
    }
    trajectory
        .validate()
        .map_err(|e| e.rename(|n| format!("trajectory.{n}")))?;
    Ok(counts)
}

/// The checks of one differential robot, its names prefixed by `n` (`robots[0]`).
pub(crate) fn check_robot(n: &str, r: &super::RobotSetup) -> Result<(), RobotError> {
    coordinate(&format!("{n}.point[0]"), r.point[0])?;
    coordinate(&format!("{n}.point[1]"), r.point[1])?;
    finite(&format!("{n}.heading"), r.heading)?;
    positive(&format!("{n}.voltage_limit"), r.voltage_limit)?;
    positive(&format!("{n}.radius"), r.radius)?;
    if finite(&format!("{n}.speed_noise"), r.speed_noise)? < 0.0 {
        return Err(RobotError::OutOfRange {
            name: format!("{n}.speed_noise"),
            value: r.speed_noise,
            accepted: ">= 0 rad/s".into(),
        });
    }
    for (w, s) in [("right", &r.right), ("left", &r.left)] {
        if s.actual.is_unstable() || s.design.is_unstable() {
            return Err(RobotError::Invalid {
                name: format!("{n}.{w}"),
                reason: "wheel plants must be stable (T > 0)".into(),
            });
        }
    }
    Ok(())
}

impl CascadeConfig {
    /// Check every field once; the result is what [`super::simulate`] runs.
    pub fn validate(self) -> Result<ValidCascade, RobotError> {
        let (steps, nc, ns) = run_checks(
            [
                self.duration,
                self.step,
                self.control_period,
                self.sample_period,
            ],
            &self.gains.diagonal(),
            &self.trajectory,
        )?;
        self.distance.validate("distance")?;
        // A desired distance that reaches 0 asks for a singular formation: refuse it up front
        // (checked on a 1000-point grid of the run for time functions).
        let (t_min, d_min) = (0..=1000)
            .map(|i| {
                let t = self.duration * f64::from(i) / 1000.0;
                (t, self.distance.eval(t).0)
            })
            .fold((0.0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        if d_min <= 0.0 {
            return Err(RobotError::DistanceNotPositive {
                name: "distance".into(),
                value: d_min,
                time: t_min,
            });
        }
        self.bearing.validate("bearing")?;
        finite("settling_time", self.settling_time)?;
        if !(0.0..=self.duration).contains(&self.settling_time) {
            return Err(RobotError::OutOfRange {
                name: "settling_time".into(),
                value: self.settling_time,
                accepted: format!("[0, duration = {}] s", self.duration),
            });
        }
        for (i, r) in self.robots.iter().enumerate() {
            check_robot(&format!("robots[{i}]"), r)?;
        }
        let [a, b] = &self.robots;
        let d = (a.point[0] - b.point[0]).hypot(a.point[1] - b.point[1]);
        if d < SINGULAR_DISTANCE {
            return Err(RobotError::SameStart {
                name: "robots".into(),
                first: a.name.clone(),
                second: b.name.clone(),
                distance: d,
                limit: SINGULAR_DISTANCE,
            });
        }
        let th = &self.thresholds;
        if let Some(f) = th.max_saturation_fraction {
            if !(0.0..=1.0).contains(&f) {
                return Err(RobotError::OutOfRange {
                    name: "thresholds.max_saturation_fraction".into(),
                    value: f,
                    accepted: "[0, 1]".into(),
                });
            }
        }
        for (name, v) in [
            ("thresholds.max_position_error", th.max_position_error),
            ("thresholds.max_distance_error", th.max_distance_error),
            ("thresholds.max_bearing_error", th.max_bearing_error),
        ] {
            if let Some(v) = v {
                positive(name, v)?;
            }
        }
        Ok(ValidCascade {
            config: self,
            steps,
            steps_per_control: nc,
            steps_per_sample: ns,
        })
    }
}
