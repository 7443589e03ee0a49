//! What a stability-region request asks for: the decay levels and the boundary resolution.

use serde::Deserialize;
use tandem_plant::Fopdt;
use tandem_tuning::pipeline::{default_region_levels, REGION_POINTS};

use crate::{num, Field, RequestError};

const SIGMA: Field = Field::new("--sigma", "sigma");
const POINTS: Field = Field::new("--points", "points");

/// Most decay levels in one request.
pub const MAX_LEVELS: usize = 32;

/// Most boundary points in one answer (levels × points): about 40 MB of JSON.
pub const MAX_REGION_VERTICES: usize = 1_000_000;

fn points() -> usize {
    240
}

/// Decay levels σ and the points per boundary arc of the σ-stability regions in the
/// (Kp, Ki) plane (the paper's Fig. 2).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct RegionRequest {
    /// Comma-separated decay levels σ >= 0 [1/s], 1 to 32 of them; default 0, 25, 50, 75
    /// and 95 % of σ*.
    #[cfg_attr(
        feature = "clap",
        arg(long, value_delimiter = ',', allow_hyphen_values = true)
    )]
    #[serde(default)]
    pub sigma: Option<Vec<f64>>,
    /// Points on each boundary arc, 8 to 100000 (levels x points at most 1e6).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = points()))]
    #[serde(default = "points")]
    pub points: usize,
}

impl Default for RegionRequest {
    fn default() -> Self {
        Self {
            sigma: None,
            points: points(),
        }
    }
}

impl RegionRequest {
    /// The validated decay levels \[1/s\] for `plant` (the default ones without `sigma`),
    /// checked with the points against the answer's bound.
    pub fn levels(&self, plant: &Fopdt) -> Result<Vec<f64>, RequestError> {
        if !REGION_POINTS.contains(&self.points) {
            return Err(POINTS.error(format!(
                "must be in {}..={} (memory bound), got {}",
                REGION_POINTS.start(),
                REGION_POINTS.end(),
                self.points
            )));
        }
        let levels = match &self.sigma {
            Some(l) => {
                if l.is_empty() || l.len() > MAX_LEVELS {
                    return Err(SIGMA.error(format!(
                        "give 1 to {MAX_LEVELS} decay levels, got {}",
                        l.len()
                    )));
                }
                if let Some(v) = l.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                    return Err(SIGMA.error(format!(
                        "decay levels must be finite and >= 0 (1/s), got {}",
                        num(*v)
                    )));
                }
                l.clone()
            }
            None => default_region_levels(plant),
        };
        if levels.len().saturating_mul(self.points) > MAX_REGION_VERTICES {
            return Err(POINTS.error(format!(
                "points x levels = {} x {} is above the bound of {MAX_REGION_VERTICES} boundary \
                 points per answer: ask for fewer points or levels",
                self.points,
                levels.len()
            )));
        }
        Ok(levels)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_are_checked_and_defaulted() {
        let p = Fopdt::builtin("seed-right").unwrap();
        let d = RegionRequest::default().levels(&p).unwrap();
        assert_eq!(d, default_region_levels(&p));
        for (json, needle) in [
            (r#"{"sigma": []}"#, "--sigma / sigma"),
            (r#"{"sigma": [-1]}"#, "--sigma / sigma"),
            (r#"{"points": 3}"#, "--points / points"),
            (
                r#"{"points": 100000, "sigma": [0,1,2,3,4,5,6,7,8,9,10]}"#,
                "boundary points",
            ),
        ] {
            let r: RegionRequest = serde_json::from_str(json).unwrap();
            let e = r.levels(&p).unwrap_err().to_string();
            assert!(e.contains(needle), "{json}: {e}");
        }
    }
}
