//! D-partition stability regions of the PI loop in the (Kp, Ki) plane, for decay levels σ.
//!
//! Substituting `s = −σ + jω` into `Δ(s) = T s² + s + k e^{−hs}(Kp s + Ki) = 0` (Neimark's
//! D-partition; sigma-stability as in the paper's refs. [4, 5, 12, 13]):
//!
//! * real-root boundary (`ω = 0`): `Ki = σ Kp + c(σ)`, `c(σ) = W(−σ)`;
//! * complex-root boundary (`ω > 0`): with `W(s) = −(T s² + s) e^{hs} / k`,
//!   `Kp(ω) = Im W(s)/ω`, `Ki(ω) = Re W(s) + σ Kp(ω)`.
//!
//! The arc between two consecutive crossings of the real-root line closes a D-partition cell.
//! The σ-stable region (all roots with `Re s < −σ`) is the cell whose interior point passes an
//! argument-principle root count; it is selected by that check, never assumed.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use tandem_pi::PiGains;
use tandem_plant::Fopdt;

use crate::closed_loop::is_sigma_stable;
use crate::TuningError;

/// Sampling of the boundary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionOptions {
    /// Points on the complex-root arc of the polygon.
    pub arc_points: usize,
    /// How many D-partition cells to try before concluding the region is empty.
    pub max_cells: usize,
}

impl Default for RegionOptions {
    fn default() -> Self {
        Self {
            arc_points: 240,
            max_cells: 6,
        }
    }
}

/// Plant gains `|k|` \[(rad/s)/V\] for which regions are computed, `[1e-100, 1e100]`: the
/// region's gains scale as `1/k` and its area as `1/k²`, which leaves the range of `f64`
/// beyond (at `k = 1e200` every level read as empty).
pub const K_RANGE: [f64; 2] = [1e-100, 1e100];

/// The σ-stable set of PI gains: every `(Kp, Ki)` inside gives closed-loop roots with
/// `Re s < −σ`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StabilityRegion {
    /// Decay level σ \[1/s\].
    pub sigma: f64,
    /// Boundary vertices `[Kp, Ki]`: the complex-root arc, closed by the real-root line.
    pub polygon: Vec<[f64; 2]>,
    /// Real-root boundary `Ki = slope Kp + intercept`.
    pub real_boundary: [f64; 2],
    /// Arc parameter range `[ω_start, ω_end]` \[rad/s\].
    pub omega_range: [f64; 2],
    /// A point inside, checked σ-stable by a root count.
    pub interior_point: [f64; 2],
    /// Area in the (Kp, Ki) plane \[V²/(rad²/s)\].
    pub area: f64,
    /// Which D-partition cell passed the check (0 = the arc starting at ω = 0).
    pub cell: usize,
}

impl StabilityRegion {
    /// `true` when `(kp, ki)` lies inside the polygon (even–odd rule).
    #[must_use]
    pub fn contains(&self, kp: f64, ki: f64) -> bool {
        let p = &self.polygon;
        let mut inside = false;
        let mut j = p.len() - 1;
        for i in 0..p.len() {
            let (a, b) = (p[i], p[j]);
            if (a[1] > ki) != (b[1] > ki) && kp < (b[0] - a[0]) * (ki - a[1]) / (b[1] - a[1]) + a[0]
            {
                inside = !inside;
            }
            j = i;
        }
        inside
    }

    /// Euclidean distance from `(kp, ki)` to the boundary.
    #[must_use]
    pub fn distance_to_boundary(&self, kp: f64, ki: f64) -> f64 {
        let p = &self.polygon;
        (0..p.len())
            .map(|i| seg_dist([kp, ki], p[i], p[(i + 1) % p.len()]))
            .fold(f64::INFINITY, f64::min)
    }

    /// Centroid of the polygon.
    #[must_use]
    pub fn centroid(&self) -> [f64; 2] {
        let p = &self.polygon;
        let (mut cx, mut cy, mut a2) = (0.0, 0.0, 0.0);
        for i in 0..p.len() {
            let (u, v) = (p[i], p[(i + 1) % p.len()]);
            let cr = u[0] * v[1] - v[0] * u[1];
            a2 += cr;
            cx += (u[0] + v[0]) * cr;
            cy += (u[1] + v[1]) * cr;
        }
        [cx / (3.0 * a2), cy / (3.0 * a2)]
    }
}

fn seg_dist(q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((q[0] - a[0] - t * dx).powi(2) + (q[1] - a[1] - t * dy).powi(2)).sqrt()
}

/// `W(s) = −(T s² + s) e^{hs} / k`.
fn w(plant: &Fopdt, s: Complex64) -> Complex64 {
    -(plant.t() * s * s + s) * (plant.h() * s).exp() / plant.k()
}

/// Boundary point `(Kp(ω), Ki(ω))` of the complex-root curve for level σ (analytic limit at 0).
fn arc_point(plant: &Fopdt, sigma: f64, omega: f64) -> [f64; 2] {
    let s0 = Complex64::new(-sigma, 0.0);
    let kp = if omega == 0.0 {
        // lim Im W(−σ + jω)/ω = W'(−σ).
        let (h, t) = (plant.h(), plant.t());
        (-((2.0 * t * s0 + 1.0) + h * (t * s0 * s0 + s0)) * (h * s0).exp() / plant.k()).re
    } else {
        w(plant, Complex64::new(-sigma, omega)).im / omega
    };
    let re = w(plant, Complex64::new(-sigma, omega)).re;
    [kp, re + sigma * kp]
}

/// Crossings `ω > 0` of the complex-root curve with the real-root line, increasing.
fn crossings(plant: &Fopdt, sigma: f64, c: f64, max: usize) -> Vec<f64> {
    let h = plant.h();
    let g = |om: f64| w(plant, Complex64::new(-sigma, om)).re - c;
    let dw = std::f64::consts::PI / (32.0 * h);
    let mut out = Vec::new();
    let mut a = dw * 1e-3;
    let mut ga = g(a);
    let mut i = 1usize;
    while out.len() < max && i < 32 * 2 * (max + 2) * 4 {
        let b = i as f64 * dw;
        let gb = g(b);
        if ga.signum() != gb.signum() && gb != 0.0 {
            let (mut lo, mut hi, mut glo) = (a, b, ga);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                let gm = g(mid);
                if gm.signum() == glo.signum() {
                    lo = mid;
                    glo = gm;
                } else {
                    hi = mid;
                }
                if hi - lo <= 1e-15 * hi {
                    break;
                }
            }
            out.push(0.5 * (lo + hi));
        }
        a = b;
        ga = gb;
        i += 1;
    }
    out
}

/// The σ-stable region of PI gains for `plant`, or `None` when no PI controller achieves decay
/// rate σ (σ above the PI-sigma optimum σ*).
///
/// Errors: `h = 0` (the region is unbounded), σ negative or not finite.
pub fn stability_region_with(
    plant: &Fopdt,
    sigma: f64,
    opts: &RegionOptions,
) -> Result<Option<StabilityRegion>, TuningError> {
    let k = plant.k().abs();
    if !(K_RANGE[0]..=K_RANGE[1]).contains(&k) {
        return Err(TuningError::BadParameter {
            name: "k",
            value: plant.k(),
            accepted: "1e-100 <= |k| <= 1e100 for a stability region (its area scales as \
                       1/k^2 and leaves the range of f64 beyond)",
        });
    }
    if !(sigma.is_finite() && sigma >= 0.0) {
        return Err(TuningError::BadParameter {
            name: "sigma",
            value: sigma,
            accepted: "a finite decay level >= 0 (1/s)",
        });
    }
    if plant.h() <= 0.0 {
        return Err(TuningError::NeedsDelay {
            method: "region",
            why: "without delay the stability region is unbounded",
        });
    }
    let c = w(plant, Complex64::new(-sigma, 0.0)).re;
    let cross = crossings(plant, sigma, c, opts.max_cells);
    let mut start = 0.0;
    for (cell, &end) in cross.iter().enumerate() {
        let n = opts.arc_points.max(8);
        let polygon: Vec<[f64; 2]> = (0..=n)
            .map(|i| arc_point(plant, sigma, start + (end - start) * i as f64 / n as f64))
            .collect();
        let area = shoelace(&polygon);
        if area > 0.0 {
            let mut region = StabilityRegion {
                sigma,
                polygon,
                real_boundary: [sigma, c],
                omega_range: [start, end],
                interior_point: [0.0, 0.0],
                area,
                cell,
            };
            if let Some(p) = interior_point(&region) {
                if is_sigma_stable(plant, &PiGains::new(p[0], p[1])?, sigma)? {
                    region.interior_point = p;
                    return Ok(Some(region));
                }
            }
        }
        start = end;
    }
    Ok(None)
}

/// [`stability_region_with`] with default sampling.
pub fn stability_region(plant: &Fopdt, sigma: f64) -> Result<Option<StabilityRegion>, TuningError> {
    stability_region_with(plant, sigma, &RegionOptions::default())
}

/// A point strictly inside the cell: the middle of the vertical chord (constant Kp) from the
/// arc point farthest above or below the real-root line, else the centroid; each candidate
/// must pass the polygon test. Vertical, because Kp and Ki scales differ by orders of magnitude
/// and a perpendicular foot can land outside a thin cell.
fn interior_point(r: &StabilityRegion) -> Option<[f64; 2]> {
    let [slope, c] = r.real_boundary;
    let vdist = |p: &[f64; 2]| p[1] - slope * p[0] - c;
    let far = r
        .polygon
        .iter()
        .copied()
        .max_by(|a, b| vdist(a).abs().total_cmp(&vdist(b).abs()))?;
    let chord = [far[0], far[1] - 0.5 * vdist(&far)];
    [chord, r.centroid()]
        .into_iter()
        .find(|p| r.contains(p[0], p[1]))
}

fn shoelace(p: &[[f64; 2]]) -> f64 {
    let mut a = 0.0;
    for i in 0..p.len() {
        let (u, v) = (p[i], p[(i + 1) % p.len()]);
        a += u[0] * v[1] - v[0] * u[1];
    }
    0.5 * a.abs()
}

/// The largest σ for which the σ-stable region is non-empty, by bisection on
/// [`stability_region`] to relative tolerance `rel_tol`: the D-partition route to the
/// PI-sigma optimum σ*, independent of the triple-root formula.
pub fn largest_feasible_sigma(plant: &Fopdt, rel_tol: f64) -> Result<Option<f64>, TuningError> {
    if stability_region(plant, 0.0)?.is_none() {
        return Ok(None);
    }
    let opts = RegionOptions {
        arc_points: 64,
        max_cells: 4,
    };
    let mut lo = 0.0;
    let mut hi = 1.0 / plant.h();
    while stability_region_with(plant, hi, &opts)?.is_some() {
        lo = hi;
        hi *= 2.0;
        if hi > 1e6 / plant.h() {
            return Ok(None);
        }
    }
    while hi - lo > rel_tol * hi {
        let mid = 0.5 * (lo + hi);
        if stability_region_with(plant, mid, &opts)?.is_some() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Some(0.5 * (lo + hi)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn region_refuses_a_gain_outside_its_range_and_serves_its_ends() {
        for k in [1e200, -1e200, 1e-200, 1e101] {
            let p = Fopdt::new(k, 0.084, 0.056).unwrap();
            match stability_region(&p, 0.0) {
                Err(e @ TuningError::BadParameter { name: "k", .. }) => {
                    let m = e.to_string();
                    assert!(m.contains("1e-100 <= |k| <= 1e100"), "{m}");
                    assert!(m.len() < 200, "{m}");
                }
                other => panic!("k = {k}: {other:?}"),
            }
        }
        // The ends of the range give regions, scaled as 1/k.
        for k in [1e100, -1e100, 1e-100] {
            let p = Fopdt::new(k, 0.084, 0.056).unwrap();
            let r = stability_region(&p, 0.0).unwrap().unwrap();
            assert!(r.area > 0.0, "k = {k}");
            assert!(
                (r.polygon[0][0] + 1.0 / k).abs() < 1e-12 / k.abs(),
                "k = {k}"
            );
        }
    }
    use crate::rules::pi_sigma;

    #[test]
    fn sigma_zero_region_of_seed_right_matches_known_boundary() {
        // For σ = 0: Ki = 0 line and the arc Kp = (Tω sin ωh − cos ωh)/k,
        // Ki = ω (Tω cos ωh + sin ωh)/k, from Kp = −1/k at ω = 0.
        let p = Fopdt::seed_right();
        let r = stability_region(&p, 0.0).unwrap().unwrap();
        assert_eq!(r.cell, 0);
        assert!((r.polygon[0][0] + 1.0 / p.k()).abs() < 1e-12);
        let (k, h, t) = (p.k(), p.h(), p.t());
        for (i, q) in r.polygon.iter().enumerate().skip(1) {
            let om = r.omega_range[1] * i as f64 / (r.polygon.len() - 1) as f64;
            let kp = (t * om * (om * h).sin() - (om * h).cos()) / k;
            let ki = om * (t * om * (om * h).cos() + (om * h).sin()) / k;
            assert!((q[0] - kp).abs() < 1e-10 && (q[1] - ki).abs() < 1e-9);
        }
    }

    #[test]
    fn points_inside_are_stable_and_outside_are_not() {
        let p = Fopdt::seed_left();
        for &sigma in &[0.0, 5.0, 10.0] {
            let r = stability_region(&p, sigma).unwrap().unwrap();
            let c = r.centroid();
            let (xs, ys) = (
                r.polygon.iter().map(|q| q[0]),
                r.polygon.iter().map(|q| q[1]),
            );
            let (x0, x1) = xs.fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
            let (y0, y1) = ys.fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(y), b.max(y)));
            let mut checked = 0;
            for i in 0..9 {
                for j in 0..9 {
                    let kp = x0 + (x1 - x0) * (i as f64 - 1.0) / 6.0;
                    let ki = y0 + (y1 - y0) * (j as f64 - 1.0) / 6.0;
                    let g = PiGains::new(kp, ki).unwrap();
                    if r.distance_to_boundary(kp, ki) < 1e-3 * (x1 - x0) {
                        continue;
                    }
                    assert_eq!(
                        r.contains(kp, ki),
                        is_sigma_stable(&p, &g, sigma).unwrap(),
                        "σ={sigma} ({kp},{ki})"
                    );
                    checked += 1;
                }
            }
            assert!(checked > 60);
            assert!(r.contains(c[0], c[1]));
        }
    }

    #[test]
    fn d_partition_reaches_the_sigma_design() {
        // Independent route to σ*: bisection on non-emptiness of the region.
        for p in [Fopdt::seed_right(), Fopdt::seed_left()] {
            let d = pi_sigma(&p).unwrap();
            let smax = largest_feasible_sigma(&p, 1e-6).unwrap().unwrap();
            assert!(
                (smax - d.sigma_star).abs() < 1e-4 * d.sigma_star,
                "{smax} vs {}",
                d.sigma_star
            );
            // The region shrinks onto (Kp, Ki).
            let r0 = stability_region(&p, 0.0).unwrap().unwrap();
            let r = stability_region(&p, 0.999 * d.sigma_star).unwrap().unwrap();
            let c = r.centroid();
            let size = r0.area.sqrt();
            assert!(
                ((c[0] - d.gains().kp()).powi(2) + (c[1] - d.gains().ki()).powi(2)).sqrt()
                    < 0.01 * size
            );
            assert!(r.area < 1e-4 * r0.area);
            assert!(stability_region(&p, 1.001 * d.sigma_star)
                .unwrap()
                .is_none());
        }
    }

    #[test]
    fn refuses_bad_input() {
        assert!(stability_region(&Fopdt::seed_right(), -1.0).is_err());
        assert!(stability_region(&Fopdt::seed_right(), f64::NAN).is_err());
        assert!(stability_region(&Fopdt::new(1.0, 0.0, 1.0).unwrap(), 0.0).is_err());
    }
}
