//! What a run measured and the verdict policy: error statistics of the formation variables,
//! distances, saturation, and the pass/fail checks against [`super::Thresholds`].

use serde::Serialize;

use super::{CascadeConfig, SINGULAR_DISTANCE};

/// RMS and max |error| of one formation variable.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ErrorStats {
    /// RMS over the whole run.
    pub rms: f64,
    /// Max |error| over the whole run.
    pub max_abs: f64,
    /// RMS from the settling time on.
    pub rms_after_settling: f64,
    /// Max |error| from the settling time on.
    pub max_abs_after_settling: f64,
}

/// The four formation variables' error statistics.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FormationErrors {
    /// x_C \[m\].
    pub xc: ErrorStats,
    /// y_C \[m\].
    pub yc: ErrorStats,
    /// D \[m\].
    pub distance: ErrorStats,
    /// Φ_C \[rad\].
    pub bearing: ErrorStats,
}

/// One verdict check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// What is checked.
    pub name: String,
    /// Measured value.
    pub value: f64,
    /// Limit (the check passes when `value <= limit`, or `value > limit` for distances).
    pub limit: f64,
    /// Outcome.
    pub pass: bool,
}

/// What a run measured, evaluated at every control update.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Minimum distance between the two robot bodies' centres (axle midpoints) \[m\].
    pub min_distance_m: f64,
    /// When it occurred \[s\].
    pub min_distance_time_s: f64,
    /// Minimum distance between the controlled points P, i.e. min D \[m\].
    pub min_point_distance_m: f64,
    /// Sum of the two body radii: closer than this is a collision \[m\].
    pub collision_distance_m: f64,
    /// The bodies overlapped at some time.
    pub collision: bool,
    /// First time D fell below [`SINGULAR_DISTANCE`], if it did \[s\].
    pub singular_time_s: Option<f64>,
    /// Error statistics.
    pub errors: FormationErrors,
    /// Fraction of control updates where some wheel's voltage was limited.
    pub saturation_fraction: f64,
    /// Fraction of control updates where some robot's wheel-speed references were scaled
    /// down to the reachable speed.
    pub reference_scaled_fraction: f64,
    /// Settling time used for the `_after_settling` statistics \[s\].
    pub settling_time_s: f64,
    /// The checks behind the verdict.
    pub checks: Vec<Check>,
    /// `true` when every check passed.
    pub passed: bool,
    /// `"pass"` or `"fail"`.
    pub verdict: &'static str,
    /// Control updates evaluated.
    pub control_updates: usize,
    /// Integration steps.
    pub steps: usize,
}

/// Builds a [`Summary`] from control updates measured outside [`crate::simulate`] (a live
/// run on real or remote robots), with the same statistics and verdict as a simulation.
#[derive(Debug, Clone, Default)]
pub struct SummaryBuilder(Measurements);

impl SummaryBuilder {
    /// Nothing measured yet.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// One control update at time `t` \[s\]: the tracking error `p_d − p`, the distance
    /// between the two axle midpoints \[m\], D \[m\], whether a wheel voltage was limited and
    /// whether wheel-speed references were scaled. `settled` selects the `_after_settling`
    /// statistics too.
    #[allow(clippy::too_many_arguments)]
    pub fn control_update(
        &mut self,
        t: f64,
        settled: bool,
        error: &[f64; 4],
        body_distance: f64,
        point_distance: f64,
        saturated: bool,
        scaled: bool,
    ) {
        let m = &mut self.0;
        for (a, &e) in m.acc.iter_mut().zip(error) {
            a.add(e, settled);
        }
        let b2 = body_distance * body_distance;
        if b2 < m.min_body2 {
            m.min_body2 = b2;
            m.min_body_t = t;
        }
        m.min_point = m.min_point.min(point_distance);
        if point_distance < SINGULAR_DISTANCE && m.singular.is_none() {
            m.singular = Some(t);
        }
        m.n_ctl += 1;
        m.n_sat += usize::from(saturated);
        m.n_scaled += usize::from(scaled);
    }

    /// Control updates so far.
    #[must_use]
    pub fn updates(&self) -> usize {
        self.0.n_ctl
    }

    /// The summary and verdict under `cfg`'s thresholds; `steps` is reported as is.
    #[must_use]
    pub fn finish(&self, cfg: &CascadeConfig, steps: usize) -> Summary {
        self.0.summary(cfg, steps)
    }
}

#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct Acc {
    sum2: f64,
    max: f64,
    sum2_s: f64,
    max_s: f64,
    n: usize,
    n_s: usize,
}

impl Acc {
    #[inline]
    pub(crate) fn add(&mut self, e: f64, settled: bool) {
        let e2 = e * e;
        self.sum2 += e2;
        self.max = self.max.max(e.abs());
        self.n += 1;
        if settled {
            self.sum2_s += e2;
            self.max_s = self.max_s.max(e.abs());
            self.n_s += 1;
        }
    }
    pub(crate) fn stats(&self) -> ErrorStats {
        let rms = |s: f64, n: usize| if n > 0 { (s / n as f64).sqrt() } else { 0.0 };
        ErrorStats {
            rms: rms(self.sum2, self.n),
            max_abs: self.max,
            rms_after_settling: rms(self.sum2_s, self.n_s),
            max_abs_after_settling: self.max_s,
        }
    }
}

/// Running measurements of a simulation, turned into a [`Summary`] at the end.
#[derive(Debug, Clone)]
pub(crate) struct Measurements {
    pub(crate) acc: [Acc; 4],
    pub(crate) min_body2: f64,
    pub(crate) min_body_t: f64,
    pub(crate) min_point: f64,
    pub(crate) singular: Option<f64>,
    pub(crate) n_sat: usize,
    pub(crate) n_scaled: usize,
    pub(crate) n_ctl: usize,
}

impl Default for Measurements {
    fn default() -> Self {
        Self {
            acc: [Acc::default(); 4],
            min_body2: f64::INFINITY,
            min_body_t: 0.0,
            min_point: f64::INFINITY,
            singular: None,
            n_sat: 0,
            n_scaled: 0,
            n_ctl: 0,
        }
    }
}

impl Measurements {
    /// The summary and its verdict: no collision, D never singular, and each threshold the
    /// configuration sets, applied after the settling time.
    pub(crate) fn summary(&self, cfg: &CascadeConfig, steps: usize) -> Summary {
        let acc = &self.acc;
        let errors = FormationErrors {
            xc: acc[0].stats(),
            yc: acc[1].stats(),
            distance: acc[2].stats(),
            bearing: acc[3].stats(),
        };
        let collision_distance = cfg.robots[0].radius + cfg.robots[1].radius;
        let min_body = self.min_body2.sqrt();
        let saturation_fraction = self.n_sat as f64 / self.n_ctl.max(1) as f64;
        let collision = min_body < collision_distance;
        let mut checks = vec![Check {
            name: "no collision (min body distance > sum of radii) [m]".into(),
            value: min_body,
            limit: collision_distance,
            pass: !collision,
        }];
        if self.singular.is_some() {
            checks.push(Check {
                name: "min D above the singular distance [m]".into(),
                value: self.min_point,
                limit: SINGULAR_DISTANCE,
                pass: false,
            });
        }
        let th = &cfg.thresholds;
        let mut lim = |name: &str, value: f64, limit: Option<f64>| {
            if let Some(limit) = limit {
                checks.push(Check {
                    name: name.to_string(),
                    value,
                    limit,
                    pass: value <= limit,
                });
            }
        };
        lim(
            "max |e_xc|, |e_yc| after settling [m]",
            errors
                .xc
                .max_abs_after_settling
                .max(errors.yc.max_abs_after_settling),
            th.max_position_error,
        );
        lim(
            "max |e_D| after settling [m]",
            errors.distance.max_abs_after_settling,
            th.max_distance_error,
        );
        lim(
            "max |e_Phi| after settling [rad]",
            errors.bearing.max_abs_after_settling,
            th.max_bearing_error,
        );
        lim(
            "saturation fraction",
            saturation_fraction,
            th.max_saturation_fraction,
        );
        let passed = checks.iter().all(|c| c.pass);
        Summary {
            min_distance_m: min_body,
            min_distance_time_s: self.min_body_t,
            min_point_distance_m: self.min_point,
            collision_distance_m: collision_distance,
            collision,
            singular_time_s: self.singular,
            errors,
            saturation_fraction,
            reference_scaled_fraction: self.n_scaled as f64 / self.n_ctl.max(1) as f64,
            settling_time_s: cfg.settling_time,
            checks,
            passed,
            verdict: if passed { "pass" } else { "fail" },
            control_updates: self.n_ctl,
            steps,
        }
    }
}
