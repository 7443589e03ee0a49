//! Plant uncertainty: the one model behind `tandem tune --uncertainty` (a robust design and a
//! worst case over a box) and the Monte Carlo study of `tandem simulate` (plants drawn per
//! run).
//!
//! An [`Uncertainty`] is applied *around a plant* `p = (k, h, T)`, so one spread serves every
//! actuator of a fleet, each around its own design plant:
//!
//! * [`Uncertainty::UniformBox`]: each parameter spread by a [`Width`] — a relative half-width
//!   `p (1 ± δ)`, an absolute range `[lo, hi]` in the parameter's unit, or a ratio range
//!   `p [a, b]`. The 95 % intervals of an identification (`ci95`) are the ratio range
//!   `[lo/p̂, hi/p̂]` of each interval to its estimate `p̂`: around the identified plant itself
//!   they are exactly the intervals, around another plant they keep their relative shape.
//!   That is what `ci95` means everywhere.
//! * [`Uncertainty::Gaussian`]: relative deviations `ε ~ N(0, Σ)` from an identification's
//!   covariance `C` at its estimate `p̂`, `Σᵢⱼ = Cᵢⱼ / (p̂ᵢ p̂ⱼ)` (Seber & Wild, *Nonlinear
//!   Regression*, §2.1, for `C`); a plant is `p (1 + ε)`, drawn as `ε = L z` with `Σ = L Lᵀ`
//!   (Cholesky) and `z` standard normal, redrawn when it leaves the physical set (a truncated
//!   Gaussian). As a box (for a robust design) it is the marginal 95 % box `p (1 ± 1.96 σᵢ)`.
//!
//! [`PlantBox`] is a resolved box of absolute ranges, what the tuning crate designs over.
//! Units: `k` in (rad/s)/V, `h` and `T` in seconds; relative widths are fractions (0.1 = 10 %).

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::PlantError;
use crate::noise::SplitMix64;
use crate::Fopdt;

/// The two-sided 97.5 % point of the standard normal: a marginal 95 % interval is `± Z95 σ`.
pub const Z95: f64 = 1.959_963_984_540_054;

/// Most draws for one plant before a Gaussian draw is refused (the truncation rejects almost
/// all of them then).
pub const MAX_REDRAWS: usize = 1000;

/// The parameters, in the order every array of this module uses.
const NAMES: [&str; 3] = ["k", "h", "T"];

fn bad(parameter: &'static str, why: impl Into<String>) -> PlantError {
    PlantError::Uncertainty {
        parameter,
        why: why.into(),
    }
}

/// A box of FOPDT plants, absolute ranges `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "BoxFields")]
pub struct PlantBox {
    /// Gain range \[(rad/s)/V\].
    pub k: [f64; 2],
    /// Dead-time range \[s\].
    pub h: [f64; 2],
    /// Time-constant range \[s\].
    #[serde(rename = "T")]
    pub t: [f64; 2],
}

/// The unchecked fields of a [`PlantBox`], as read.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxFields {
    k: [f64; 2],
    h: [f64; 2],
    #[serde(rename = "T")]
    t: [f64; 2],
}

impl TryFrom<BoxFields> for PlantBox {
    type Error = PlantError;
    fn try_from(b: BoxFields) -> Result<Self, PlantError> {
        Self::new(b.k, b.h, b.t)
    }
}

impl PlantBox {
    /// The box `x (1 ± rel_x)` around `plant` for each parameter (fractions in `[0, 1)`; all
    /// zero is the point box of the plant itself).
    pub fn relative(plant: &Fopdt, rel_k: f64, rel_h: f64, rel_t: f64) -> Result<Self, PlantError> {
        let w = [rel_k, rel_h, rel_t].map(Width::Relative);
        for (name, w) in NAMES.into_iter().zip(w) {
            w.check(name)?;
        }
        BoxSpread {
            k: w[0],
            h: w[1],
            t: w[2],
        }
        .around(plant)
    }

    /// A box from ranges; refused when a range is empty, unordered or not finite, or holds an
    /// invalid plant (`k = 0`, `h < 0`, `T = 0`).
    pub fn new(k: [f64; 2], h: [f64; 2], t: [f64; 2]) -> Result<Self, PlantError> {
        for (name, r) in NAMES.into_iter().zip([k, h, t]) {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1]) {
                return Err(bad(
                    name,
                    format!(
                        "the range [{:e}, {:e}] is empty or not finite: accepted finite lo <= hi",
                        r[0], r[1]
                    ),
                ));
            }
        }
        if k[0] <= 0.0 && k[1] >= 0.0 {
            return Err(bad(
                "k",
                format!("the range [{:e}, {:e}] contains k = 0", k[0], k[1]),
            ));
        }
        if h[0] < 0.0 {
            return Err(bad(
                "h",
                format!("the range [{:e}, {:e}] contains h < 0", h[0], h[1]),
            ));
        }
        if t[0] <= 0.0 && t[1] >= 0.0 {
            return Err(bad(
                "T",
                format!("the range [{:e}, {:e}] contains T = 0", t[0], t[1]),
            ));
        }
        Ok(Self { k, h, t })
    }

    /// The plant at fractions `(a, b, c) ∈ [0, 1]³` of the box.
    pub fn at(&self, a: f64, b: f64, c: f64) -> Result<Fopdt, PlantError> {
        let l = |r: [f64; 2], f: f64| r[0] + f * (r[1] - r[0]);
        Fopdt::new(l(self.k, a), l(self.h, b), l(self.t, c))
    }

    /// `n³` plants on a uniform grid of the box (corners included; `n = 1`: the centre).
    pub fn grid(&self, n: usize) -> Result<Vec<Fopdt>, PlantError> {
        let f = |i: usize| {
            if n > 1 {
                i as f64 / (n - 1) as f64
            } else {
                0.5
            }
        };
        let mut out = Vec::with_capacity(n * n * n);
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    out.push(self.at(f(i), f(j), f(l))?);
                }
            }
        }
        Ok(out)
    }

    /// The horizon used for every plant of the box: `20 (h_hi + max|T|)` \[s\].
    #[must_use]
    pub fn duration(&self) -> f64 {
        20.0 * (self.h[1] + self.t[0].abs().max(self.t[1].abs()))
    }

    /// Whether `p` lies in the box (bounds included).
    #[must_use]
    pub fn contains(&self, p: &Fopdt) -> bool {
        let inside = |r: [f64; 2], v: f64| r[0] <= v && v <= r[1];
        inside(self.k, p.k()) && inside(self.h, p.h()) && inside(self.t, p.t())
    }
}

/// How one parameter of a [`BoxSpread`] is spread around a plant's value `x`.
///
/// JSON: a number is a relative half-width, `[lo, hi]` an absolute range and
/// `{"ratio": [a, b]}` a ratio range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Width {
    /// `x (1 ± δ)`, `δ ∈ [0, 1)` (0.1 = 10 %).
    Relative(f64),
    /// `[lo, hi]` in the parameter's unit, whatever `x` is.
    Range([f64; 2]),
    /// `x [a, b]`, `a <= b` (the 95 % interval of an identification over its estimate).
    Ratio {
        /// `[a, b]`.
        ratio: [f64; 2],
    },
}

impl Width {
    fn check(&self, name: &'static str) -> Result<(), PlantError> {
        match *self {
            Self::Relative(d) if !(d.is_finite() && (0.0..1.0).contains(&d)) => Err(bad(
                name,
                format!(
                    "relative half-width {d:e} is out of range: accepted 0 <= value < 1 (a \
                     fraction, 0.1 = 10 %)"
                ),
            )),
            Self::Range([a, b]) | Self::Ratio { ratio: [a, b] }
                if !(a.is_finite() && b.is_finite() && a <= b) =>
            {
                Err(bad(
                    name,
                    format!(
                        "the range [{a:e}, {b:e}] is empty or not finite: accepted finite lo <= hi"
                    ),
                ))
            }
            _ => Ok(()),
        }
    }

    /// The range of the parameter around its value `x`.
    #[must_use]
    pub fn range(&self, x: f64) -> [f64; 2] {
        let ordered = |a: f64, b: f64| [a.min(b), a.max(b)];
        match *self {
            Self::Relative(d) => ordered(x * (1.0 - d), x * (1.0 + d)),
            Self::Range(r) => r,
            Self::Ratio { ratio: [a, b] } => ordered(x * a, x * b),
        }
    }

    /// A value drawn uniformly from the range around `x` (one uniform number per call, so
    /// every kind consumes the generator alike).
    fn draw(&self, x: f64, rng: &mut SplitMix64) -> f64 {
        let u = rng.uniform();
        match *self {
            // Written as the Monte Carlo study always drew it, so seeded studies repeat.
            Self::Relative(d) => x * (1.0 + d * (2.0 * u - 1.0)),
            Self::Range([a, b]) => a + (b - a) * u,
            Self::Ratio { ratio: [a, b] } => x * (a + (b - a) * u),
        }
    }

    /// The largest relative deviation from `x` of the range around it (for reports).
    fn relative_extent(&self, x: f64) -> f64 {
        match *self {
            Self::Relative(d) => d,
            _ if x == 0.0 => f64::INFINITY,
            _ => {
                let [a, b] = self.range(x);
                ((x - a).abs().max((b - x).abs()) / x.abs()).max(0.0)
            }
        }
    }

    // Exact: a width of no spread is written with equal ends.
    #[allow(clippy::float_cmp)]
    fn is_zero(&self) -> bool {
        match *self {
            Self::Relative(d) => d == 0.0,
            Self::Range([a, b]) => a == b,
            Self::Ratio { ratio: [a, b] } => a == 1.0 && b == 1.0,
        }
    }
}

impl fmt::Display for Width {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Relative(d) => write!(f, "+-{:.1} %", 100.0 * d),
            Self::Range([a, b]) => write!(f, "in [{a}, {b}]"),
            Self::Ratio { ratio: [a, b] } => write!(f, "x [{a}, {b}]"),
        }
    }
}

/// A box spread: one [`Width`] per parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SpreadFields")]
pub struct BoxSpread {
    /// Gain.
    pub k: Width,
    /// Dead time.
    pub h: Width,
    /// Time constant.
    #[serde(rename = "T")]
    pub t: Width,
}

/// The unchecked fields of a [`BoxSpread`], as read.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpreadFields {
    k: Width,
    h: Width,
    #[serde(rename = "T")]
    t: Width,
}

impl TryFrom<SpreadFields> for BoxSpread {
    type Error = PlantError;
    fn try_from(s: SpreadFields) -> Result<Self, PlantError> {
        Self::new(s.k, s.h, s.t)
    }
}

impl BoxSpread {
    /// A spread from its widths; each is checked, and at least one must be non-zero.
    pub fn new(k: Width, h: Width, t: Width) -> Result<Self, PlantError> {
        for (name, w) in NAMES.into_iter().zip([k, h, t]) {
            w.check(name)?;
        }
        if k.is_zero() && h.is_zero() && t.is_zero() {
            return Err(bad(
                "k, h and T",
                "the box is empty: give at least one non-zero width",
            ));
        }
        Ok(Self { k, h, t })
    }

    /// Relative half-widths (fractions in `[0, 1)`).
    pub fn relative(k: f64, h: f64, t: f64) -> Result<Self, PlantError> {
        Self::new(Width::Relative(k), Width::Relative(h), Width::Relative(t))
    }

    /// The 95 % intervals `[[k_lo, k_hi], [h_lo, h_hi], [T_lo, T_hi]]` of an identification
    /// at its estimate, as ratio ranges `[lo/p̂, hi/p̂]` (a lower end of `h` below 0 is taken
    /// as 0, the physical limit).
    pub fn from_intervals(estimate: &Fopdt, ci95: [[f64; 2]; 3]) -> Result<Self, PlantError> {
        let p = [estimate.k(), estimate.h(), estimate.t()];
        let mut w = [Width::Relative(0.0); 3];
        for (i, name) in NAMES.into_iter().enumerate() {
            let [mut lo, hi] = ci95[i];
            if i == 1 {
                lo = lo.max(0.0);
            }
            if p[i] == 0.0 {
                if lo == 0.0 && hi == 0.0 {
                    continue;
                }
                return Err(bad(
                    name,
                    format!(
                        "the estimate is 0, so its interval [{lo:e}, {hi:e}] has no ratio to it; \
                         give a range ({name}=LO:HI) instead"
                    ),
                ));
            }
            let (a, b) = (lo / p[i], hi / p[i]);
            w[i] = Width::Ratio {
                ratio: [a.min(b), a.max(b)],
            };
        }
        Self::new(w[0], w[1], w[2])
    }

    /// The box around `plant`.
    pub fn around(&self, plant: &Fopdt) -> Result<PlantBox, PlantError> {
        PlantBox::new(
            self.k.range(plant.k()),
            self.h.range(plant.h()),
            self.t.range(plant.t()),
        )
    }

    /// Parse `k=10%,h=0.07:0.1,T=20%`: per parameter a percentage (relative half-width, in
    /// `[0, 100)`) or an absolute range `LO:HI`; parameters not given are not spread, each is
    /// given at most once.
    pub fn parse(spec: &str) -> Result<Self, PlantError> {
        let syntax = |why: String| PlantError::UncertaintySpec { why };
        let mut out: [Option<Width>; 3] = [None; 3];
        let items: Vec<&str> = spec
            .split(',')
            .map(str::trim)
            .filter(|x| !x.is_empty())
            .collect();
        if items.is_empty() {
            return Err(syntax(
                "empty box: give k=PCT%,h=PCT%,T=PCT% (ranges LO:HI also work), ci95 or cov".into(),
            ));
        }
        for item in items {
            let Some((name, value)) = item.split_once('=') else {
                return Err(syntax(format!(
                    "{:?} is not NAME=PCT% or NAME=LO:HI: accepted names k, h, T, e.g. k=10%",
                    short(item)
                )));
            };
            let name = name.trim();
            let Some(i) = NAMES.iter().position(|n| *n == name) else {
                return Err(syntax(format!(
                    "unknown parameter {:?}: accepted k, h, T",
                    short(name)
                )));
            };
            let v = value.trim();
            let num =
                |s: &str| -> Option<f64> { s.trim().parse::<f64>().ok().filter(|x| x.is_finite()) };
            let w = if let Some(pct) = v.strip_suffix('%') {
                let pct = num(pct).ok_or_else(|| {
                    syntax(format!(
                        "{name}={:?} is not a percentage (e.g. {name}=10%)",
                        short(v)
                    ))
                })?;
                if !(0.0..100.0).contains(&pct) {
                    return Err(syntax(format!(
                        "{name}={pct}% is out of range: accepted 0 <= PCT < 100"
                    )));
                }
                Width::Relative(pct / 100.0)
            } else if let Some((lo, hi)) = v.split_once(':') {
                let (Some(lo), Some(hi)) = (num(lo), num(hi)) else {
                    return Err(syntax(format!(
                        "{name}={:?} is not a range LO:HI of two finite numbers",
                        short(v)
                    )));
                };
                if lo > hi {
                    return Err(syntax(format!(
                        "{name}={lo}:{hi} is not a range: accepted LO <= HI"
                    )));
                }
                Width::Range([lo, hi])
            } else {
                return Err(syntax(format!(
                    "{name}={:?} needs a unit: a percentage ({name}=10%) or an absolute range \
                     ({name}=LO:HI)",
                    short(v)
                )));
            };
            if out[i].replace(w).is_some() {
                return Err(syntax(format!("{name} is given twice")));
            }
        }
        let [k, h, t] = out.map(|w| w.unwrap_or(Width::Relative(0.0)));
        Self::new(k, h, t)
    }
}

/// The first 40 characters of a user's text, for a message.
fn short(s: &str) -> String {
    let mut out: String = s.chars().take(40).collect();
    if out.len() < s.len() {
        out.push('…');
    }
    out
}

/// Relative deviations `ε ~ N(0, Σ)` of `(k, h, T)`, applied as `p (1 + ε)` and truncated to
/// physical plants; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GaussianFields")]
pub struct RelativeGaussian {
    /// `Σ`, rows and columns in the order k, h, T.
    pub relative_covariance: [[f64; 3]; 3],
    /// `sqrt(Σᵢᵢ)`: the relative standard deviations `{k, h, T}`.
    pub relative_std: RelativeWidths,
    #[serde(skip)]
    chol: [[f64; 3]; 3],
}

/// The fields of a [`RelativeGaussian`], as read (the factor is recomputed).
#[derive(Deserialize)]
struct GaussianFields {
    relative_covariance: [[f64; 3]; 3],
}

impl TryFrom<GaussianFields> for RelativeGaussian {
    type Error = PlantError;
    fn try_from(g: GaussianFields) -> Result<Self, PlantError> {
        Self::new(g.relative_covariance)
    }
}

/// Relative widths of `(k, h, T)`, fractions (half-widths of a box, or standard deviations).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RelativeWidths {
    /// Gain.
    pub k: f64,
    /// Dead time.
    pub h: f64,
    /// Time constant.
    #[serde(rename = "T")]
    pub t: f64,
}

/// Cholesky factor `L` (lower) of a symmetric 3×3 matrix, `None` unless positive definite.
fn cholesky3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let s: f64 = (0..j).map(|p| l[i][p] * l[j][p]).sum();
            if i == j {
                let d = m[i][i] - s;
                if !(d > 0.0 && d.is_finite()) {
                    return None;
                }
                l[i][j] = d.sqrt();
            } else {
                l[i][j] = (m[i][j] - s) / l[j][j];
            }
        }
    }
    Some(l)
}

impl RelativeGaussian {
    /// From a relative covariance `Σ` (symmetrised here): refused unless finite, positive
    /// definite and with every relative standard deviation below 1.
    pub fn new(relative_covariance: [[f64; 3]; 3]) -> Result<Self, PlantError> {
        let rel = relative_covariance;
        if !rel.iter().flatten().all(|v| v.is_finite()) {
            return Err(bad("k, h and T", "the covariance is not finite"));
        }
        let m: [[f64; 3]; 3] =
            std::array::from_fn(|i| std::array::from_fn(|j| 0.5 * (rel[i][j] + rel[j][i])));
        let Some(chol) = cholesky3(&m) else {
            return Err(bad(
                "k, h and T",
                "the covariance of k, h, T is not positive definite",
            ));
        };
        let sd = [m[0][0].sqrt(), m[1][1].sqrt(), m[2][2].sqrt()];
        for (name, v) in NAMES.into_iter().zip(sd) {
            if v >= 1.0 {
                return Err(bad(
                    name,
                    format!(
                        "the relative standard deviation is {:.1} %: accepted < 100 % (the \
                         plant is not identified well enough to draw from)",
                        100.0 * v
                    ),
                ));
            }
        }
        Ok(Self {
            relative_covariance: m,
            relative_std: RelativeWidths {
                k: sd[0],
                h: sd[1],
                t: sd[2],
            },
            chol,
        })
    }

    /// From the covariance `cov` of `(k, h, T, y0)` (rows and columns in that order, as an
    /// identification reports it) at the estimate: `Σᵢⱼ = Cᵢⱼ / (p̂ᵢ p̂ⱼ)`. Needs every
    /// parameter non-zero (a relative spread of a zero delay is undefined).
    pub fn from_covariance(estimate: &Fopdt, cov: &[[f64; 4]; 4]) -> Result<Self, PlantError> {
        let p = [estimate.k(), estimate.h(), estimate.t()];
        if let Some(i) = p.iter().position(|v| *v == 0.0) {
            return Err(bad(
                NAMES[i],
                format!(
                    "the estimate is 0, so it has no relative spread (k = {}, h = {}, T = {}); \
                     use a box",
                    p[0], p[1], p[2]
                ),
            ));
        }
        Self::new(std::array::from_fn(|i| {
            std::array::from_fn(|j| cov[i][j] / (p[i] * p[j]))
        }))
    }

    /// One plant around `p`, and the number of rejected draws before it.
    fn draw(&self, p: &Fopdt, rng: &mut SplitMix64) -> Result<(Fopdt, usize), PlantError> {
        let l = &self.chol;
        for rejected in 0..MAX_REDRAWS {
            let z = [rng.normal(), rng.normal(), rng.normal()];
            let e = [
                l[0][0] * z[0],
                l[1][0] * z[0] + l[1][1] * z[1],
                l[2][0] * z[0] + l[2][1] * z[1] + l[2][2] * z[2],
            ];
            if e.iter().all(|x| 1.0 + x > 0.0) {
                if let Ok(q) = Fopdt::new(
                    p.k() * (1.0 + e[0]),
                    p.h() * (1.0 + e[1]),
                    p.t() * (1.0 + e[2]),
                ) {
                    return Ok((q, rejected));
                }
            }
        }
        Err(bad(
            "k, h and T",
            format!(
                "{MAX_REDRAWS} draws in a row left the physical plants (h >= 0, T > 0): the \
                 spread is too wide"
            ),
        ))
    }
}

/// The one uncertainty model; see the module docs. JSON: `{"kind": "uniform_box", "k", "h",
/// "T"}` or `{"kind": "gaussian", "relative_covariance", "relative_std"}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Uncertainty {
    /// Uniform in a box around each plant.
    UniformBox(BoxSpread),
    /// A truncated Gaussian of relative deviations.
    Gaussian(RelativeGaussian),
}

impl From<BoxSpread> for Uncertainty {
    fn from(b: BoxSpread) -> Self {
        Self::UniformBox(b)
    }
}

impl From<RelativeGaussian> for Uncertainty {
    fn from(g: RelativeGaussian) -> Self {
        Self::Gaussian(g)
    }
}

impl Uncertainty {
    /// The box of plants around `plant` that a robust design must hold on: the box itself, or
    /// the Gaussian's marginal 95 % box `p (1 ± 1.96 σᵢ)` clipped to the physical plants.
    pub fn plant_box(&self, plant: &Fopdt) -> Result<PlantBox, PlantError> {
        match self {
            Self::UniformBox(b) => b.around(plant),
            Self::Gaussian(g) => {
                let s = g.relative_std;
                let w = |d: f64| Width::Relative((Z95 * d).min(1.0 - 1e-9));
                BoxSpread::new(w(s.k), w(s.h), w(s.t))?.around(plant)
            }
        }
    }

    /// One plant drawn around `plant`, and the number of draws rejected before it (always 0
    /// for a box). The generator is consumed in the order k, h, T.
    pub fn draw(&self, plant: &Fopdt, rng: &mut SplitMix64) -> Result<(Fopdt, usize), PlantError> {
        match self {
            Self::UniformBox(b) => {
                let k = b.k.draw(plant.k(), rng);
                let h = b.h.draw(plant.h(), rng);
                let t = b.t.draw(plant.t(), rng);
                Ok((Fopdt::new(k, h, t)?, 0))
            }
            Self::Gaussian(g) => g.draw(plant, rng),
        }
    }

    /// The relative widths around `plant`: the largest relative deviation of each range of a
    /// box, or the Gaussian's relative standard deviations.
    #[must_use]
    pub fn widths(&self, plant: &Fopdt) -> RelativeWidths {
        match self {
            Self::UniformBox(b) => RelativeWidths {
                k: b.k.relative_extent(plant.k()),
                h: b.h.relative_extent(plant.h()),
                t: b.t.relative_extent(plant.t()),
            },
            Self::Gaussian(g) => g.relative_std,
        }
    }

    /// The spread in words ("drawn uniformly from k +-10.0 %, ...").
    #[must_use]
    pub fn describe(&self) -> String {
        match self {
            Self::UniformBox(b) => {
                format!("drawn uniformly from k {}, h {}, T {}", b.k, b.h, b.t)
            }
            Self::Gaussian(g) => {
                let u = g.relative_std;
                format!(
                    "drawn from the identification's covariance (relative standard deviations \
                     k {:.2} %, h {:.2} %, T {:.2} %, truncated to physical plants)",
                    100.0 * u.k,
                    100.0 * u.h,
                    100.0 * u.t
                )
            }
        }
    }
}

/// What a user asks for (`--uncertainty`, or the `uncertainty` key of a request): a box, or
/// one derived from an identification (`ci95`: its 95 % intervals; `cov`: its covariance),
/// resolved with that identification by the front end.
///
/// JSON: the text form (`"k=10%,h=20%"`, `"ci95"`, `"cov"`) or a [`BoxSpread`] object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SpecForm", into = "SpecForm")]
pub enum UncertaintySpec {
    /// A box given directly.
    Box(BoxSpread),
    /// The box of an identification's 95 % intervals ([`BoxSpread::from_intervals`]).
    Ci95,
    /// The Gaussian of an identification's covariance
    /// ([`RelativeGaussian::from_covariance`]).
    Covariance,
}

/// The two JSON forms of an [`UncertaintySpec`].
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum SpecForm {
    Text(String),
    Box(BoxSpread),
}

impl UncertaintySpec {
    /// Parse `ci95` (also spelt `from-ident`: the identification's 95 % box), `cov` or a
    /// box (see [`BoxSpread::parse`]).
    pub fn parse(spec: &str) -> Result<Self, PlantError> {
        match spec.trim() {
            "ci95" | "from-ident" => Ok(Self::Ci95),
            "cov" => Ok(Self::Covariance),
            s => Ok(Self::Box(BoxSpread::parse(s)?)),
        }
    }

    /// Whether the spec needs an identification to resolve.
    #[must_use]
    pub fn needs_identification(&self) -> bool {
        !matches!(self, Self::Box(_))
    }
}

impl TryFrom<SpecForm> for UncertaintySpec {
    type Error = PlantError;
    fn try_from(s: SpecForm) -> Result<Self, PlantError> {
        match s {
            SpecForm::Text(t) => Self::parse(&t),
            SpecForm::Box(b) => Ok(Self::Box(b)),
        }
    }
}

impl From<UncertaintySpec> for SpecForm {
    fn from(s: UncertaintySpec) -> Self {
        match s {
            UncertaintySpec::Ci95 => Self::Text("ci95".into()),
            UncertaintySpec::Covariance => Self::Text("cov".into()),
            UncertaintySpec::Box(b) => Self::Box(b),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn seed() -> Fopdt {
        Fopdt::seed_right()
    }

    #[test]
    fn parse_percentages_ranges_and_refusals() {
        let b = BoxSpread::parse(" k=10% , h=0.07:0.1 ").unwrap();
        assert_eq!(b.k, Width::Relative(0.1));
        assert_eq!(b.h, Width::Range([0.07, 0.1]));
        assert_eq!(b.t, Width::Relative(0.0));
        for (spec, needle) in [
            ("", "empty box"),
            ("k=10", "needs a unit"),
            ("k=100%", "out of range"),
            ("k=-1%", "out of range"),
            ("q=1%", "unknown parameter"),
            ("k=1%,k=2%", "given twice"),
            ("h=0.2:0.1", "LO <= HI"),
            ("h=a:b", "two finite numbers"),
            ("k=0%", "the box is empty"),
            ("knob", "not NAME="),
        ] {
            let e = BoxSpread::parse(spec).unwrap_err().to_string();
            assert!(e.contains(needle), "{spec:?}: {e}");
        }
        assert_eq!(
            UncertaintySpec::parse("ci95").unwrap(),
            UncertaintySpec::Ci95
        );
        assert_eq!(
            UncertaintySpec::parse("from-ident").unwrap(),
            UncertaintySpec::Ci95
        );
        assert_eq!(
            UncertaintySpec::parse(" cov ").unwrap(),
            UncertaintySpec::Covariance
        );
    }

    #[test]
    fn relative_box_is_the_closed_form() {
        let p = seed();
        let b = PlantBox::relative(&p, 0.1, 0.2, 0.2).unwrap();
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() <= 1e-15 && (a[1] - b[1]).abs() <= 1e-15;
        assert!(close(b.k, [p.k() * 0.9, p.k() * 1.1]));
        assert!(close(b.h, [p.h() * 0.8, p.h() * 1.2]));
        // A negative gain keeps its range ordered.
        let q = Fopdt::new(-2.0, 0.1, 0.1).unwrap();
        let b = PlantBox::relative(&q, 0.1, 0.0, 0.0).unwrap();
        assert!(close(b.k, [-2.2, -1.8]));
    }

    #[test]
    fn intervals_around_their_estimate_are_the_intervals() {
        let p = seed();
        let ci = [[1.0, 1.1], [-0.01, 0.09], [0.05, 0.06]];
        let b = BoxSpread::from_intervals(&p, ci)
            .unwrap()
            .around(&p)
            .unwrap();
        for (got, want) in [(b.k, ci[0]), (b.h, [0.0, 0.09]), (b.t, ci[2])] {
            assert!((got[0] - want[0]).abs() <= 1e-15 && (got[1] - want[1]).abs() <= 1e-15);
        }
        // Around a plant twice as large, twice the ranges.
        let q = Fopdt::new(2.0 * p.k(), 2.0 * p.h(), 2.0 * p.t()).unwrap();
        let b2 = BoxSpread::from_intervals(&p, ci)
            .unwrap()
            .around(&q)
            .unwrap();
        assert!((b2.k[1] - 2.2).abs() < 1e-12);
        // An interval of k across 0 is refused by the box.
        let e = BoxSpread::from_intervals(&p, [[-0.1, 2.0], ci[1], ci[2]])
            .unwrap()
            .around(&p)
            .unwrap_err();
        assert!(e.to_string().contains("contains k = 0"), "{e}");
    }

    #[test]
    fn box_draws_stay_in_the_box_and_repeat_the_old_formula() {
        let p = seed();
        let u = Uncertainty::from(BoxSpread::relative(0.1, 0.2, 0.3).unwrap());
        let bx = u.plant_box(&p).unwrap();
        let mut a = SplitMix64::new(9);
        let mut b = SplitMix64::new(9);
        for _ in 0..1000 {
            let (q, rej) = u.draw(&p, &mut a).unwrap();
            assert_eq!(rej, 0);
            assert!(bx.contains(&q));
            // The Monte Carlo study's formula, written independently.
            let mut f = |x: f64, d: f64| x * (1.0 + d * (2.0 * b.uniform() - 1.0));
            let want = (f(p.k(), 0.1), f(p.h(), 0.2), f(p.t(), 0.3));
            assert_eq!((q.k(), q.h(), q.t()), want);
        }
    }

    #[test]
    fn gaussian_moments_match_the_covariance() {
        // Small spreads: the truncation never binds, so the sample covariance of the relative
        // deviations estimates Σ; tolerance 5 standard errors of a variance with n = 40000
        // (sd of s² ≈ σ² √(2/n) = 0.7 % of σ²).
        let sigma = [[4e-4, 1e-4, 0.0], [1e-4, 9e-4, -2e-4], [0.0, -2e-4, 1.6e-3]];
        let g = RelativeGaussian::new(sigma).unwrap();
        let u = Uncertainty::from(g);
        let p = seed();
        let mut rng = SplitMix64::new(3);
        let n = 40_000;
        let mut s = [[0.0; 3]; 3];
        for _ in 0..n {
            let (q, _) = u.draw(&p, &mut rng).unwrap();
            let e = [
                q.k() / p.k() - 1.0,
                q.h() / p.h() - 1.0,
                q.t() / p.t() - 1.0,
            ];
            for i in 0..3 {
                for j in 0..3 {
                    s[i][j] += e[i] * e[j] / n as f64;
                }
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                let se = (sigma[i][i] * sigma[j][j]).sqrt() * (2.0 / n as f64).sqrt();
                assert!((s[i][j] - sigma[i][j]).abs() < 5.0 * se, "{i}{j}: {s:?}");
            }
        }
        // L Lᵀ reproduces Σ (the factor, checked by multiplication).
        let l = g.chol;
        for i in 0..3 {
            for j in 0..3 {
                let v: f64 = (0..3).map(|p| l[i][p] * l[j][p]).sum();
                assert!((v - sigma[i][j]).abs() < 1e-18);
            }
        }
        assert!(
            RelativeGaussian::new([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
                .unwrap_err()
                .to_string()
                .contains("not positive definite")
        );
    }

    #[test]
    fn serde_round_trips_and_validates() {
        for u in [
            Uncertainty::from(BoxSpread::parse("k=10%,h=0.07:0.1").unwrap()),
            Uncertainty::from(
                BoxSpread::from_intervals(&seed(), [[1.0, 1.1], [0.08, 0.09], [0.05, 0.06]])
                    .unwrap(),
            ),
            Uncertainty::from(
                RelativeGaussian::new([[4e-4, 0.0, 0.0], [0.0, 9e-4, 0.0], [0.0, 0.0, 1e-3]])
                    .unwrap(),
            ),
        ] {
            let text = serde_json::to_string(&u).unwrap();
            let back: Uncertainty = serde_json::from_str(&text).unwrap();
            assert_eq!(back, u, "{text}");
        }
        let box_json = r#"{"kind":"uniform_box","k":0.1,"h":0.2,"T":0.2}"#;
        assert!(serde_json::from_str::<Uncertainty>(box_json).is_ok());
        let bad = r#"{"kind":"uniform_box","k":1.5,"h":0.2,"T":0.2}"#;
        let e = serde_json::from_str::<Uncertainty>(bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("out of range"), "{e}");
        let spec: UncertaintySpec = serde_json::from_str("\"k=10%,T=5%\"").unwrap();
        let text = serde_json::to_string(&spec).unwrap();
        assert_eq!(
            serde_json::from_str::<UncertaintySpec>(&text).unwrap(),
            spec
        );
        assert_eq!(
            serde_json::to_string(&UncertaintySpec::Ci95).unwrap(),
            "\"ci95\""
        );
    }

    proptest! {
        // A relative box around p scaled by c is the box around c·p scaled by c.
        #[test]
        fn relative_box_scales_with_the_plant(c in 0.1f64..10.0, d in 0.0f64..0.9) {
            let p = seed();
            let q = Fopdt::new(c * p.k(), c * p.h(), c * p.t()).unwrap();
            let a = PlantBox::relative(&p, d, d, d).unwrap();
            let b = PlantBox::relative(&q, d, d, d).unwrap();
            for (x, y) in [(a.k, b.k), (a.h, b.h), (a.t, b.t)] {
                prop_assert!((c * x[0] - y[0]).abs() <= 1e-12 * y[0].abs().max(1.0));
                prop_assert!((c * x[1] - y[1]).abs() <= 1e-12 * y[1].abs().max(1.0));
            }
        }
    }
}
