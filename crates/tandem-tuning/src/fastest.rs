//! `fastest`: the PI with the smallest settling time subject to an overshoot limit, an optional
//! sensitivity limit, a fragility margin on the gains, and optionally a plant uncertainty box.
//!
//! Problem: minimise `t_s(Kp, Ki)`, the settling time into the band of the continuous loop's unit
//! step (exact delay), subject to, for every gain pair `(Kp (1 ± g), Ki (1 ± g))` (the four
//! corners and the nominal point) and every plant of the box (corners, face centres and centre
//! during the search; the whole box, by [`crate::robust::worst_case`], for the result):
//! overshoot ≤ `max_overshoot_pct` (+ 0.001 pp numerical slack), a settled response, and
//! `Ms ≤ max_ms` when given.
//!
//! Search (global, deterministic):
//! 1. the σ = 0 D-partition region bounds the search: a `40 × 40` grid over its bounding box,
//!    points inside the region only, evaluated in parallel;
//! 2. the best 6 grid points each start a zoom: a `7 × 7` grid of half-width one cell around
//!    the current best, shrunk threefold, 6 times (final resolution 1/729 of a cell). A zoom
//!    grid, unlike a descent method, steps over the jumps of `t_s` (a local extremum leaving
//!    the band) and lands on the overshoot edge where the optimum lies;
//! 3. the candidates are re-checked in order of settling time with converged metrics
//!    ([`tandem_plant::continuous_response`]); the first that passes is the design.
//!
//! Settling times are jump-discontinuous in the gains, so no gradient method is used.
//!
//! A plant with `k < 0` is solved by symmetry: the loop depends on `k Kp` and `k Ki` only, so
//! the design for `−k` (and the box mirrored in `k`) with its gains negated is the design.
//!
//! [`fastest_until`] is the same search with a stop flag (a server drops the search of a
//! client that went away): it is read before every gain pair evaluated, so the search ends
//! within one evaluation per worker thread of the flag being set.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tandem_pi::PiGains;
use tandem_plant::{
    continuous_metrics_until, continuous_response, Accuracy, EarlyStop, Fopdt, LoopSpec,
    ResponseSpec,
};

use crate::margins::{margins, max_sensitivity};
use crate::region::stability_region;
use crate::robust::PlantBox;
use crate::TuningError;

/// Numerical slack on the overshoot constraint \[percentage points\].
pub const OVERSHOOT_SLACK_PP: f64 = 1e-3;
/// Steps per fastest time scale in the search's responses.
pub const SEARCH_STEPS: usize = 8;
/// Search horizon in units of `h + |T|` (the converged re-check uses the full `20 (h + |T|)`).
pub const SEARCH_HORIZON: f64 = 8.0;
const GRID: usize = 40;
const COLUMNS: usize = 64;
/// Relative offsets below the overshoot edge scanned in each column.
const EDGE_OFFSETS: [f64; 9] = [0.0, 1e-4, 3e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2];
const ZOOM: usize = 7;
const ZOOM_LEVELS: usize = 6;
const STARTS: usize = 6;

/// The `fastest` problem.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FastestSpec {
    /// Largest overshoot allowed \[%\], ≥ 0 (default 0).
    pub max_overshoot_pct: f64,
    /// Settling band, fraction in (0, 1) (default 0.02).
    pub settling_band: f64,
    /// Largest maximum sensitivity allowed, > 1 (default none).
    pub max_ms: Option<f64>,
    /// Fragility margin: relative perturbation of each gain the constraints must survive,
    /// fraction in \[0, 0.5) (default 0.01).
    pub gain_tolerance: f64,
    /// Plants the constraints must hold for (default: the nominal plant only).
    pub uncertainty: Option<PlantBox>,
}

impl Default for FastestSpec {
    fn default() -> Self {
        Self {
            max_overshoot_pct: 0.0,
            settling_band: 0.02,
            max_ms: None,
            gain_tolerance: 0.01,
            uncertainty: None,
        }
    }
}

/// How a `fastest` design was found and checked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FastestInfo {
    /// The problem solved.
    pub spec: FastestSpec,
    /// Search settling time of the design (search accuracy) \[s\].
    pub search_settling_time_s: f64,
    /// Search bounds `[[Kp_lo, Kp_hi], [Ki_lo, Ki_hi]]`: the σ = 0 region's bounding box.
    pub search_box: [[f64; 2]; 2],
    /// Coarse grid: Kp columns, Ki points per column (each column also bisects its overshoot
    /// edge and scans just below it).
    pub grid: [usize; 2],
    /// Zoom starts, grid per zoom and zoom levels.
    pub zoom: [usize; 3],
    /// Gain pairs evaluated.
    pub evaluations: usize,
    /// Feasible coarse-grid points.
    pub feasible_grid_points: usize,
    /// Largest overshoot over the perturbed gains and the plants checked, converged \[%\].
    pub worst_constraint_overshoot_pct: f64,
    /// Largest Ms over the perturbed gains (nominal plant).
    pub worst_ms: f64,
    /// Candidates rejected by the converged re-check before this one passed.
    pub rejected_on_recheck: usize,
    /// Plants used for the constraints in the search.
    pub plants_in_search: usize,
    /// With an uncertainty box: the worst case of the nominal gains over the whole box
    /// (5×5×5 grid and compass search), which the design passed.
    pub box_verification: Option<crate::robust::RobustReport>,
}

impl FastestSpec {
    /// Check the ranges; errors name the field.
    pub fn validate(&self) -> Result<(), TuningError> {
        let bad = |name: &'static str, value: f64, accepted: &'static str| {
            Err(TuningError::BadParameter {
                name,
                value,
                accepted,
            })
        };
        if !(self.max_overshoot_pct.is_finite() && self.max_overshoot_pct >= 0.0) {
            return bad(
                "max_overshoot_pct",
                self.max_overshoot_pct,
                "a finite percentage >= 0",
            );
        }
        if !(self.settling_band > 0.0 && self.settling_band < 1.0) {
            return bad("settling_band", self.settling_band, "a fraction in (0, 1)");
        }
        if let Some(m) = self.max_ms {
            if !(m.is_finite() && m > 1.0) {
                return bad("max_ms", m, "a finite number > 1");
            }
        }
        if !(self.gain_tolerance.is_finite() && (0.0..0.5).contains(&self.gain_tolerance)) {
            return bad(
                "gain_tolerance",
                self.gain_tolerance,
                "a fraction in [0, 0.5)",
            );
        }
        Ok(())
    }
}

struct Problem<'a> {
    spec: &'a FastestSpec,
    nominal: Fopdt,
    plants: Vec<Fopdt>,
    /// Full horizon (re-check) \[s\].
    duration: f64,
    /// Search horizon \[s\].
    search_duration: f64,
    /// Set by the caller to stop the search: every evaluation then reads as infeasible, and
    /// [`fastest_until`] returns [`TuningError::Cancelled`] at its next phase boundary.
    stop: &'a AtomicBool,
}

impl Problem<'_> {
    fn gain_points(&self, kp: f64, ki: f64) -> Vec<(f64, f64)> {
        let g = self.spec.gain_tolerance;
        let mut v = vec![(kp, ki)];
        if g > 0.0 {
            for a in [-g, g] {
                for b in [-g, g] {
                    v.push((kp * (1.0 + a), ki * (1.0 + b)));
                }
            }
        }
        v
    }

    fn spec_for(&self, search: bool) -> ResponseSpec {
        ResponseSpec {
            duration: if search {
                self.search_duration
            } else {
                self.duration
            },
            reference: 1.0,
            disturbance: 0.0,
            band: self.spec.settling_band,
            record_period: None,
        }
    }

    /// Search settling time of `(kp, ki)` when feasible (`None` too once stopped).
    fn eval(&self, kp: f64, ki: f64) -> Option<f64> {
        if self.stopped() {
            return None;
        }
        let limit = self.spec.max_overshoot_pct + OVERSHOOT_SLACK_PP;
        let stop = EarlyStop {
            overshoot_above_pct: Some(limit),
            outside_band_after_s: None,
        };
        let spec = self.spec_for(true);
        let run = |p: &Fopdt, kp: f64, ki: f64| -> Option<Option<f64>> {
            let g = PiGains::new(kp, ki).ok()?;
            let (r, stopped) = continuous_metrics_until(p, &g, &spec, SEARCH_STEPS, &stop).ok()?;
            if stopped {
                return None;
            }
            let s = r.step?;
            (s.overshoot_pct <= limit).then_some(s.settling_time_s)
        };
        // Perturbed gains first (most often the binding ones, and an infeasible run stops at
        // its first overshoot), then the nominal point for the objective.
        let gp = self.gain_points(kp, ki);
        for (a, b) in gp[1..].iter().rev() {
            run(&self.nominal, *a, *b)??;
        }
        for p in &self.plants {
            for (a, b) in gp.iter().rev() {
                run(p, *a, *b)??;
            }
        }
        let ts = run(&self.nominal, kp, ki)??;
        if let Some(max_ms) = self.spec.max_ms {
            // The sensitivity peak alone (not the full margins, 30x dearer): with a limit
            // that does not bind the search then costs little more than without it.
            for (a, b) in gp {
                let g = PiGains::new(a, b).ok()?;
                let (ms, _) = max_sensitivity(&self.nominal, &g).ok()?;
                if ms.is_nan() || ms > max_ms {
                    return None;
                }
            }
        }
        Some(ts)
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once the stop flag is set.
    fn check(&self) -> Result<(), TuningError> {
        if self.stopped() {
            Err(cancelled())
        } else {
            Ok(())
        }
    }
}

fn cancelled() -> TuningError {
    TuningError::Cancelled {
        what: "the fastest search",
    }
}

/// The `fastest` design for `plant` (see the module docs).
///
/// Errors: a bad spec ([`TuningError::BadParameter`]); `h = 0` (no bounded region to search);
/// no gain pair meets the constraints ([`TuningError::Infeasible`], naming the constraint that
/// bites: with it relaxed the search finds designs).
pub fn fastest(plant: &Fopdt, spec: &FastestSpec) -> Result<(PiGains, FastestInfo), TuningError> {
    fastest_until(plant, spec, &AtomicBool::new(false))
}

/// [`fastest`] that stops with [`TuningError::Cancelled`] soon after `stop` is set: the flag
/// is read before each gain pair is evaluated (the grid, the edge bisections, the zooms), at
/// the end of each phase and before each converged re-check. With `stop` never set, the
/// result is [`fastest`]'s, bit for bit.
pub fn fastest_until(
    plant: &Fopdt,
    spec: &FastestSpec,
    stop: &AtomicBool,
) -> Result<(PiGains, FastestInfo), TuningError> {
    spec.validate()?;
    if plant.k() < 0.0 {
        return mirrored(plant, spec, stop);
    }
    if plant.h() <= 0.0 {
        return Err(TuningError::NeedsDelay {
            method: "fastest",
            why: "without a delay the settling time has no positive minimum",
        });
    }
    let region = stability_region(plant, 0.0)?.ok_or(TuningError::Infeasible {
        constraint: "stability",
        detail: "the sigma = 0 stability region of the plant is empty".into(),
    })?;
    let (mut kp0, mut kp1, mut ki0, mut ki1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for q in &region.polygon {
        kp0 = kp0.min(q[0]);
        kp1 = kp1.max(q[0]);
        ki0 = ki0.min(q[1]);
        ki1 = ki1.max(q[1]);
    }
    let plants = match &spec.uncertainty {
        Some(b) => box_plants(b)?,
        None => Vec::new(),
    };
    let duration = match &spec.uncertainty {
        Some(b) => b.duration().max(LoopSpec::default_for(plant).0),
        None => LoopSpec::default_for(plant).0,
    };
    let prob = Problem {
        spec,
        nominal: *plant,
        plants,
        duration,
        search_duration: duration * SEARCH_HORIZON / 20.0,
        stop,
    };
    let ncol = if spec.uncertainty.is_some() {
        COLUMNS * 3 / 4
    } else {
        COLUMNS
    };
    let (dkp, dki) = ((kp1 - kp0) / ncol as f64, (ki1 - ki0) / GRID as f64);
    let columns: Vec<Column> = (0..ncol)
        .into_par_iter()
        .map(|c| column(&prob, &region, kp0 + (c as f64 + 0.5) * dkp, ki0, dki))
        .collect();
    let pts: Vec<(f64, f64)> = columns
        .iter()
        .flat_map(|c| c.grid.iter().copied())
        .collect();
    let mut evaluations: usize = columns.iter().map(|c| c.evaluations).sum();
    let feasible_grid_points = columns.iter().map(|c| c.feasible_grid).sum();
    let mut feasible: Vec<(f64, f64, f64)> = columns
        .iter()
        .flat_map(|c| c.found.iter().copied())
        .collect();
    prob.check()?;
    if feasible.is_empty() {
        let e = infeasible(plant, spec, &prob, &pts);
        // Stopped evaluations read as infeasible: never report a cancelled search as one.
        prob.check()?;
        return Err(e);
    }
    feasible.sort_by(|x, y| x.0.total_cmp(&y.0));
    let starts: Vec<(f64, f64, f64)> = feasible.iter().take(STARTS).copied().collect();
    let zoomed: Vec<((f64, f64, f64), usize)> = starts
        .par_iter()
        .map(|&s| zoom(&prob, s, dkp, 0.02 * s.2))
        .collect();
    prob.check()?;
    let mut cands: Vec<(f64, f64, f64)> = zoomed.iter().map(|(c, _)| *c).collect();
    evaluations += zoomed.iter().map(|(_, n)| n).sum::<usize>();
    cands.extend(feasible.iter().take(3 * STARTS).copied());
    cands.sort_by(|x, y| x.0.total_cmp(&y.0));
    // Converged re-check, in order.
    let acc = Accuracy::default();
    let limit = spec.max_overshoot_pct + OVERSHOOT_SLACK_PP;
    let rspec = prob.spec_for(false);
    let mut rejected = 0;
    let mut rejected_on_ms = 0;
    for &(ts, kp, ki) in &cands {
        prob.check()?;
        let mut worst_os: f64 = 0.0;
        let mut ok = true;
        'check: for p in std::iter::once(plant).chain(prob.plants.iter()) {
            for (a, b) in prob.gain_points(kp, ki) {
                let g = PiGains::new(a, b)?;
                let (r, _) = continuous_response(p, &g, &rspec, &acc)?;
                match r.step {
                    Some(s) if s.overshoot_pct <= limit && s.settling_time_s.is_some() => {
                        worst_os = worst_os.max(s.overshoot_pct);
                    }
                    _ => {
                        ok = false;
                        break 'check;
                    }
                }
            }
        }
        if !ok {
            rejected += 1;
            continue;
        }
        let worst_ms = prob
            .gain_points(kp, ki)
            .iter()
            .map(|&(a, b)| Ok(margins(plant, &PiGains::new(a, b)?)?.ms))
            .collect::<Result<Vec<f64>, TuningError>>()?
            .into_iter()
            .fold(0.0, f64::max);
        if spec
            .max_ms
            .is_some_and(|m| worst_ms.is_nan() || worst_ms > m)
        {
            // The search's Ms (coarse grid, refined) passed but the full margins did not.
            rejected += 1;
            rejected_on_ms += 1;
            continue;
        }
        let robust = match &spec.uncertainty {
            Some(b) => {
                prob.check()?;
                let r =
                    crate::robust::worst_case(&PiGains::new(kp, ki)?, b, spec.settling_band, 32)?;
                let ok = r.worst_overshoot_pct.is_some_and(|o| o <= limit)
                    && r.worst_settling_time_s.is_some();
                if !ok {
                    rejected += 1;
                    continue;
                }
                Some(r)
            }
            None => None,
        };
        let info = FastestInfo {
            spec: *spec,
            search_settling_time_s: ts,
            search_box: [[kp0, kp1], [ki0, ki1]],
            grid: [ncol, GRID],
            zoom: [STARTS, ZOOM, ZOOM_LEVELS],
            evaluations,
            feasible_grid_points,
            worst_constraint_overshoot_pct: worst_os,
            worst_ms,
            rejected_on_recheck: rejected,
            plants_in_search: 1 + prob.plants.len(),
            box_verification: robust,
        };
        return Ok((PiGains::new(kp, ki)?, info));
    }
    Err(TuningError::Infeasible {
        constraint: if rejected > 0 && rejected_on_ms == rejected {
            "max_ms"
        } else {
            "max_overshoot_pct"
        },
        detail: "every candidate of the search failed the converged re-check".into(),
    })
}

/// `k < 0`: the design of the plant with `−k` (the box mirrored too), gains negated, and its
/// report in the caller's terms (search box, box and worst plants mirrored back).
fn mirrored(
    plant: &Fopdt,
    spec: &FastestSpec,
    stop: &AtomicBool,
) -> Result<(PiGains, FastestInfo), TuningError> {
    let flip = |b: &PlantBox| PlantBox::new([-b.k[1], -b.k[0]], b.h, b.t);
    let m = Fopdt::new(-plant.k(), plant.h(), plant.t())?;
    let mspec = FastestSpec {
        uncertainty: spec.uncertainty.as_ref().map(flip).transpose()?,
        ..*spec
    };
    let (g, mut info) = fastest_until(&m, &mspec, stop)?;
    info.spec = *spec;
    let [[kp0, kp1], [ki0, ki1]] = info.search_box;
    info.search_box = [[-kp1, -kp0], [-ki1, -ki0]];
    if let (Some(r), Some(b)) = (info.box_verification.as_mut(), spec.uncertainty) {
        r.plant_box = b;
        r.worst_plant.k = -r.worst_plant.k;
        r.worst_settling_plant.k = -r.worst_settling_plant.k;
    }
    Ok((PiGains::new(-g.kp(), -g.ki())?, info))
}

/// The search plants of the box: its 8 corners, 6 face centres and centre (the 3×3×3 grid
/// without edge midpoints), most aggressive first (largest `k h / |T|`) so infeasible gains
/// fail on the first plants checked; the order changes the cost, never the result. The
/// design is then verified on the whole box by [`crate::robust::worst_case`].
fn box_plants(b: &PlantBox) -> Result<Vec<Fopdt>, TuningError> {
    let g = b.grid(3)?;
    // Grid index i·9 + j·3 + l; drop the edge midpoints (exactly one middle coordinate):
    // corners have none, face centres two, the centre three.
    let mut v: Vec<Fopdt> = g
        .into_iter()
        .enumerate()
        .filter(|(i, _)| {
            let mids = [i / 9, (i / 3) % 3, i % 3]
                .iter()
                .filter(|&&c| c == 1)
                .count();
            mids != 1
        })
        .map(|(_, p)| p)
        .collect();
    let key = |p: &Fopdt| p.k().abs() * p.h() / p.t().abs();
    v.sort_by(|a, c| key(c).total_cmp(&key(a)));
    Ok(v)
}

/// One Kp column of the search.
struct Column {
    grid: Vec<(f64, f64)>,
    found: Vec<(f64, f64, f64)>,
    evaluations: usize,
    feasible_grid: usize,
}

/// Scan the column `Kp = kp`: the coarse Ki grid inside the region, then the overshoot edge
/// above the largest feasible grid point (bisection), then points just below the edge, where
/// the settling time drops as the undershoot bump leaves the band.
fn column(prob: &Problem, region: &crate::StabilityRegion, kp: f64, ki0: f64, dki: f64) -> Column {
    let grid: Vec<(f64, f64)> = (0..GRID)
        .map(|j| (kp, ki0 + (j as f64 + 0.5) * dki))
        .filter(|&(a, b)| b > 0.0 && region.contains(a, b))
        .collect();
    let mut evaluations = grid.len();
    let vals: Vec<Option<f64>> = grid.iter().map(|&(a, b)| prob.eval(a, b)).collect();
    let mut found: Vec<(f64, f64, f64)> = grid
        .iter()
        .zip(&vals)
        .filter_map(|(&(a, b), v)| v.map(|t| (t, a, b)))
        .collect();
    let feasible_grid = found.len();
    if let Some(top) = vals.iter().rposition(Option::is_some) {
        let (mut lo, mut hi) = (grid[top].1, grid[top].1 + dki);
        for _ in 0..14 {
            let mid = 0.5 * (lo + hi);
            evaluations += 1;
            if prob.eval(kp, mid).is_some() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        for off in EDGE_OFFSETS {
            let ki = lo * (1.0 - off);
            evaluations += 1;
            if let Some(t) = prob.eval(kp, ki) {
                found.push((t, kp, ki));
            }
        }
    }
    found.sort_by(|x, y| x.0.total_cmp(&y.0));
    found.truncate(3);
    Column {
        grid,
        found,
        evaluations,
        feasible_grid,
    }
}

/// Zoom around a feasible start; returns the best found and the evaluations made.
fn zoom(prob: &Problem, start: (f64, f64, f64), dkp: f64, dki: f64) -> ((f64, f64, f64), usize) {
    let mut best = start;
    let (mut wkp, mut wki) = (dkp, dki);
    let mut n = 0;
    for _ in 0..ZOOM_LEVELS {
        let (ckp, cki) = (best.1, best.2);
        for i in 0..ZOOM {
            for j in 0..ZOOM {
                let f = |k: usize| -1.0 + 2.0 * k as f64 / (ZOOM - 1) as f64;
                let (kp, ki) = (ckp + f(i) * wkp, cki + f(j) * wki);
                if i == ZOOM / 2 && j == ZOOM / 2 {
                    continue;
                }
                n += 1;
                if let Some(t) = prob.eval(kp, ki) {
                    if t < best.0 {
                        best = (t, kp, ki);
                    }
                }
            }
        }
        wkp /= 3.0;
        wki /= 3.0;
    }
    (best, n)
}

/// Which constraint makes the problem infeasible: drop them one at a time.
fn infeasible(
    plant: &Fopdt,
    spec: &FastestSpec,
    prob: &Problem,
    pts: &[(f64, f64)],
) -> TuningError {
    let any = |s: &FastestSpec| {
        let p = Problem {
            spec: s,
            nominal: *plant,
            plants: if s.uncertainty.is_some() {
                prob.plants.clone()
            } else {
                Vec::new()
            },
            duration: prob.duration,
            search_duration: prob.search_duration,
            stop: prob.stop,
        };
        pts.par_iter().any(|&(a, b)| p.eval(a, b).is_some())
    };
    let mut relaxed = *spec;
    let mut named = Vec::new();
    if spec.max_ms.is_some() {
        relaxed.max_ms = None;
        named.push("max_ms");
        if any(&relaxed) {
            return TuningError::Infeasible {
                constraint: "max_ms",
                detail: format!(
                    "no PI in the stability region has Ms <= {} together with the other \
                     constraints",
                    tandem_json::Num(spec.max_ms.unwrap_or(f64::NAN))
                ),
            };
        }
    }
    if spec.uncertainty.is_some() {
        relaxed.uncertainty = None;
        named.push("uncertainty");
        if any(&relaxed) {
            return TuningError::Infeasible {
                constraint: "uncertainty",
                detail: "no PI meets the overshoot limit for every plant of the box".into(),
            };
        }
    }
    let default_band = FastestSpec::default().settling_band;
    if spec.settling_band < default_band {
        relaxed.settling_band = default_band;
        named.push("settling_band");
        if any(&relaxed) {
            return TuningError::Infeasible {
                constraint: "settling_band",
                detail: format!(
                    "no PI settles into a band of {} of the step within the search horizon \
                     together with the other constraints (a band of {default_band} would)",
                    tandem_json::Num(spec.settling_band)
                ),
            };
        }
    }
    TuningError::Infeasible {
        constraint: "max_overshoot_pct",
        detail: format!(
            "no stable PI keeps the overshoot <= {} % with gains perturbed by {} % \
             (relaxed too: {})",
            tandem_json::Num(spec.max_overshoot_pct),
            tandem_json::Num(100.0 * spec.gain_tolerance),
            if named.is_empty() {
                "nothing".to_string()
            } else {
                named.join(", ")
            }
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Dense verification: the best feasible settling time on an `n × n` grid over the search
    /// box, the same constraints, pruning runs that cannot beat `bound` \[s\]. For tests and
    /// benches: it establishes how close a [`fastest`] design is to the best reachable.
    fn dense_best(
        plant: &Fopdt,
        spec: &FastestSpec,
        search_box: [[f64; 2]; 2],
        n: usize,
        bound: f64,
    ) -> Result<Option<(f64, f64, f64)>, TuningError> {
        let region = stability_region(plant, 0.0)?.ok_or(TuningError::Infeasible {
            constraint: "stability",
            detail: "empty stability region".into(),
        })?;
        let prob = Problem {
            spec,
            nominal: *plant,
            plants: match &spec.uncertainty {
                Some(b) => box_plants(b)?,
                None => Vec::new(),
            },
            duration: LoopSpec::default_for(plant).0,
            search_duration: LoopSpec::default_for(plant).0 * SEARCH_HORIZON / 20.0,
            stop: &AtomicBool::new(false),
        };
        let [[kp0, kp1], [ki0, ki1]] = search_box;
        let rspec = prob.spec_for(true);
        let best = (0..n * n)
            .into_par_iter()
            .filter_map(|i| {
                let kp = kp0 + (kp1 - kp0) * ((i / n) as f64 + 0.5) / n as f64;
                let ki = ki0 + (ki1 - ki0) * ((i % n) as f64 + 0.5) / n as f64;
                if !region.contains(kp, ki) {
                    return None;
                }
                // Prune: outside the band after `bound` means it cannot beat it.
                let g = PiGains::new(kp, ki).ok()?;
                let stop = EarlyStop {
                    overshoot_above_pct: Some(spec.max_overshoot_pct + OVERSHOOT_SLACK_PP),
                    outside_band_after_s: Some(bound),
                };
                let (_, stopped) =
                    continuous_metrics_until(plant, &g, &rspec, SEARCH_STEPS, &stop).ok()?;
                if stopped {
                    return None;
                }
                prob.eval(kp, ki).map(|t| (t, kp, ki))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        Ok(best)
    }
    use approx::assert_relative_eq;

    fn converged(plant: &Fopdt, g: &PiGains) -> tandem_plant::StepMetrics {
        let rspec = ResponseSpec {
            duration: LoopSpec::default_for(plant).0,
            reference: 1.0,
            disturbance: 0.0,
            band: 0.02,
            record_period: None,
        };
        let (r, _) = continuous_response(plant, g, &rspec, &Accuracy::default()).unwrap();
        r.step.unwrap()
    }

    fn check(plant: Fopdt, issue_ts: f64) {
        // Without the fragility margin: the issue's independent search found about
        // 0.278 s (seed-right) and 0.280 s (seed-left); we must be as fast, to 1.5 %.
        let bare = FastestSpec {
            gain_tolerance: 0.0,
            ..FastestSpec::default()
        };
        let (g0, _) = fastest(&plant, &bare).unwrap();
        let s0 = converged(&plant, &g0);
        assert!(s0.overshoot_pct <= OVERSHOOT_SLACK_PP, "{s0:?}");
        assert!(s0.settling_time_s.unwrap() <= 1.015 * issue_ts, "{s0:?}");
        // The default problem (1 % gain tolerance).
        let spec = FastestSpec::default();
        let (g, info) = fastest(&plant, &spec).unwrap();
        let s = converged(&plant, &g);
        let ts = s.settling_time_s.unwrap();
        assert!(s.overshoot_pct <= OVERSHOOT_SLACK_PP, "{s:?}");
        assert_relative_eq!(ts, info.search_settling_time_s, max_relative = 1e-3);
        for (a, b) in [(0.99, 0.99), (0.99, 1.01), (1.01, 0.99), (1.01, 1.01)] {
            let gp = PiGains::new(a * g.kp(), b * g.ki()).unwrap();
            assert!(converged(&plant, &gp).overshoot_pct <= OVERSHOOT_SLACK_PP);
        }
        // Dense verification: a 100 × 100 grid over the same box with the same constraints
        // finds nothing 1 % faster.
        let dense = dense_best(&plant, &spec, info.search_box, 100, 0.99 * ts).unwrap();
        assert!(
            dense.is_none(),
            "dense search beat the design: {dense:?} vs {ts}"
        );
        // Much faster than PI-sigma (0.526 s / 0.519 s).
        let sg = crate::rules::pi_sigma(&plant).unwrap().gains();
        assert!(ts < 0.6 * converged(&plant, &sg).settling_time_s.unwrap());
    }

    #[test]
    fn fastest_seed_right_beats_dense_search_and_sigma() {
        check(Fopdt::seed_right(), 0.278);
    }

    #[test]
    fn fastest_seed_left_beats_dense_search_and_sigma() {
        check(Fopdt::seed_left(), 0.280);
    }

    #[test]
    fn robust_fastest_holds_off_the_search_grid() {
        // Box k ± 10 %, h ± 20 %, T ± 20 %: the constraint must hold on plants the search never
        // saw (fractions 1/8, 3/8, 5/8, 7/8 of each range: off every grid used), computed with
        // converged metrics.
        let p = Fopdt::seed_right();
        let b = PlantBox::relative(&p, 0.1, 0.2, 0.2).unwrap();
        let spec = FastestSpec {
            uncertainty: Some(b),
            ..FastestSpec::default()
        };
        let (g, info) = fastest(&p, &spec).unwrap();
        let v = info.box_verification.unwrap();
        assert!(v.worst_overshoot_pct.unwrap() <= OVERSHOOT_SLACK_PP);
        let f = [0.125, 0.375, 0.625, 0.875];
        let l = |r: [f64; 2], x: f64| r[0] + x * (r[1] - r[0]);
        let mut worst: f64 = 0.0;
        for a in f {
            for c in f {
                for d in [0.125, 0.875] {
                    let q = Fopdt::new(l(b.k, a), l(b.h, c), l(b.t, d)).unwrap();
                    let rspec = ResponseSpec {
                        duration: b.duration(),
                        ..ResponseSpec {
                            duration: 0.0,
                            reference: 1.0,
                            disturbance: 0.0,
                            band: 0.02,
                            record_period: None,
                        }
                    };
                    let (r, _) = continuous_response(&q, &g, &rspec, &Accuracy::default()).unwrap();
                    worst = worst.max(r.step.unwrap().overshoot_pct);
                }
            }
        }
        assert!(
            worst <= OVERSHOOT_SLACK_PP,
            "worst off-grid overshoot {worst}"
        );
        // The nominal-only design overshoots somewhere in the box: the box constraint bites.
        let (g0, _) = fastest(&p, &FastestSpec::default()).unwrap();
        let r0 = crate::robust::worst_case(&g0, &b, 0.02, 32).unwrap();
        assert!(r0.worst_overshoot_pct.unwrap() > 0.1, "{r0:?}");
    }

    #[test]
    fn fastest_mirrors_a_plant_with_negative_gain() {
        let pos = Fopdt::new(1.0646, 0.084, 0.056).unwrap();
        let neg = Fopdt::new(-1.0646, 0.084, 0.056).unwrap();
        let spec = FastestSpec::default();
        let (g, info) = fastest(&pos, &spec).unwrap();
        let (gn, infon) = fastest(&neg, &spec).unwrap();
        // Bit for bit: the search ran on the same numbers.
        assert_eq!(gn.kp().to_bits(), (-g.kp()).to_bits());
        assert_eq!(gn.ki().to_bits(), (-g.ki()).to_bits());
        assert_eq!(
            infon.search_settling_time_s.to_bits(),
            info.search_settling_time_s.to_bits()
        );
        assert_eq!(
            infon.search_box[0].map(f64::to_bits),
            [-info.search_box[0][1], -info.search_box[0][0]].map(f64::to_bits)
        );
        // Independent check: the negated gains settle the k < 0 plant without overshoot.
        let s = converged(&neg, &gn);
        assert!(s.overshoot_pct <= OVERSHOOT_SLACK_PP, "{s:?}");
        assert!(s.settling_time_s.is_some(), "{s:?}");
        // A box in k < 0 is mirrored too, and reported in the caller's terms.
        let b = PlantBox::relative(&neg, 0.05, 0.1, 0.1).unwrap();
        let robust = FastestSpec {
            uncertainty: Some(b),
            ..spec
        };
        let (gr, ir) = fastest(&neg, &robust).unwrap();
        assert!(gr.kp() < 0.0 && gr.ki() < 0.0);
        let v = ir.box_verification.unwrap();
        assert_eq!(v.plant_box, b);
        assert!(v.worst_plant.k < 0.0);
    }

    #[test]
    fn an_infeasible_settling_band_is_blamed_on_the_band() {
        let spec = FastestSpec {
            settling_band: 1e-9,
            ..FastestSpec::default()
        };
        match fastest(&Fopdt::seed_right(), &spec) {
            Err(TuningError::Infeasible { constraint, detail }) => {
                assert_eq!(constraint, "settling_band", "{detail}");
                assert!(detail.contains("1e-9"), "{detail}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn impossible_constraints_are_named() {
        let spec = FastestSpec {
            max_ms: Some(1.01),
            ..FastestSpec::default()
        };
        match fastest(&Fopdt::seed_right(), &spec) {
            Err(TuningError::Infeasible { constraint, .. }) => assert_eq!(constraint, "max_ms"),
            other => panic!("{other:?}"),
        }
        let bad = FastestSpec {
            max_overshoot_pct: -1.0,
            ..FastestSpec::default()
        };
        assert!(matches!(
            fastest(&Fopdt::seed_right(), &bad),
            Err(TuningError::BadParameter { .. })
        ));
    }

    #[test]
    fn a_stop_flag_never_set_changes_nothing_and_a_set_one_cancels() {
        let p = Fopdt::seed_left();
        let spec = FastestSpec::default();
        let (g, info) = fastest(&p, &spec).unwrap();
        let (g2, info2) = fastest_until(&p, &spec, &AtomicBool::new(false)).unwrap();
        assert_eq!(g.kp().to_bits(), g2.kp().to_bits());
        assert_eq!(g.ki().to_bits(), g2.ki().to_bits());
        assert_eq!(info, info2);
        // Set before the call: no evaluation result is trusted, nominal or robust, and an
        // infeasible problem is reported as cancelled, not as infeasible.
        let robust = FastestSpec {
            uncertainty: Some(PlantBox::relative(&p, 0.1, 0.2, 0.2).unwrap()),
            ..spec
        };
        let impossible = FastestSpec {
            max_ms: Some(1.01),
            ..spec
        };
        for s in [spec, robust, impossible] {
            match fastest_until(&p, &s, &AtomicBool::new(true)) {
                Err(TuningError::Cancelled { what }) => assert_eq!(what, "the fastest search"),
                other => panic!("{other:?}"),
            }
        }
        // Set while the (robust, hundreds of evaluations) search runs.
        let stop = AtomicBool::new(false);
        let r = std::thread::scope(|sc| {
            sc.spawn(|| {
                std::thread::sleep(std::time::Duration::from_millis(20));
                stop.store(true, Ordering::Relaxed);
            });
            fastest_until(&p, &robust, &stop)
        });
        assert!(matches!(r, Err(TuningError::Cancelled { .. })), "{r:?}");
    }
}
