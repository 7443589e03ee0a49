//! The worst case of a PI design over a plant uncertainty box ([`PlantBox`], from
//! `tandem_plant::uncertainty`).
//!
//! A box is `k ∈ [k_lo, k_hi]`, `h ∈ [h_lo, h_hi]`, `T ∈ [T_lo, T_hi]`. The worst overshoot and
//! the worst settling time of the continuous loop are searched over a 5×5×5 grid of the box
//! (corners, faces and interior), then refined by a compass search from the worst grid points,
//! because the worst case is not always at a corner. Each plant's stability is decided by an
//! argument-principle root count ([`crate::closed_loop::is_sigma_stable`]), not by simulation.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tandem_pi::PiGains;
pub use tandem_plant::PlantBox;
use tandem_plant::{continuous_metrics, Fopdt, ResponseSpec};

use crate::closed_loop::is_sigma_stable;
use crate::TuningError;

/// A plant of a box, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantPoint {
    /// Gain \[(rad/s)/V\].
    pub k: f64,
    /// Dead time \[s\].
    pub h: f64,
    /// Time constant \[s\].
    #[serde(rename = "T")]
    pub t: f64,
}

/// Worst case of one design over a box; JSON keys are a contract.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobustReport {
    /// Largest overshoot over the box \[%\]; `None` when some plant of the box is unstable.
    pub worst_overshoot_pct: Option<f64>,
    /// Largest settling time over the box \[s\]; `None` when some plant is unstable or does
    /// not settle within the horizon.
    pub worst_settling_time_s: Option<f64>,
    /// The plant of the worst overshoot (of the worst settling time when nothing overshoots).
    pub worst_plant: PlantPoint,
    /// The plant of the worst settling time.
    pub worst_settling_plant: PlantPoint,
    /// The box.
    #[serde(rename = "box")]
    pub plant_box: PlantBox,
    /// Plants examined (grid and refinement).
    pub plants_checked: usize,
    /// Plants of the box with an unstable loop among those examined.
    pub unstable_plants: usize,
    /// Horizon of every response \[s\].
    pub duration_s: f64,
}

/// `(overshoot %, settling s)` of one plant; `None` = unstable.
type PlantMetrics = Option<(f64, Option<f64>)>;

/// [`PlantMetrics`] of one plant.
fn metrics_of(
    plant: &Fopdt,
    gains: &PiGains,
    band: f64,
    duration: f64,
    steps: usize,
) -> Result<PlantMetrics, TuningError> {
    if plant.h() > 0.0 && !is_sigma_stable(plant, gains, 0.0)? {
        return Ok(None);
    }
    let spec = ResponseSpec {
        duration,
        reference: 1.0,
        disturbance: 0.0,
        band,
        record_period: None,
    };
    match continuous_metrics(plant, gains, &spec, steps) {
        Ok(r) => Ok(r.step.map(|s| (s.overshoot_pct, s.settling_time_s))),
        Err(tandem_plant::PlantError::Diverged { .. }) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

fn point(p: &Fopdt) -> PlantPoint {
    PlantPoint {
        k: p.k(),
        h: p.h(),
        t: p.t(),
    }
}

/// Worst overshoot and settling time of `gains` over `plant_box` (see the module docs);
/// `steps` per fastest scale for the responses (32 is accurate to about 1e-5 relative).
pub fn worst_case(
    gains: &PiGains,
    plant_box: &PlantBox,
    band: f64,
    steps: usize,
) -> Result<RobustReport, TuningError> {
    let duration = plant_box.duration();
    let n = 5;
    let f = |i: usize| i as f64 / (n - 1) as f64;
    let coords: Vec<[f64; 3]> = (0..n * n * n)
        .map(|i| [f(i / (n * n)), f((i / n) % n), f(i % n)])
        .collect();
    let eval = |c: &[f64; 3]| -> Result<(Fopdt, PlantMetrics), TuningError> {
        let p = plant_box.at(c[0], c[1], c[2])?;
        Ok((p, metrics_of(&p, gains, band, duration, steps)?))
    };
    let grid: Vec<_> = coords.par_iter().map(eval).collect::<Result<Vec<_>, _>>()?;
    let mut checked = grid.len();
    let mut unstable = grid.iter().filter(|(_, m)| m.is_none()).count();
    // Scores: overshoot, and settling time (an unsettled plant counts as infinite).
    let os = |m: &PlantMetrics| m.map_or(f64::INFINITY, |x| x.0);
    let st =
        |m: &Option<(f64, Option<f64>)>| m.map_or(f64::INFINITY, |x| x.1.unwrap_or(f64::INFINITY));
    let worst_by = |score: &dyn Fn(&PlantMetrics) -> f64| {
        (0..grid.len())
            .max_by(|&a, &b| score(&grid[a].1).total_cmp(&score(&grid[b].1)))
            .unwrap_or(0)
    };
    let mut best = [worst_by(&os), worst_by(&st)].map(|i| (coords[i], grid[i].0, grid[i].1));
    // Compass search inside the box from each worst grid point.
    for (which, b) in best.iter_mut().enumerate() {
        let score = |m: &PlantMetrics| if which == 0 { os(m) } else { st(m) };
        if !score(&b.2).is_finite() || (which == 0 && b.2.is_some_and(|x| x.0 == 0.0)) {
            continue;
        }
        let mut step = 0.5 / (n - 1) as f64;
        while step > 1e-3 {
            let mut moved = false;
            for axis in 0..3 {
                for dir in [-1.0, 1.0] {
                    let mut c = b.0;
                    let moved_to = c[axis] + dir * step;
                    if !(0.0..=1.0).contains(&moved_to) {
                        continue;
                    }
                    c[axis] = moved_to;
                    let (p, m) = eval(&c)?;
                    checked += 1;
                    if m.is_none() {
                        unstable += 1;
                    }
                    if score(&m) > score(&b.2) {
                        *b = (c, p, m);
                        moved = true;
                    }
                }
            }
            if !moved {
                step /= 2.0;
            }
        }
    }
    let [(_, p_os, m_os), (_, p_st, m_st)] = best;
    let any_unstable = unstable > 0;
    let worst_os = if any_unstable {
        None
    } else {
        m_os.map(|x| x.0)
    };
    let worst_st = if any_unstable {
        None
    } else {
        m_st.and_then(|x| x.1)
    };
    let worst_plant = if worst_os.is_some_and(|x| x > 0.0) || any_unstable {
        point(&p_os)
    } else {
        point(&p_st)
    };
    Ok(RobustReport {
        worst_overshoot_pct: worst_os,
        worst_settling_time_s: worst_st,
        worst_plant,
        worst_settling_plant: point(&p_st),
        plant_box: *plant_box,
        plants_checked: checked,
        unstable_plants: unstable,
        duration_s: duration,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn box_bounds_and_refusals() {
        let p = Fopdt::seed_right();
        let b = PlantBox::relative(&p, 0.1, 0.2, 0.2).unwrap();
        assert_relative_eq!(b.k[1], 1.0646 * 1.1, max_relative = 1e-12);
        assert_relative_eq!(b.h[0], 0.084 * 0.8, max_relative = 1e-12);
        assert!(PlantBox::relative(&p, -0.1, 0.0, 0.0).is_err());
        assert!(PlantBox::relative(&p, 1.5, 0.0, 0.0).is_err());
        assert!(PlantBox::new([1.0, 0.5], [0.1, 0.1], [0.1, 0.1]).is_err());
        assert!(PlantBox::new([-1.0, 1.0], [0.1, 0.1], [0.1, 0.1]).is_err());
    }

    #[test]
    fn a_point_box_is_the_nominal_plant() {
        // A zero-width box: the worst case is the plant itself, computed by an independent
        // call of the continuous-loop metrics.
        let p = Fopdt::seed_left();
        let g = PiGains::new(0.2067, 6.208).unwrap(); // Haalman on seed-left
        let b = PlantBox::relative(&p, 0.0, 0.0, 0.0).unwrap();
        let r = worst_case(&g, &b, 0.02, 32).unwrap();
        let spec = ResponseSpec {
            duration: b.duration(),
            reference: 1.0,
            disturbance: 0.0,
            band: 0.02,
            record_period: None,
        };
        let (m, _) = tandem_plant::continuous_response(&p, &g, &spec, &Default::default()).unwrap();
        let m = m.step.unwrap();
        assert_relative_eq!(
            r.worst_overshoot_pct.unwrap(),
            m.overshoot_pct,
            epsilon = 0.01
        );
        assert_relative_eq!(
            r.worst_settling_time_s.unwrap(),
            m.settling_time_s.unwrap(),
            max_relative = 1e-3
        );
    }
}
