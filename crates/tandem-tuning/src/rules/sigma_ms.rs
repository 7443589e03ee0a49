//! PI-sigma under a robustness limit: the largest decay rate σ for which some PI gives
//! `Ms ≤ Ms_max`, and the decay lost by rounding gains.
//!
//! `σ ↦ R_σ` (the σ-stable D-partition region) shrinks as σ grows, to the PI-sigma point at σ*.
//! The feasible decay levels `{σ : min_{R_σ} Ms ≤ Ms_max}` therefore form an interval `[0, σ_M]`,
//! found by bisection on σ (to 0.1 % of σ*); `min_{R_σ} Ms` is taken over a 14 × 14 grid of the region's
//! bounding box (points inside only) refined by a compass search, with Ms from
//! [`max_sensitivity`](crate::margins::max_sensitivity). The gains reported are the
//! minimum-Ms point of `R_{σ_M}`; their decay rate is measured by the root finder.

use serde::{Deserialize, Serialize};
use tandem_pi::PiGains;
use tandem_plant::Fopdt;

use crate::closed_loop::closed_loop_spectrum;
use crate::margins::{margins, max_sensitivity};
use crate::region::{stability_region, StabilityRegion};
use crate::rules::pi_sigma;
use crate::TuningError;

/// A decay-maximising design under `Ms ≤ max_ms`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SigmaMsDesign {
    /// The Ms limit.
    pub max_ms: f64,
    /// Largest decay level with a PI meeting the limit \[1/s\].
    pub sigma_level: f64,
    /// The unconstrained optimum σ* \[1/s\].
    pub sigma_star: f64,
    /// Ms of the design.
    pub ms: f64,
    /// Bisection iterations on σ.
    pub iterations: usize,
}

/// `(min Ms, argmin)` over `R_σ` (grid + compass search), `None` if the region is empty.
fn min_ms(plant: &Fopdt, r: &StabilityRegion) -> Result<Option<(f64, [f64; 2])>, TuningError> {
    let ms = |kp: f64, ki: f64| -> Result<f64, TuningError> {
        if !r.contains(kp, ki) {
            return Ok(f64::INFINITY);
        }
        let (m, _) = max_sensitivity(plant, &PiGains::new(kp, ki)?)?;
        Ok(if m.is_nan() { f64::INFINITY } else { m })
    };
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for q in &r.polygon {
        for i in 0..2 {
            lo[i] = lo[i].min(q[i]);
            hi[i] = hi[i].max(q[i]);
        }
    }
    // Sample along vertical chords, so thin regions get points too.
    let (cols, per) = (20, 10);
    let mut best = (
        ms(r.interior_point[0], r.interior_point[1])?,
        r.interior_point,
    );
    let p = &r.polygon;
    for i in 0..cols {
        let kp = lo[0] + (hi[0] - lo[0]) * (i as f64 + 0.5) / cols as f64;
        let mut cuts: Vec<f64> = (0..p.len())
            .filter_map(|j| {
                let (a, b) = (p[j], p[(j + 1) % p.len()]);
                ((a[0] > kp) != (b[0] > kp))
                    .then(|| a[1] + (b[1] - a[1]) * (kp - a[0]) / (b[0] - a[0]))
            })
            .collect();
        cuts.sort_by(f64::total_cmp);
        for w in cuts.chunks_exact(2) {
            for k in 0..per {
                let ki = w[0] + (w[1] - w[0]) * (k as f64 + 0.5) / per as f64;
                let m = ms(kp, ki)?;
                if m < best.0 {
                    best = (m, [kp, ki]);
                }
            }
        }
    }
    let n = cols;
    if !best.0.is_finite() {
        return Ok(None);
    }
    let mut step = [(hi[0] - lo[0]) / n as f64, (hi[1] - lo[1]) / n as f64];
    for _ in 0..40 {
        let mut moved = false;
        for (d0, d1) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
            let p = [best.1[0] + d0 * step[0], best.1[1] + d1 * step[1]];
            let m = ms(p[0], p[1])?;
            if m < best.0 {
                best = (m, p);
                moved = true;
            }
        }
        if !moved {
            step = [step[0] / 2.0, step[1] / 2.0];
        }
    }
    Ok(Some(best))
}

/// The largest-decay PI with `Ms ≤ max_ms` (see the module docs). Returns PI-sigma itself when
/// it meets the limit.
///
/// Errors: `max_ms ≤ 1` or not finite; no stable PI meets the limit
/// ([`TuningError::Infeasible`]).
pub fn sigma_max_ms(plant: &Fopdt, max_ms: f64) -> Result<(PiGains, SigmaMsDesign), TuningError> {
    if !(max_ms.is_finite() && max_ms > 1.0) {
        return Err(TuningError::BadParameter {
            name: "max_ms",
            value: max_ms,
            accepted: "a finite number > 1",
        });
    }
    let sd = pi_sigma(plant)?;
    let star = sd.sigma_star;
    let ms_star = margins(plant, &sd.gains())?.ms;
    if ms_star <= max_ms {
        return Ok((
            sd.gains(),
            SigmaMsDesign {
                max_ms,
                sigma_level: star,
                sigma_star: star,
                ms: ms_star,
                iterations: 0,
            },
        ));
    }
    let at = |s: f64| -> Result<Option<(f64, [f64; 2])>, TuningError> {
        match stability_region(plant, s)? {
            Some(r) => min_ms(plant, &r),
            None => Ok(None),
        }
    };
    let Some(base) = at(0.0)?.filter(|b| b.0 <= max_ms) else {
        return Err(TuningError::Infeasible {
            constraint: "max_ms",
            detail: format!("no stable PI has Ms <= {max_ms} on this plant"),
        });
    };
    let (mut lo, mut hi, mut best) = (0.0, star, base);
    let mut iterations = 0;
    while hi - lo > 1e-3 * star {
        iterations += 1;
        let mid = 0.5 * (lo + hi);
        match at(mid)? {
            Some(b) if b.0 <= max_ms => {
                lo = mid;
                best = b;
            }
            _ => hi = mid,
        }
    }
    let gains = PiGains::new(best.1[0], best.1[1])?;
    Ok((
        gains,
        SigmaMsDesign {
            max_ms,
            sigma_level: lo,
            sigma_star: star,
            ms: best.0,
            iterations,
        },
    ))
}

/// The decay lost by rounding gains to a number of significant digits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rounding {
    /// Significant digits kept.
    pub digits: u32,
    /// Rounded Kp.
    pub kp: f64,
    /// Rounded Ki.
    pub ki: f64,
    /// Decay rate of the rounded gains \[1/s\] (`None`: unstable).
    pub decay_rate: Option<f64>,
    /// `100 (1 − decay_rounded / decay)` \[%\] (negative: rounding happened to gain decay,
    /// possible for designs that are not the decay maximum).
    pub decay_cost_pct: Option<f64>,
    /// Maximum sensitivity of the rounded gains.
    pub ms: f64,
}

/// `x` rounded to `digits` significant digits.
#[must_use]
pub fn round_significant(x: f64, digits: u32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let text = format!("{:.*e}", digits.saturating_sub(1) as usize, x);
    text.parse().unwrap_or(x)
}

/// Decay of `gains` rounded to `digits` significant digits, against `decay` (the unrounded
/// design's decay rate).
pub fn rounding_cost(
    plant: &Fopdt,
    gains: &PiGains,
    decay: Option<f64>,
    digits: u32,
) -> Result<Rounding, TuningError> {
    let (kp, ki) = (
        round_significant(gains.kp(), digits),
        round_significant(gains.ki(), digits),
    );
    let rounded = PiGains::new(kp, ki)?;
    let sp = closed_loop_spectrum(plant, &rounded, None)?;
    let d = sp.spectral_abscissa.filter(|s| *s < 0.0).map(|s| -s);
    let ms = margins(plant, &rounded)?.ms;
    Ok(Rounding {
        digits,
        kp,
        ki,
        decay_rate: d,
        decay_cost_pct: match (decay, d) {
            (Some(a), Some(b)) if a > 0.0 => Some(100.0 * (1.0 - b / a)),
            _ => None,
        },
        ms,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn ms_limit_costs_decay_and_matches_brute_force() {
        let p = Fopdt::seed_right();
        // PI-sigma has Ms about 1.405; ask for 1.3.
        let (g, d) = sigma_max_ms(&p, 1.3).unwrap();
        assert!(d.ms <= 1.3 + 1e-9 && d.sigma_level < d.sigma_star);
        let decay = -closed_loop_spectrum(&p, &g, None)
            .unwrap()
            .spectral_abscissa
            .unwrap();
        assert!(
            decay >= d.sigma_level * (1.0 - 1e-3),
            "{decay} vs {}",
            d.sigma_level
        );
        // Independent route: brute force over an 18 × 18 grid of the σ = 0 region, decay from
        // the root finder, Ms from the margins; nothing may beat the design by more than 2 %.
        let r = stability_region(&p, 0.0).unwrap().unwrap();
        let mut best: f64 = 0.0;
        for i in 0..18 {
            for j in 0..18 {
                let kp = 0.05 + 0.4 * i as f64 / 17.0;
                let ki = 1.0 + 7.0 * j as f64 / 17.0;
                if !r.contains(kp, ki) {
                    continue;
                }
                let gg = PiGains::new(kp, ki).unwrap();
                if margins(&p, &gg).unwrap().ms > 1.3 {
                    continue;
                }
                if let Some(s) = closed_loop_spectrum(&p, &gg, None)
                    .unwrap()
                    .spectral_abscissa
                {
                    best = best.max(-s);
                }
            }
        }
        assert!(best > 0.0);
        assert!(decay >= 0.98 * best, "design {decay}, brute force {best}");
        // A loose limit returns PI-sigma itself.
        let (g2, d2) = sigma_max_ms(&p, 2.0).unwrap();
        assert_relative_eq!(d2.sigma_level, d2.sigma_star, max_relative = 1e-12);
        assert_relative_eq!(
            g2.kp(),
            pi_sigma(&p).unwrap().gains().kp(),
            max_relative = 1e-12
        );
        assert!(matches!(
            sigma_max_ms(&p, 1.0),
            Err(TuningError::BadParameter { .. })
        ));
    }

    #[test]
    fn rounding_the_triple_root_costs_decay() {
        assert_relative_eq!(round_significant(0.238434, 3), 0.238, max_relative = 1e-15);
        assert_relative_eq!(
            round_significant(-4214.384, 2),
            -4200.0,
            max_relative = 1e-15
        );
        let p = Fopdt::seed_right();
        let s = pi_sigma(&p).unwrap();
        let r = rounding_cost(&p, &s.gains(), Some(s.sigma_star), 3).unwrap();
        // Rounding never gains decay (σ* is the maximum) and costs more with fewer digits.
        let cost = r.decay_cost_pct.unwrap();
        assert!(cost > 0.0, "{r:?}");
        let r6 = rounding_cost(&p, &s.gains(), Some(s.sigma_star), 6).unwrap();
        assert!(r6.decay_cost_pct.unwrap() > 0.0 && r6.decay_cost_pct.unwrap() < cost);
        // Independent: the rounded gains' decay from a separate root-finder call.
        let direct = closed_loop_spectrum(&p, &PiGains::new(r.kp, r.ki).unwrap(), None)
            .unwrap()
            .spectral_abscissa
            .unwrap();
        assert_relative_eq!(r.decay_rate.unwrap(), -direct, max_relative = 1e-12);
    }
}
