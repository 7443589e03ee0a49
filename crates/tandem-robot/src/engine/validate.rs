//! Checking a [`FormationConfig`] once, into a [`ValidFormation`] that the engine, the
//! controller and the evaluator accept without checking again. One validation serves every
//! law and every robot kind.
//!
//! Error names are [`FormationConfig`] field paths (`step`, `gains[2]`,
//! `robots[1].point[0]`, `thresholds.stall_time`), so a front end maps them to its own keys.

use super::FormationConfig;
use crate::error::{coordinate, finite, positive, RobotError};
use crate::kinds::{DifferentialSetup, RobotSetup, SteeredSetup};
use crate::law::Law;

/// Most rows a run records. Rows stream to a sink, so this bounds the size of the output
/// (about 300 bytes of CSV a row for a pair, so 3 GB at the bound), not memory.
pub const MAX_ROWS: u64 = 10_000_000;

/// Most integration steps of one run (about 10 minutes of compute at 2 µs a step).
pub const MAX_STEPS: f64 = 1e9;

/// Most robots in one formation (the 200-robot bench fleet takes about 4.5 s for 30 s of
/// motion with the safety filter; see the README's fleet cost table).
pub const MAX_ROBOTS: usize = 256;

/// Most robot-steps (robots × integration steps) of one run: twice [`MAX_STEPS`], so a pair
/// keeps the whole step bound and larger fleets get proportionally fewer steps.
pub const MAX_ROBOT_STEPS: f64 = 2.0 * MAX_STEPS;

/// Distance of two points P below which a bearing between them is undefined \[m\].
pub const SINGULAR_DISTANCE: f64 = 1e-3;

/// A configuration that passed every check, with its step counts.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidFormation {
    config: FormationConfig,
    steps: usize,
    steps_per_control: usize,
    steps_per_sample: usize,
}

impl ValidFormation {
    /// The checked configuration.
    #[must_use]
    pub fn config(&self) -> &FormationConfig {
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

    /// The same configuration with other simulated plants (`f` edits a copy); the
    /// plants are the only thing it may change, and they are checked again.
    pub fn with_actual_plants(
        &self,
        f: impl FnOnce(&mut FormationConfig),
    ) -> Result<ValidFormation, RobotError> {
        let mut cfg = self.config.clone();
        f(&mut cfg);
        for (i, r) in cfg.robots.iter().enumerate() {
            check_plants(&format!("robots[{i}]"), r)?;
        }
        Ok(ValidFormation {
            config: cfg,
            ..self.clone()
        })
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
fn multiple_steps(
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

fn check_plants(p: &str, r: &RobotSetup) -> Result<(), RobotError> {
    let names = match r {
        RobotSetup::Differential(_) => ["right", "left"],
        _ => ["drive", "steering"],
    };
    for (w, s) in names.iter().zip(r.actuators()) {
        if s.actual.is_unstable() || s.design.is_unstable() {
            return Err(RobotError::Invalid {
                name: format!("{p}.{w}"),
                reason: "plants must be stable (T > 0)".into(),
            });
        }
    }
    Ok(())
}

fn check_differential(p: &str, r: &DifferentialSetup) -> Result<(), RobotError> {
    coordinate(&format!("{p}.point[0]"), r.point[0])?;
    coordinate(&format!("{p}.point[1]"), r.point[1])?;
    finite(&format!("{p}.heading"), r.heading)?;
    positive(&format!("{p}.voltage_limit"), r.voltage_limit)?;
    positive(&format!("{p}.radius"), r.radius)?;
    Ok(())
}

fn check_steered(p: &str, r: &SteeredSetup) -> Result<(), RobotError> {
    coordinate(&format!("{p}.point[0]"), r.point[0])?;
    coordinate(&format!("{p}.point[1]"), r.point[1])?;
    finite(&format!("{p}.heading"), r.heading)?;
    positive(&format!("{p}.wheelbase"), r.wheelbase)?;
    positive(&format!("{p}.point_offset"), r.point_offset)?;
    positive(&format!("{p}.wheel_radius"), r.wheel_radius)?;
    positive(&format!("{p}.voltage_limit"), r.voltage_limit)?;
    positive(&format!("{p}.radius"), r.radius)?;
    positive(&format!("{p}.max_steering_rate"), r.max_steering_rate)?;
    let d = finite(&format!("{p}.max_steering_angle"), r.max_steering_angle)?;
    if !(d > 0.0 && d < std::f64::consts::FRAC_PI_2) {
        return Err(RobotError::OutOfRange {
            name: format!("{p}.max_steering_angle"),
            value: d,
            accepted: "(0, pi/2) rad".into(),
        });
    }
    Ok(())
}

/// The caps on fleet size and work: at most [`MAX_ROBOTS`] robots and [`MAX_ROBOT_STEPS`]
/// robot-steps.
pub fn check_work(robots: usize, steps: usize) -> Result<(), RobotError> {
    if robots > MAX_ROBOTS {
        return Err(RobotError::TooManyRobots {
            name: "robots".into(),
            count: robots,
            max: MAX_ROBOTS,
        });
    }
    let work = robots as f64 * steps as f64;
    if work > MAX_ROBOT_STEPS {
        return Err(RobotError::TooMuchWork {
            name: "step".into(),
            robots,
            steps: steps as f64,
            max: MAX_ROBOT_STEPS,
        });
    }
    Ok(())
}

impl FormationConfig {
    /// Check every field once; the result is what the engine runs.
    pub fn validate(self) -> Result<ValidFormation, RobotError> {
        let (steps, nc, ns) = multiple_steps(
            self.duration,
            self.step,
            self.control_period,
            self.sample_period,
        )?;
        // Sampled every Tc with the rates held, the law gives e[n+1] ≈ (1 − k Tc) e[n]:
        // Theorem 1 (continuous time) holds for the sampled law only while k Tc < 2.
        for (i, k) in self.law.gains().iter().enumerate() {
            if k * self.control_period >= 2.0 {
                return Err(RobotError::GainTooHighForPeriod {
                    name: format!("gains[{i}]"),
                    gain: *k,
                    control_period: self.control_period,
                });
            }
        }
        self.trajectory
            .validate()
            .map_err(|e| e.rename(|n| format!("trajectory.{n}")))?;
        let n = self.robots.len();
        check_work(n, steps)?;
        match &self.law {
            Law::Pair {
                distance, bearing, ..
            } => {
                if n != 2 {
                    return Err(RobotError::Invalid {
                        name: "robots".into(),
                        reason: format!("the pair law is for exactly two robots, got {n}"),
                    });
                }
                distance.validate("distance")?;
                // A desired distance that reaches 0 asks for a singular formation: refuse
                // it up front (checked on a 1000-point grid of the run for time functions).
                let (t_min, d_min) = (0..=1000)
                    .map(|i| {
                        let t = self.duration * f64::from(i) / 1000.0;
                        (t, distance.eval(t).0)
                    })
                    .fold((0.0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
                if d_min <= 0.0 {
                    return Err(RobotError::DistanceNotPositive {
                        name: "distance".into(),
                        value: d_min,
                        time: t_min,
                    });
                }
                bearing.validate("bearing")?;
            }
            Law::Coordinates { target, .. } | Law::Slots { target, .. } => {
                if target.len() != n {
                    return Err(RobotError::Invalid {
                        name: "robots".into(),
                        reason: format!("{} offsets for {n} robots", target.len()),
                    });
                }
            }
        }
        finite("settling_time", self.settling_time)?;
        if !(0.0..=self.duration).contains(&self.settling_time) {
            return Err(RobotError::OutOfRange {
                name: "settling_time".into(),
                value: self.settling_time,
                accepted: format!("[0, duration = {}] s", self.duration),
            });
        }
        for (i, r) in self.robots.iter().enumerate() {
            let p = format!("robots[{i}]");
            match r {
                RobotSetup::Differential(d) => check_differential(&p, d)?,
                RobotSetup::Ackermann(s) | RobotSetup::Tricycle(s) => check_steered(&p, s)?,
            }
            if finite(&format!("{p}.speed_noise"), r.speed_noise())? < 0.0 {
                return Err(RobotError::OutOfRange {
                    name: format!("{p}.speed_noise"),
                    value: r.speed_noise(),
                    accepted: ">= 0 rad/s".into(),
                });
            }
            check_plants(&p, r)?;
        }
        let margin = self.safety.map_or(0.0, |s| s.margin());
        let kin: Vec<_> = self
            .robots
            .iter()
            .map(|r| r.kinematics(self.control_period))
            .collect();
        let starts: Vec<_> = self
            .robots
            .iter()
            .zip(&kin)
            .map(|(r, k)| {
                let (p, phi) = r.start();
                let pose = crate::kinematics::CachedPose::new(k.pose_from_point(p, phi));
                (p, k.body(&pose))
            })
            .collect();
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (&self.robots[i], &self.robots[j]);
                let (pa, pb) = (starts[i].0, starts[j].0);
                let d = (pa[0] - pb[0]).hypot(pa[1] - pb[1]);
                if d < SINGULAR_DISTANCE {
                    return Err(RobotError::SameStart {
                        name: "robots".into(),
                        first: a.name().to_string(),
                        second: b.name().to_string(),
                        distance: d,
                        limit: SINGULAR_DISTANCE,
                    });
                }
                // Bodies already overlapping cannot be kept apart: an infeasible start.
                let (ba, bb) = (starts[i].1, starts[j].1);
                let d = (ba[0] - bb[0]).hypot(ba[1] - bb[1]);
                let need = a.radius() + b.radius() + margin;
                if d < need {
                    return Err(RobotError::Invalid {
                        name: "robots".into(),
                        reason: format!(
                            "{} and {} start with their bodies {d:.4} m apart, below the \
                             {need:.4} m they need (sum of radii{}): an infeasible start",
                            a.name(),
                            b.name(),
                            if margin > 0.0 {
                                " plus the safety margin"
                            } else {
                                ""
                            }
                        ),
                    });
                }
            }
        }
        // Slots closer than the two bodies they hold (plus the margin) cannot be reached.
        if let Some(target) = self.law.target() {
            let o = target.offsets();
            for i in 0..n {
                for j in i + 1..n {
                    let d = (o[i][0] - o[j][0]).hypot(o[i][1] - o[j][1]);
                    let need = self.robots[i].radius() + self.robots[j].radius() + margin;
                    if d < need {
                        return Err(RobotError::Invalid {
                            name: format!("robots[{j}].offset"),
                            reason: format!(
                                "is {d:.4} m from {}'s offset, closer than the {need:.4} m \
                                 their bodies need (sum of radii{}): the shape cannot be \
                                 reached",
                                self.robots[i].name(),
                                if margin > 0.0 {
                                    " plus the safety margin"
                                } else {
                                    ""
                                }
                            ),
                        });
                    }
                }
            }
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
            ("thresholds.max_tracking_error", Some(th.max_tracking_error)),
            ("thresholds.stall_time", Some(th.stall_time)),
        ] {
            if let Some(v) = v {
                positive(name, v)?;
            }
        }
        let f = finite("thresholds.max_limits_fraction", th.max_limits_fraction)?;
        if !(f > 0.0 && f <= 1.0) {
            return Err(RobotError::OutOfRange {
                name: "thresholds.max_limits_fraction".into(),
                value: f,
                accepted: "(0, 1]".into(),
            });
        }
        if th.max_position_error.is_some() && !matches!(self.law, Law::Pair { .. }) {
            return Err(RobotError::Invalid {
                name: "thresholds.max_position_error".into(),
                reason: "is the pair law's centroid limit; the N-robot laws check every \
                         robot against max_tracking_error"
                    .into(),
            });
        }
        Ok(ValidFormation {
            config: self,
            steps,
            steps_per_control: nc,
            steps_per_sample: ns,
        })
    }
}
