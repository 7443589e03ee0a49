//! The horizon, recording and controller of an analysis.

use serde::Deserialize;
use tandem_plant::continuous::{fastest_scale, MAX_RECORDED};
use tandem_plant::Fopdt;
use tandem_tuning::AnalysisOptions;

use crate::{num, Field, RequestError};

const DURATION: Field = Field::new("--duration", "duration");
const DT: Field = Field::new("--dt", "dt");
const SETTLING_BAND: Field = Field::new("--settling-band", "settling_band");
const CONTROL_PERIOD: Field = Field::new("--control-period", "control_period");

/// Longest horizon, in units of `h + |T|` (compute bound: about 3e5 steps per unit at the
/// finest refinement).
pub const MAX_DURATION_SCALES: f64 = 1e4;

fn band() -> f64 {
    0.02
}

/// How the closed loops are simulated and measured.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct AnalysisRequest {
    /// Simulated time (s), > 0 and at most 10000 (h + |T|) (default 20 (h + |T|)).
    #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
    #[serde(default)]
    pub duration: Option<f64>,
    /// Period of the recorded responses (CSV, SVG) (s), > 0 and below --duration, at most
    /// 1e6 samples per response (default (h + |T|)/2000). Metrics do not depend on it: they
    /// are converged on the continuous solution.
    #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
    #[serde(default)]
    pub dt: Option<f64>,
    /// Settling band as a fraction of the step, in (0, 1) (default 0.02).
    #[cfg_attr(
        feature = "clap",
        arg(long, default_value_t = 0.02, allow_negative_numbers = true)
    )]
    #[serde(default = "band")]
    pub settling_band: f64,
    /// Analyse the digital PI a robot runs, at this control period (s) (zero-order hold),
    /// instead of the continuous PI; > 0, below --duration and at least min(h, |T|)/1e4.
    #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
    #[serde(default)]
    pub control_period: Option<f64>,
}

impl Default for AnalysisRequest {
    fn default() -> Self {
        Self {
            duration: None,
            dt: None,
            settling_band: band(),
            control_period: None,
        }
    }
}

impl AnalysisRequest {
    /// Every key a JSON analysis request may hold.
    pub const KEYS: [&'static str; 4] = ["duration", "dt", "settling_band", "control_period"];

    /// Check the ranges that do not depend on the plant.
    pub fn check(&self) -> Result<(), RequestError> {
        for (field, v) in [
            (DURATION, self.duration),
            (DT, self.dt),
            (CONTROL_PERIOD, self.control_period),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(field.error(format!(
                        "must be a finite number of seconds > 0, got {}",
                        num(v)
                    )));
                }
            }
        }
        if !(self.settling_band > 0.0 && self.settling_band < 1.0) {
            return Err(SETTLING_BAND.error(format!(
                "must be in (0, 1), got {}",
                num(self.settling_band)
            )));
        }
        Ok(())
    }

    /// Validated analysis options for `plant`, the horizon filled in; `record` keeps the
    /// sampled responses (bounded by [`MAX_RECORDED`] samples each).
    pub fn options_for(
        &self,
        plant: &Fopdt,
        record: bool,
    ) -> Result<AnalysisOptions, RequestError> {
        self.check()?;
        let mut o = AnalysisOptions {
            duration: self.duration,
            dt: self.dt,
            settling_band: self.settling_band,
            control_period: self.control_period,
            record,
            ..Default::default()
        };
        let (duration, dt) = o.effective(plant);
        let scale = plant.h() + plant.t().abs();
        let horizon = if self.duration.is_some() {
            "--duration / duration".to_string()
        } else {
            format!("the default duration 20 (h + |T|) = {} s", num(duration))
        };
        if duration > MAX_DURATION_SCALES * scale {
            return Err(DURATION.error(format!(
                "must be at most {MAX_DURATION_SCALES:.0e} (h + |T|) = {} s for this plant \
                 (compute bound), got {}",
                num(MAX_DURATION_SCALES * scale),
                num(duration)
            )));
        }
        if self.dt.is_some() && dt >= duration {
            return Err(DT.error(format!("{} s must be shorter than {horizon}", num(dt))));
        }
        if record {
            let n = duration / dt + 1.0;
            if n > MAX_RECORDED as f64 {
                return Err(DT.error(format!(
                    "duration / dt gives {n:.3e} recorded samples per response, above the \
                     bound of {MAX_RECORDED} (memory <= 256 MiB): raise --dt / dt"
                )));
            }
        }
        if let Some(tc) = self.control_period {
            if tc >= duration {
                return Err(
                    CONTROL_PERIOD.error(format!("{} s must be shorter than {horizon}", num(tc)))
                );
            }
            let fast = fastest_scale(plant);
            if tc < fast / 1e4 {
                return Err(CONTROL_PERIOD.error(format!(
                    "must be at least min(h, |T|)/1e4 = {} s for this plant, got {}",
                    num(fast / 1e4),
                    num(tc)
                )));
            }
        }
        o.duration = Some(duration);
        Ok(o)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_documented_ones() {
        let p = Fopdt::builtin("seed-right").unwrap();
        let o = AnalysisRequest::default().options_for(&p, false).unwrap();
        // 20 (h + |T|), computed independently.
        let want = 20.0 * (p.h() + p.t().abs());
        assert!((o.duration.unwrap() - want).abs() <= 1e-12 * want);
        assert!((o.settling_band - 0.02).abs() < f64::EPSILON);
    }

    #[test]
    fn out_of_range_fields_are_named_and_short() {
        let p = Fopdt::builtin("seed-right").unwrap();
        let cases = [
            (r#"{"duration": 1e300}"#, "--duration / duration", "1e300"),
            (r#"{"dt": -1}"#, "--dt / dt", "-1"),
            (
                r#"{"settling_band": 1}"#,
                "--settling-band / settling_band",
                "1",
            ),
            (
                r#"{"control_period": 1e-12}"#,
                "--control-period / control_period",
                "1e-12",
            ),
            (
                r#"{"dt": 0.0001, "duration": 1000}"#,
                "--dt / dt",
                "recorded samples",
            ),
        ];
        for (json, field, needle) in cases {
            let r: AnalysisRequest = serde_json::from_str(json).unwrap();
            let e = r.options_for(&p, true).unwrap_err().to_string();
            assert!(e.starts_with(field) && e.contains(needle), "{json}: {e}");
            assert!(e.len() < 200, "{e}");
        }
    }
}
