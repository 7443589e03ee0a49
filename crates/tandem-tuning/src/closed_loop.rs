//! The closed PI–FOPDT loop as a quasi-polynomial.

use serde::{Deserialize, Serialize};
use tandem_pi::PiGains;
use tandem_plant::Fopdt;
use tandem_spectrum::{rightmost_roots, QuasiPolynomial, RootOptions, Spectrum};

use crate::TuningError;

/// Characteristic quasi-polynomial of the loop, `Δ(s) = T s² + s + k e^{−hs} (Kp s + Ki)`:
/// `P0 = [0, 1, T]`, `P1 = [k Ki, k Kp]` (ascending powers).
pub fn characteristic(plant: &Fopdt, gains: &PiGains) -> Result<QuasiPolynomial, TuningError> {
    let k = plant.k();
    Ok(QuasiPolynomial::new(
        vec![0.0, 1.0, plant.t()],
        vec![k * gains.ki(), k * gains.kp()],
        plant.h(),
    )?)
}

/// Rightmost closed-loop roots with `Re s > re_min` (default `−2/h`, see [`RootOptions`]).
pub fn closed_loop_spectrum(
    plant: &Fopdt,
    gains: &PiGains,
    re_min: Option<f64>,
) -> Result<Spectrum, TuningError> {
    let qp = characteristic(plant, gains)?;
    let opts = RootOptions {
        re_min,
        ..RootOptions::default()
    };
    Ok(rightmost_roots(&qp, &opts)?)
}

/// `true` when the loop has no root with `Re s >= −sigma` (it is σ-stable), by an
/// argument-principle count over a region that provably holds all such roots.
pub fn is_sigma_stable(plant: &Fopdt, gains: &PiGains, sigma: f64) -> Result<bool, TuningError> {
    let qp = characteristic(plant, gains)?;
    let re = -sigma;
    let r = tandem_spectrum::root_bound(&qp, re);
    let lo = re.max(-r);
    let hi = r.max(lo) + 1.0;
    match tandem_spectrum::count_roots_in_rectangle(&qp, lo, hi, -r - 1.0, r + 1.0) {
        Some(n) => Ok(n == 0),
        // A root on the line Re s = −σ: not strictly σ-stable.
        None => Ok(false),
    }
}

/// What the spectrum says about stability, honestly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Stability {
    /// Every root has `Re s ≤ −decay_rate < 0`, verified complete.
    Stable {
        /// `−` spectral abscissa \[1/s\].
        decay_rate: f64,
    },
    /// No root right of `re_min` (verified): decay rate at least `−re_min`.
    StableBeyond {
        /// Left edge of the search \[1/s\].
        re_min: f64,
    },
    /// A root on the imaginary axis (to rounding): not asymptotically stable. With `Ki = 0`,
    /// `Δ(0) = k Ki = 0` exactly, so `s = 0` is a root.
    Marginal {
        /// Real part of the boundary root \[1/s\].
        re: f64,
        /// Imaginary part \[rad/s\].
        im: f64,
    },
    /// A root with positive real part.
    Unstable {
        /// Spectral abscissa \[1/s\].
        spectral_abscissa: f64,
    },
    /// The root list could not be verified complete (e.g. gains so large that the roots
    /// cannot be bounded): nothing is claimed.
    Unverifiable {
        /// Why.
        reason: String,
    },
}

impl Stability {
    /// Asymptotically stable.
    #[must_use]
    pub fn is_stable(&self) -> bool {
        matches!(
            self,
            Stability::Stable { .. } | Stability::StableBeyond { .. }
        )
    }
}

/// Classify the loop from its spectrum `sp` (see [`Stability`]); a root within
/// `1e-9 (1/h + |s|)` of the imaginary axis is marginal.
#[must_use]
pub fn classify(plant: &Fopdt, gains: &PiGains, sp: &Spectrum) -> Stability {
    if plant.k() * gains.ki() == 0.0 {
        return Stability::Marginal { re: 0.0, im: 0.0 };
    }
    if !sp.is_verified() {
        return Stability::Unverifiable {
            reason: match sp.verification {
                tandem_spectrum::Verification::Unverified {
                    found,
                    counted: Some(c),
                } => format!(
                    "found {found} roots but the argument principle counted {c}: the list may be incomplete"
                ),
                _ => "the roots cannot be bounded or counted at these gains (too large for a \
                      verified search)"
                    .to_string(),
            },
        };
    }
    let scale = if plant.h() > 0.0 {
        1.0 / plant.h()
    } else {
        1.0 / plant.t().abs()
    };
    match sp.roots.first() {
        None => Stability::StableBeyond { re_min: sp.re_min },
        Some(r) => {
            let tol = 1e-9 * (scale + r.value().norm());
            if r.re > tol {
                Stability::Unstable {
                    spectral_abscissa: r.re,
                }
            } else if r.re >= -tol {
                Stability::Marginal { re: r.re, im: r.im }
            } else {
                Stability::Stable { decay_rate: -r.re }
            }
        }
    }
}
