//! The closed PI–FOPDT loop as a quasi-polynomial.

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
