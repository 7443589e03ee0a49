//! Frequency-domain robustness of `L(jω) = C(jω) G(jω) = (Kp + Ki/(jω)) k e^{−jωh}/(1 + jωT)`.
//!
//! The phase is unwrapped analytically,
//! `φ(ω) = atan2(k Kp ω, k Ki) − π/2 − ω h − atan(ω T)`,
//! so crossovers are found by bracketing on a logarithmic grid and bisection, never by
//! wrapping angles.
//!
//! * gain margin `GM = 1/|L(jω_pc)|` at phase crossovers `φ(ω_pc) = −π (mod 2π)`; the smallest
//!   over all crossovers is reported;
//! * phase margin `PM = 180° + φ(ω_gc)` (wrapped to (−180°, 180°]) at gain crossovers
//!   `|L(jω_gc)| = 1`, smallest reported;
//! * delay margin `DM = ((φ(ω_gc) + π) mod 2π)/ω_gc`, the smallest extra dead time that puts a
//!   closed-loop root on the imaginary axis;
//! * maximum sensitivity `Ms = max_ω |1/(1 + L(jω))|` (grid, then golden-section refinement).

use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use tandem_pi::PiGains;
use tandem_plant::Fopdt;

use crate::TuningError;

/// Classical margins of one loop. `None` where the crossover does not exist.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    /// Gain margin (factor) at the worst phase crossover.
    pub gain_margin: Option<f64>,
    /// Gain margin in dB, `20 log10 GM`.
    pub gain_margin_db: Option<f64>,
    /// Phase-crossover frequency \[rad/s\].
    pub phase_crossover_rad_s: Option<f64>,
    /// Phase margin \[deg\] at the worst gain crossover.
    pub phase_margin_deg: Option<f64>,
    /// Gain-crossover frequency \[rad/s\].
    pub gain_crossover_rad_s: Option<f64>,
    /// Delay margin \[s\].
    pub delay_margin_s: Option<f64>,
    /// Maximum sensitivity `Ms`.
    pub ms: f64,
    /// Frequency of the sensitivity peak \[rad/s\].
    pub ms_frequency_rad_s: f64,
}

struct Loop {
    a: f64, // k Kp
    b: f64, // k Ki
    h: f64,
    t: f64,
}

impl Loop {
    fn value(&self, w: f64) -> Complex64 {
        let c = Complex64::new(self.a, -self.b / w);
        c * Complex64::from_polar(1.0, -w * self.h) / Complex64::new(1.0, w * self.t)
    }
    fn mag(&self, w: f64) -> f64 {
        (self.a * self.a + (self.b / w).powi(2)).sqrt() / (1.0 + (w * self.t).powi(2)).sqrt()
    }
    fn phase(&self, w: f64) -> f64 {
        (self.a * w).atan2(self.b) - 0.5 * PI - w * self.h - (w * self.t).atan()
    }
}

fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let flo = f(lo);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if (f(mid) > 0.0) == (flo > 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-14 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Margins of the loop `plant` + PI `gains` (any plant: for an open-loop unstable plant the
/// numbers are computed the same way but Nyquist's criterion, not the margins, decides
/// stability).
pub fn margins(plant: &Fopdt, gains: &PiGains) -> Result<Margins, TuningError> {
    let l = Loop {
        a: plant.k() * gains.kp(),
        b: plant.k() * gains.ki(),
        h: plant.h(),
        t: plant.t(),
    };
    let tau = plant.h() + plant.t().abs();
    let (w0, w1) = (1e-4 / tau, 1e4 / tau);
    let n = 6000;
    let grid: Vec<f64> = (0..=n)
        .map(|i| w0 * (w1 / w0).powf(i as f64 / n as f64))
        .collect();

    // Gain crossovers: log|L| changes sign.
    let lm = |w: f64| l.mag(w).ln();
    let mut pm: Option<(f64, f64)> = None; // (pm_deg, w)
    let mut dm: Option<f64> = None;
    for p in grid.windows(2) {
        if (lm(p[0]) > 0.0) != (lm(p[1]) > 0.0) {
            let wc = bisect(lm, p[0], p[1]);
            let ph = l.phase(wc);
            let pm_rad = (ph + PI).rem_euclid(2.0 * PI);
            let pm_wrapped = if pm_rad > PI {
                pm_rad - 2.0 * PI
            } else {
                pm_rad
            };
            let pmd = pm_wrapped.to_degrees();
            if pm.is_none_or(|(old, _)| pmd < old) {
                pm = Some((pmd, wc));
            }
            let d = pm_rad / wc;
            if dm.is_none_or(|old| d < old) {
                dm = Some(d);
            }
        }
    }
    // Phase crossovers: (φ + π)/(2π) crosses an integer.
    let q = |w: f64| (l.phase(w) + PI) / (2.0 * PI);
    let mut gm: Option<(f64, f64)> = None;
    for p in grid.windows(2) {
        let (qa, qb) = (q(p[0]), q(p[1]));
        // Integer parts as integers: a crossing is a change of the winding index.
        let (fa, fb) = (qa.floor() as i64, qb.floor() as i64);
        if fa != fb {
            let target = fa.max(fb) as f64;
            let wc = bisect(|w| q(w) - target, p[0], p[1]);
            let g = 1.0 / l.mag(wc);
            if gm.is_none_or(|(old, _)| g < old) {
                gm = Some((g, wc));
            }
        }
    }
    // Sensitivity peak.
    let s_mag = |w: f64| 1.0 / (1.0 + l.value(w)).norm();
    let (mut best, mut ib) = (0.0, 0);
    for (i, &w) in grid.iter().enumerate() {
        let v = s_mag(w);
        if v > best {
            best = v;
            ib = i;
        }
    }
    let (mut a, mut b) = (grid[ib.saturating_sub(1)], grid[(ib + 1).min(n)]);
    let gr = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..100 {
        let c = b - gr * (b - a);
        let d = a + gr * (b - a);
        if s_mag(c) > s_mag(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let wms = 0.5 * (a + b);
    let ms = s_mag(wms).max(best);
    Ok(Margins {
        gain_margin: gm.map(|g| g.0),
        gain_margin_db: gm.map(|g| 20.0 * g.0.log10()),
        phase_crossover_rad_s: gm.map(|g| g.1),
        phase_margin_deg: pm.map(|p| p.0),
        gain_crossover_rad_s: pm.map(|p| p.1),
        delay_margin_s: dm,
        ms,
        ms_frequency_rad_s: wms,
    })
}

/// Coarse grid points per decade of [`max_sensitivity`].
const PEAK_GRID_PER_DECADE: usize = 40;
/// Coarse local maxima of `|S|` refined by [`max_sensitivity`].
const PEAK_REFINED: usize = 3;

/// The maximum sensitivity `Ms = max_ω |1/(1 + L(jω))|` and its frequency \[rad/s\], the
/// `ms` and `ms_frequency_rad_s` of [`margins`] at a small fraction of its cost (no
/// crossovers): a coarse logarithmic grid (40 points per decade over the same eight decades)
/// whose largest local maxima are each refined by golden-section search over their two grid
/// cells, so a peak narrower than the coarse spacing is still found (a sharp peak between two
/// samples makes one of them a local maximum). For searches that test `Ms` at many gain
/// pairs; it agrees with [`margins`] to about 1e-9 relative. Not finite when the loop passes
/// through −1 (treat `NaN` as failing a limit).
pub fn max_sensitivity(plant: &Fopdt, gains: &PiGains) -> Result<(f64, f64), TuningError> {
    let l = Loop {
        a: plant.k() * gains.kp(),
        b: plant.k() * gains.ki(),
        h: plant.h(),
        t: plant.t(),
    };
    let tau = plant.h() + plant.t().abs();
    // |S|² = |1 + jωT|² / |(1 + jωT) + (a − j b/ω) e^{−jωh}|², in real arithmetic.
    let s_mag = |w: f64| {
        let (sn, cs) = (w * l.h).sin_cos();
        let bw = l.b / w;
        let re = 1.0 + l.a * cs - bw * sn;
        let im = w * l.t - l.a * sn - bw * cs;
        ((1.0 + (w * l.t).powi(2)) / (re * re + im * im)).sqrt()
    };
    let n = 8 * PEAK_GRID_PER_DECADE;
    let ratio = 10f64.powf(1.0 / PEAK_GRID_PER_DECADE as f64);
    let w0 = 1e-4 / tau;
    let mut grid = Vec::with_capacity(n + 1);
    let mut w = w0;
    for _ in 0..=n {
        grid.push((w, s_mag(w)));
        w *= ratio;
    }
    // Local maxima of the coarse samples (ends included), largest first.
    let mut peaks: Vec<usize> = (0..=n)
        .filter(|&i| {
            let v = grid[i].1;
            (i == 0 || v >= grid[i - 1].1) && (i == n || v >= grid[i + 1].1)
        })
        .collect();
    peaks.sort_by(|&i, &j| grid[j].1.total_cmp(&grid[i].1));
    peaks.truncate(PEAK_REFINED);
    let (mut best, mut wbest) = (0.0, w0);
    for (w, v) in &grid {
        if *v > best {
            best = *v;
            wbest = *w;
        }
    }
    let gr = 0.5 * (5f64.sqrt() - 1.0);
    for i in peaks {
        let (mut a, mut b) = (grid[i.saturating_sub(1)].0, grid[(i + 1).min(n)].0);
        let mut c = b - gr * (b - a);
        let mut d = a + gr * (b - a);
        let (mut fc, mut fd) = (s_mag(c), s_mag(d));
        for _ in 0..80 {
            if fc > fd {
                b = d;
                d = c;
                fd = fc;
                c = b - gr * (b - a);
                fc = s_mag(c);
            } else {
                a = c;
                c = d;
                fc = fd;
                d = a + gr * (b - a);
                fd = s_mag(d);
            }
            if b - a <= 1e-10 * b {
                break;
            }
        }
        let wm = 0.5 * (a + b);
        let v = s_mag(wm);
        if v > best {
            best = v;
            wbest = wm;
        }
    }
    Ok((best, wbest))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::closed_loop_spectrum;
    use crate::rules::{haalman, pi_sigma};

    #[test]
    fn haalman_margins_have_closed_form() {
        // Haalman cancels the plant pole: L = 2 e^{−hs}/(3hs). |L| = 1 at ω = 2/(3h),
        // PM = π/2 − 2/3 rad, phase crossover ω = π/(2h), GM = 3π/4.
        let p = Fopdt::seed_right();
        let m = margins(&p, &haalman(&p).unwrap()).unwrap();
        let h = p.h();
        assert!((m.gain_crossover_rad_s.unwrap() - 2.0 / (3.0 * h)).abs() < 1e-9);
        assert!((m.phase_margin_deg.unwrap() - (PI / 2.0 - 2.0 / 3.0).to_degrees()).abs() < 1e-8);
        assert!((m.phase_crossover_rad_s.unwrap() - PI / (2.0 * h)).abs() < 1e-8);
        assert!((m.gain_margin.unwrap() - 0.75 * PI).abs() < 1e-9);
        assert!((m.delay_margin_s.unwrap() - (PI / 2.0 - 2.0 / 3.0) * 1.5 * h).abs() < 1e-10);
    }

    #[test]
    fn margins_agree_with_the_root_finder() {
        // Independent route: multiplying k by GM, or adding DM of dead time, must put a
        // closed-loop root on the imaginary axis at the crossover frequency.
        for p in [Fopdt::seed_right(), Fopdt::seed_left()] {
            let g = pi_sigma(&p).unwrap().gains();
            let m = margins(&p, &g).unwrap();
            let pk = Fopdt::new(p.k() * m.gain_margin.unwrap(), p.h(), p.t()).unwrap();
            let sp = closed_loop_spectrum(&pk, &g, None).unwrap();
            let r = sp.roots[0];
            assert!(r.re.abs() < 1e-7, "{r:?}");
            assert!((r.im.abs() - m.phase_crossover_rad_s.unwrap()).abs() < 1e-6);
            let ph = Fopdt::new(p.k(), p.h() + m.delay_margin_s.unwrap(), p.t()).unwrap();
            let sp = closed_loop_spectrum(&ph, &g, None).unwrap();
            let r = sp.roots[0];
            assert!(r.re.abs() < 1e-7, "{r:?}");
            assert!((r.im.abs() - m.gain_crossover_rad_s.unwrap()).abs() < 1e-6);
            assert!(m.ms > 1.0 && m.ms < 3.0);
        }
    }

    #[test]
    fn max_sensitivity_agrees_with_margins() {
        // Gains over the sigma = 0 region of both seeds and a lag-free-ish plant: the fast peak
        // equals the full margins' Ms (never below it by more than rounding).
        let plants = [
            Fopdt::seed_right(),
            Fopdt::seed_left(),
            Fopdt::new(2.0, 0.01, 1.0).unwrap(),
            Fopdt::new(-1.0646, 0.084, 0.056).unwrap(),
        ];
        let mut n = 0;
        for p in plants {
            let Some(r) = crate::region::stability_region(&p, 0.0).unwrap() else {
                continue;
            };
            let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
            for q in &r.polygon {
                for i in 0..2 {
                    lo[i] = lo[i].min(q[i]);
                    hi[i] = hi[i].max(q[i]);
                }
            }
            for i in 0..12 {
                for j in 0..12 {
                    let kp = lo[0] + (hi[0] - lo[0]) * (i as f64 + 0.5) / 12.0;
                    let ki = lo[1] + (hi[1] - lo[1]) * (j as f64 + 0.5) / 12.0;
                    if !r.contains(kp, ki) {
                        continue;
                    }
                    let Ok(g) = PiGains::new(kp, ki) else {
                        continue;
                    };
                    let exact = margins(&p, &g).unwrap().ms;
                    let (fast, _) = max_sensitivity(&p, &g).unwrap();
                    assert!(
                        (fast - exact).abs() <= 1e-9 * exact,
                        "{p:?} kp {kp} ki {ki}: fast {fast} exact {exact}"
                    );
                    n += 1;
                }
            }
        }
        assert!(n > 100, "{n}");
    }
}
