//! Classical rules for stable FOPDT plants, all in standard form `Kc (1 + 1/(Ti s))`.

use tandem_pi::PiGains;
use tandem_plant::Fopdt;

use crate::error::positive;
use crate::TuningError;

fn stable(plant: &Fopdt, method: &'static str) -> Result<(), TuningError> {
    if plant.is_unstable() {
        return Err(TuningError::UnstablePlant {
            method,
            t: plant.t(),
        });
    }
    Ok(())
}

fn delayed(plant: &Fopdt, method: &'static str, why: &'static str) -> Result<(), TuningError> {
    if plant.h() <= 0.0 {
        return Err(TuningError::NeedsDelay { method, why });
    }
    Ok(())
}

/// Lambda tuning, eq. (4) of the paper (Shinskey; see also Åström & Hägglund 2006, §7.6):
/// `Kc = T / (k (h + λ))`, `Ti = T`; the paper recommends `λ ≈ 3T` for robustness.
/// `λ` \[s\] must be > 0. Stable plants only.
pub fn lambda(plant: &Fopdt, lambda: f64) -> Result<PiGains, TuningError> {
    stable(plant, "lambda")?;
    let l = positive("lambda", lambda)?;
    Ok(PiGains::from_standard(
        plant.t() / (plant.k() * (plant.h() + l)),
        plant.t(),
    )?)
}

/// Haalman's rule, eq. (5) of the paper (Haalman 1965): `Kc = 2T / (3 k h)`, `Ti = T`
/// (pole–zero cancellation, loop `L = 2 e^{−hs}/(3hs)`). Needs `h > 0`; stable plants only.
pub fn haalman(plant: &Fopdt) -> Result<PiGains, TuningError> {
    stable(plant, "haalman")?;
    delayed(plant, "haalman", "Kc = 2T/(3kh) is infinite")?;
    Ok(PiGains::from_standard(
        2.0 * plant.t() / (3.0 * plant.k() * plant.h()),
        plant.t(),
    )?)
}

/// Skogestad's SIMC rule (Skogestad, *J. Process Control* 13:291–309, 2003, eq. 20–21):
/// `Kc = T / (k (τc + h))`, `Ti = min(T, 4 (τc + h))`; `τc = h` gives the "tight" setting.
/// `τc` \[s\] must be > 0. Stable plants only.
pub fn simc(plant: &Fopdt, tau_c: f64) -> Result<PiGains, TuningError> {
    stable(plant, "simc")?;
    let tc = positive("tau_c", tau_c)?;
    let (k, h, t) = (plant.k(), plant.h(), plant.t());
    Ok(PiGains::from_standard(
        t / (k * (tc + h)),
        t.min(4.0 * (tc + h)),
    )?)
}

/// AMIGO PI rule (Åström & Hägglund, *J. Process Control* 14:635–650, 2004, eq. 5):
/// `Kc = 0.15/k + (0.35 − hT/(h+T)²) T/(k h)`, `Ti = 0.35 h + 13 h T² / (T² + 12 h T + 7 h²)`.
/// Needs `h > 0`; stable plants only.
pub fn amigo(plant: &Fopdt) -> Result<PiGains, TuningError> {
    stable(plant, "amigo")?;
    delayed(plant, "amigo", "Kc contains T/(k h)")?;
    let (k, h, t) = (plant.k(), plant.h(), plant.t());
    let kc = 0.15 / k + (0.35 - h * t / ((h + t) * (h + t))) * t / (k * h);
    let ti = 0.35 * h + 13.0 * h * t * t / (t * t + 12.0 * h * t + 7.0 * h * h);
    Ok(PiGains::from_standard(kc, ti)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_formulas_on_seed_right() {
        let p = Fopdt::seed_right();
        let l = lambda(&p, 3.0 * 0.056).unwrap();
        // Kc = 0.056 / (1.0646 (0.084 + 0.168)), Ti = 0.056.
        assert!((l.kp() - 0.056 / (1.0646 * 0.252)).abs() < 1e-14);
        assert!((l.ti().unwrap() - 0.056).abs() < 1e-15);
        let hm = haalman(&p).unwrap();
        assert!((hm.kp() - 2.0 * 0.056 / (3.0 * 1.0646 * 0.084)).abs() < 1e-14);
    }

    #[test]
    fn refusals() {
        let unstable = Fopdt::new(1.0, 0.1, -1.0).unwrap();
        for r in [
            lambda(&unstable, 1.0),
            haalman(&unstable),
            simc(&unstable, 0.1),
            amigo(&unstable),
        ] {
            assert!(matches!(r, Err(TuningError::UnstablePlant { .. })));
        }
        let nodelay = Fopdt::new(1.0, 0.0, 1.0).unwrap();
        assert!(matches!(
            haalman(&nodelay),
            Err(TuningError::NeedsDelay { .. })
        ));
        assert!(matches!(
            amigo(&nodelay),
            Err(TuningError::NeedsDelay { .. })
        ));
        assert!(lambda(&nodelay, 0.5).is_ok());
        assert!(matches!(
            lambda(&Fopdt::seed_left(), -1.0),
            Err(TuningError::BadParameter { name: "lambda", .. })
        ));
        assert!(simc(&nodelay, 0.0).is_err());
    }
}
