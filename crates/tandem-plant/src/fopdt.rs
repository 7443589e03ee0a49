use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{finite, PlantError};

/// First-order-plus-dead-time plant `G(s) = k e^{-hs} / (T s + 1)`, eq. (2) of the paper.
///
/// * `k` — static gain \[(rad/s)/V\], finite and non-zero;
/// * `h` — dead time \[s\], finite and `>= 0`;
/// * `T` — time constant \[s\], finite and non-zero (`T < 0` is an unstable plant).
///
/// ```
/// let g = tandem_plant::Fopdt::new(1.0646, 0.084, 0.056).unwrap();
/// // Open-loop unit step: k (1 - e^{-(t-h)/T}) after the dead time.
/// assert!((g.open_loop_step(0.084 + 0.056) - 1.0646 * (1.0 - (-1.0f64).exp())).abs() < 1e-12);
/// ```
///
/// (De)serialises as `{ k, h, T }`; deserialising checks the ranges of [`Fopdt::new`], and
/// unknown fields are refused.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "FopdtParams")]
pub struct Fopdt {
    k: f64,
    h: f64,
    #[serde(rename = "T")]
    t: f64,
}

/// The unchecked fields, as read.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FopdtParams {
    k: f64,
    h: f64,
    #[serde(rename = "T")]
    t: f64,
}

impl TryFrom<FopdtParams> for Fopdt {
    type Error = PlantError;
    fn try_from(p: FopdtParams) -> Result<Self, PlantError> {
        Self::new(p.k, p.h, p.t)
    }
}

/// Built-in plants: eq. (3) of the paper (right and left wheel of the experimental robot).
const BUILTIN: &[(&str, f64, f64, f64)] = &[
    ("seed-right", 1.0646, 0.084, 0.056),
    ("seed-left", 1.1257, 0.0954, 0.0333),
];

impl Fopdt {
    /// Validated plant; see the type docs for the accepted ranges.
    pub fn new(k: f64, h: f64, t: f64) -> Result<Self, PlantError> {
        finite("k", k)?;
        finite("h", h)?;
        finite("T", t)?;
        if k == 0.0 {
            return Err(PlantError::OutOfRange {
                name: "k",
                value: k,
                accepted: "any finite non-zero gain",
            });
        }
        if h < 0.0 {
            return Err(PlantError::OutOfRange {
                name: "h",
                value: h,
                accepted: "h >= 0 s (a dead time cannot be negative)",
            });
        }
        if t == 0.0 {
            return Err(PlantError::OutOfRange {
                name: "T",
                value: t,
                accepted: "any finite non-zero time constant (T < 0: unstable plant)",
            });
        }
        Ok(Self { k, h, t })
    }

    /// The paper's right wheel, eq. (3): `k = 1.0646, h = 0.084 s, T = 0.056 s`.
    #[must_use]
    pub fn seed_right() -> Self {
        Self {
            k: 1.0646,
            h: 0.084,
            t: 0.056,
        }
    }

    /// The paper's left wheel, eq. (3): `k = 1.1257, h = 0.0954 s, T = 0.0333 s`.
    #[must_use]
    pub fn seed_left() -> Self {
        Self {
            k: 1.1257,
            h: 0.0954,
            t: 0.0333,
        }
    }

    /// Names of the built-in plants.
    pub fn builtin_names() -> impl Iterator<Item = &'static str> {
        BUILTIN.iter().map(|b| b.0)
    }

    /// A built-in plant by name (`seed-right`, `seed-left`).
    pub fn builtin(name: &str) -> Result<Self, PlantError> {
        BUILTIN
            .iter()
            .find(|b| b.0 == name)
            .map(|&(_, k, h, t)| Self { k, h, t })
            .ok_or_else(|| PlantError::UnknownPlant {
                name: name.to_string(),
                known: Self::builtin_names().collect::<Vec<_>>().join(", "),
            })
    }

    /// Static gain `k` \[(rad/s)/V\].
    #[must_use]
    pub fn k(&self) -> f64 {
        self.k
    }
    /// Dead time `h` \[s\].
    #[must_use]
    pub fn h(&self) -> f64 {
        self.h
    }
    /// Time constant `T` \[s\].
    #[must_use]
    pub fn t(&self) -> f64 {
        self.t
    }
    /// `true` when `T < 0` (open-loop unstable).
    #[must_use]
    pub fn is_unstable(&self) -> bool {
        self.t < 0.0
    }

    /// Transfer function at a complex `s`: `k e^{-hs} / (T s + 1)`.
    #[must_use]
    pub fn eval(&self, s: Complex64) -> Complex64 {
        self.k * (-self.h * s).exp() / (self.t * s + 1.0)
    }

    /// Closed-form open-loop response to a unit input step at `t = 0`:
    /// `k (1 − e^{−(t−h)/T})` for `t >= h`, zero before.
    #[must_use]
    pub fn open_loop_step(&self, time: f64) -> f64 {
        if time < self.h {
            0.0
        } else {
            -self.k * (-(time - self.h) / self.t).exp_m1()
        }
    }
}
