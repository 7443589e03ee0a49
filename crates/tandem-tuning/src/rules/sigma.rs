//! PI-sigma: the PI controller with the largest closed-loop exponential decay rate.
//!
//! The closed loop `Δ(s) = T s² + s + k e^{−hs} (Kp s + Ki)` decays fastest when `Δ` has a real
//! root `s0` of multiplicity three that is dominant (multiplicity-induced dominancy; see
//! Boussaada, Niculescu et al., *IEEE TAC* 67(5), 2022, doi:10.1109/TAC.2021.3081295, and the
//! design formula cited as [21] by the paper). With `Q(s) = e^{hs} Δ(s)`:
//!
//! * `Q''(s0) = 0` ⇔ `h² T s0² + h (4T + h) s0 + 2 (T + h) = 0`, so
//!   `s0 = (−(4T+h) ± √(8T² + h²)) / (2hT)`;
//! * `Q'(s0) = 0` ⇒ `Kp = −e^{h s0} (hT s0² + (h + 2T) s0 + 1) / k`;
//! * `Q(s0) = 0` ⇒ `Ki = −(e^{h s0} (T s0² + s0) + k Kp s0) / k`.
//!
//! The formula alone is not trusted: every design is checked with the root finder (root of
//! multiplicity 3 at `s0`, verified-complete spectrum, nothing to its right).

use serde::{Deserialize, Serialize};
use tandem_pi::PiGains;
use tandem_plant::Fopdt;

use crate::closed_loop::closed_loop_spectrum;
use crate::TuningError;

/// A verified PI-sigma design.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SigmaDesign {
    /// The gains, serialised as `kp` \[V/(rad/s)\] and `ki` \[V/rad\].
    #[serde(flatten)]
    gains: PiGains,
    /// The triple root `s0` \[1/s\].
    pub s0: f64,
    /// Maximal decay rate `σ* = −s0` \[1/s\].
    pub sigma_star: f64,
    /// Which root of the quadratic was used: `"+"` or `"−"` in `(−(4T+h) ± √(8T²+h²))/(2hT)`.
    pub branch: Branch,
    /// Multiplicity of the rightmost root found numerically (3 when the design is right).
    pub numerical_multiplicity: usize,
    /// `|Re(s0) − Re(root found)|` \[1/s\].
    pub root_error: f64,
    /// Real part of the next root to the left, `None` if none lies in the search region \[1/s\].
    pub next_root_re: Option<f64>,
    /// Left edge of the region searched for the dominance check, `s0 − 2/h` \[1/s\].
    pub search_re_min: f64,
}

/// A root of the quadratic `Q''(s) = 0` whose solution is the triple root.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Branch {
    /// `(−(4T+h) + √(8T²+h²))/(2hT)`, the one a stable plant uses.
    #[serde(rename = "+")]
    Plus,
    /// `(−(4T+h) − √(8T²+h²))/(2hT)`, tried for unstable plants.
    #[serde(rename = "−")]
    Minus,
}

impl std::fmt::Display for Branch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Plus => "+",
            Self::Minus => "−",
        })
    }
}

impl SigmaDesign {
    /// The gains.
    #[must_use]
    pub fn gains(&self) -> PiGains {
        self.gains
    }
}

/// The two roots of `h² T s² + h (4T + h) s + 2 (T + h) = 0` (`Q''(s) = 0`), `+` branch first.
#[must_use]
pub fn triple_root_candidates(plant: &Fopdt) -> [f64; 2] {
    let (h, t) = (plant.h(), plant.t());
    let d = (8.0 * t * t + h * h).sqrt();
    [
        (-(4.0 * t + h) + d) / (2.0 * h * t),
        (-(4.0 * t + h) - d) / (2.0 * h * t),
    ]
}

/// Gains that put a double root (`Q = Q' = 0`) at the real point `s0`.
#[must_use]
pub fn gains_for_double_root(plant: &Fopdt, s0: f64) -> (f64, f64) {
    let (k, h, t) = (plant.k(), plant.h(), plant.t());
    let e = (h * s0).exp();
    let kp = -e * (h * t * s0 * s0 + (h + 2.0 * t) * s0 + 1.0) / k;
    let ki = -(e * (t * s0 * s0 + s0) + k * kp * s0) / k;
    (kp, ki)
}

/// The PI-sigma design for `plant`, verified numerically.
///
/// Errors: `h = 0` (the decay rate is unbounded, no finite maximum); no candidate passes the
/// dominance check (e.g. an unstable plant with too large `h/|T|`).
pub fn pi_sigma(plant: &Fopdt) -> Result<SigmaDesign, TuningError> {
    if plant.h() <= 0.0 {
        return Err(TuningError::NeedsDelay {
            method: "sigma",
            why: "without delay the decay rate grows without bound as the gains grow, so there \
                  is no finite maximum",
        });
    }
    let h = plant.h();
    let branches = if plant.is_unstable() {
        &[0usize, 1][..]
    } else {
        &[0usize][..]
    };
    let cands = triple_root_candidates(plant);
    let mut why = Vec::new();
    for &b in branches {
        let s0 = cands[b];
        let branch = if b == 0 { Branch::Plus } else { Branch::Minus };
        if !s0.is_finite() || s0 >= 0.0 {
            why.push(format!(
                "branch {branch}: s0 = {s0:.6} is not in the left half-plane"
            ));
            continue;
        }
        let (kp, ki) = gains_for_double_root(plant, s0);
        if !(kp.is_finite() && ki.is_finite()) {
            why.push(format!("branch {branch}: gains are not finite"));
            continue;
        }
        let gains = PiGains::new(kp, ki)?;
        let re_min = s0 - 2.0 / h;
        let sp = closed_loop_spectrum(plant, &gains, Some(re_min))?;
        let Some(first) = sp.roots.first() else {
            why.push(format!("branch {branch}: no root found near s0 = {s0:.6}"));
            continue;
        };
        let tol = 1e-6 * (s0.abs() + 1.0 / h);
        let dominant = sp.is_verified()
            && first.multiplicity == 3
            && (first.re - s0).abs() < tol
            && first.im.abs() < tol;
        if dominant {
            return Ok(SigmaDesign {
                gains,
                s0,
                sigma_star: -s0,
                branch,
                numerical_multiplicity: first.multiplicity,
                root_error: (first.re - s0).abs(),
                next_root_re: sp.roots.get(1).map(|r| r.re),
                search_re_min: sp.re_min,
            });
        }
        why.push(format!(
            "branch {branch}: s0 = {s0:.6} gives Kp = {kp:.6}, Ki = {ki:.6}, but the rightmost \
             root is {:.6}{:+.6}i (multiplicity {}), so s0 is not dominant",
            first.re, first.im, first.multiplicity
        ));
    }
    Err(TuningError::NoSigmaDesign(format!(
        "for k = {}, h = {} s, T = {} s: {}{}",
        plant.k(),
        plant.h(),
        plant.t(),
        why.join("; "),
        if plant.is_unstable() {
            "; an unstable plant admits a dominant triple root only for small enough h/|T|"
        } else {
            ""
        }
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;

    #[test]
    fn seed_plants_have_verified_triple_roots() {
        for p in [Fopdt::seed_right(), Fopdt::seed_left()] {
            let d = pi_sigma(&p).unwrap();
            assert_eq!(d.numerical_multiplicity, 3);
            assert!(d.root_error < 1e-8 * d.sigma_star, "{d:?}");
            assert!(d.next_root_re.unwrap() < d.s0);
            // Δ, Δ', Δ'' vanish at s0 (closed-form derivatives of Δ).
            let (k, h, t) = (p.k(), p.h(), p.t());
            let s = Complex64::new(d.s0, 0.0);
            let e = (-h * s).exp();
            let n = d.gains.kp() * s + d.gains.ki();
            let f0 = t * s * s + s + k * e * n;
            let f1 = 2.0 * t * s + 1.0 + k * e * (d.gains.kp() - h * n);
            let f2 = 2.0 * t + k * e * (h * h * n - 2.0 * h * d.gains.kp());
            let scale = (t * s * s).norm() + s.norm();
            assert!(f0.norm() < 1e-12 * scale && f1.norm() < 1e-12 * scale / h);
            assert!(f2.norm() < 1e-10 * scale / (h * h));
        }
    }

    #[test]
    fn seed_right_closed_form_value() {
        // s0 = (−(4T+h) + √(8T²+h²)) / (2hT) evaluated by hand: −13.6811… for T = .056, h = .084.
        let d = pi_sigma(&Fopdt::seed_right()).unwrap();
        let (h, t) = (0.084_f64, 0.056_f64);
        let s0 = (-(4.0 * t + h) + (8.0 * t * t + h * h).sqrt()) / (2.0 * h * t);
        assert!((d.s0 - s0).abs() < 1e-12);
        assert!((s0 + 13.68).abs() < 0.01);
    }

    #[test]
    fn refuses_h_zero_and_large_delay_unstable() {
        assert!(matches!(
            pi_sigma(&Fopdt::new(1.0, 0.0, 1.0).unwrap()),
            Err(TuningError::NeedsDelay { .. })
        ));
        let e = pi_sigma(&Fopdt::new(1.0, 2.0, -1.0).unwrap()).unwrap_err();
        assert!(matches!(e, TuningError::NoSigmaDesign(_)), "{e}");
    }

    #[test]
    fn unstable_plant_with_small_delay_gets_a_verified_design() {
        let p = Fopdt::new(1.0, 0.05, -1.0).unwrap();
        let d = pi_sigma(&p).unwrap();
        assert_eq!(d.numerical_multiplicity, 3);
        assert!(d.s0 < 0.0);
    }
}
