//! Rightmost roots: candidates from the discretised generator, Newton refinement, multiplicity
//! detection and an argument-principle check.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::argument::count_roots_in_rectangle;
use crate::igd::generator_eigenvalues;
use crate::{QuasiPolynomial, SpectrumError};

/// What region to search and how hard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RootOptions {
    /// Find every root with `Re s > re_min` \[1/s\]. `None`: `−2/h` for a quasi-polynomial (well
    /// left of any dominant root of a loop whose delay is `h`), every root for a polynomial.
    pub re_min: Option<f64>,
    /// Largest number of Chebyshev intervals the discretisation may grow to.
    pub max_nodes: usize,
}

impl Default for RootOptions {
    fn default() -> Self {
        Self {
            re_min: None,
            max_nodes: 320,
        }
    }
}

impl RootOptions {
    /// Every root right of `re_min`.
    #[must_use]
    pub fn with_re_min(re_min: f64) -> Self {
        Self {
            re_min: Some(re_min),
            ..Self::default()
        }
    }
}

/// One characteristic root.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Root {
    /// Real part \[1/s\] (decay rate if negative).
    pub re: f64,
    /// Imaginary part \[rad/s\].
    pub im: f64,
    /// Multiplicity (1 simple, 2 double, ...), judged numerically.
    pub multiplicity: usize,
    /// `|f(s)|` relative to the magnitude of its terms: ~1e-16 for an accurate simple root.
    pub residual: f64,
}

impl Root {
    /// The root as a complex number.
    #[must_use]
    pub fn value(&self) -> Complex64 {
        Complex64::new(self.re, self.im)
    }
}

/// How the completeness of the root list was established.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Verification {
    /// Delay-free: all roots of the polynomial are its companion eigenvalues.
    Polynomial,
    /// The argument principle counted the same number of roots (with multiplicity).
    ArgumentPrinciple {
        /// Roots counted in the search region.
        count: usize,
    },
    /// The count did not match at the largest discretisation, or could not be made: the list
    /// may be incomplete.
    Unverified {
        /// Roots found (with multiplicity).
        found: usize,
        /// Roots counted, when the count succeeded.
        counted: Option<usize>,
    },
}

/// Roots right of `re_min`, sorted by decreasing real part (then decreasing imaginary part).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spectrum {
    /// The roots, conjugate pairs both listed.
    pub roots: Vec<Root>,
    /// Left edge of the search region \[1/s\].
    pub re_min: f64,
    /// Largest real part of any root (the spectral abscissa) \[1/s\]; `None` if no root lies
    /// right of `re_min`.
    pub spectral_abscissa: Option<f64>,
    /// Chebyshev intervals used in the last discretisation (0 for a polynomial).
    pub nodes: usize,
    /// How completeness was checked.
    pub verification: Verification,
}

impl Spectrum {
    /// `true` when completeness was verified.
    #[must_use]
    pub fn is_verified(&self) -> bool {
        !matches!(self.verification, Verification::Unverified { .. })
    }
}

/// Radius `R` such that every root with `Re s >= sigma` satisfies `|s| < R`.
///
/// A root has `|P0(s)| = |P1(s)| |e^{−hs}| <= |P1(s)| e^{−hσ}`, while for `|s| = ρ`
/// `|P0(s)| >= |a_n| ρ^n − Σ_{i<n} |a_i| ρ^i`; the first exceeds the second for all
/// `ρ >= R`, found by bisection on the monotone `|a_n| − Σ |a_i| ρ^{i−n} − e^{−hσ} Σ |b_i| ρ^{i−n}`.
#[must_use]
pub fn root_bound(qp: &QuasiPolynomial, sigma: f64) -> f64 {
    let n = qp.degree() as i32;
    let a = qp.p0();
    let an = a[n as usize].abs();
    let e = if qp.is_polynomial() {
        0.0
    } else {
        (-qp.h() * sigma).exp()
    };
    let g = |r: f64| {
        let mut v = an;
        for (i, c) in a.iter().enumerate().take(n as usize) {
            v -= c.abs() * r.powi(i as i32 - n);
        }
        for (i, c) in qp.p1().iter().enumerate() {
            v -= e * c.abs() * r.powi(i as i32 - n);
        }
        v
    };
    if n == 0 {
        return 0.0;
    }
    let mut hi = 1e-12;
    while g(hi) <= 0.0 && hi < 1e300 {
        hi *= 2.0;
    }
    let mut lo = hi / 2.0;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi * 1.001
}

/// Every root of `qp` with `Re s > re_min`, verified complete where possible.
///
/// Outcomes that are numerical rather than input errors (an incomplete count) are reported in
/// [`Spectrum::verification`]; `Err` means bad input or a failed eigenvalue solve.
pub fn rightmost_roots(
    qp: &QuasiPolynomial,
    opts: &RootOptions,
) -> Result<Spectrum, SpectrumError> {
    if let Some(r) = opts.re_min {
        if !r.is_finite() {
            return Err(SpectrumError::BadRegion(r));
        }
    }
    if qp.degree() == 0 {
        return Ok(Spectrum {
            roots: vec![],
            re_min: opts.re_min.unwrap_or(f64::MIN),
            spectral_abscissa: None,
            nodes: 0,
            verification: Verification::Polynomial,
        });
    }
    if qp.is_polynomial() {
        let eigs = generator_eigenvalues(qp, 0)?;
        let scale = eigs.iter().fold(1e-300, |m: f64, z| m.max(z.norm()));
        let mut roots = resolve(qp, &eigs, scale);
        let re_min = opts.re_min.unwrap_or(f64::MIN);
        roots.retain(|r| r.re > re_min);
        return Ok(finish(roots, re_min, 0, Verification::Polynomial));
    }
    let h = qp.h();
    let scale = 1.0 / h;
    let mut re_min = opts.re_min.unwrap_or(-2.0 / h);
    // Roots could lie anywhere up to the bound; beyond `MAX_BOUND_TIMES_H` no discretisation
    // can resolve them and no contour count over that rectangle is trustworthy: say so.
    let rh = root_bound(qp, re_min) * h;
    if rh.is_nan() || rh > MAX_BOUND_TIMES_H {
        return Ok(finish(
            Vec::new(),
            re_min,
            0,
            Verification::Unverified {
                found: 0,
                counted: None,
            },
        ));
    }
    let mut nn = 0;
    let mut last = None;
    let mut next = initial_nodes(qp, re_min).min(opts.max_nodes);
    while next > nn {
        nn = next;
        let eigs = generator_eigenvalues(qp, nn)?;
        let bound = root_bound(qp, re_min);
        let margin = 0.05 * (re_min.abs() + scale);
        let cand: Vec<Complex64> = eigs
            .into_iter()
            .filter(|z| z.re > re_min - margin && z.norm() < 2.0 * bound)
            .collect();
        let mut roots = resolve(qp, &cand, scale);
        // If a root sits on the region's edge, nudge the edge left so the count is well posed.
        for _ in 0..3 {
            let close = roots
                .iter()
                .any(|r| (r.re - re_min).abs() < 1e-6 * (re_min.abs() + scale));
            if !close {
                break;
            }
            re_min -= 1e-4 * (re_min.abs() + scale);
        }
        roots.retain(|r| r.re > re_min);
        let found: usize = roots.iter().map(|r| r.multiplicity).sum();
        let bound = root_bound(qp, re_min);
        let counted = count_roots_in_rectangle(qp, re_min.max(-bound), bound, -bound, bound);
        if counted == Some(found) {
            return Ok(finish(
                roots,
                re_min,
                nn,
                Verification::ArgumentPrinciple { count: found },
            ));
        }
        last = Some((roots, found, counted));
        next = (nn * 3 / 2).min(opts.max_nodes);
    }
    let (roots, found, counted) = last.unwrap_or_default();
    Ok(finish(
        roots,
        re_min,
        nn,
        Verification::Unverified { found, counted },
    ))
}

/// Largest `R h` (root bound times delay) for which roots are searched.
pub const MAX_BOUND_TIMES_H: f64 = 1e6;

/// Chebyshev intervals for a first try: enough to resolve `|λ| h` up to the root bound.
fn initial_nodes(qp: &QuasiPolynomial, re_min: f64) -> usize {
    let rh = root_bound(qp, re_min) * qp.h();
    ((0.6 * rh).ceil() + 14.0).clamp(14.0, 1000.0) as usize
}

fn finish(mut roots: Vec<Root>, re_min: f64, nodes: usize, verification: Verification) -> Spectrum {
    roots.sort_by(|a, b| b.re.total_cmp(&a.re).then(b.im.total_cmp(&a.im)));
    let spectral_abscissa = roots.first().map(|r| r.re);
    Spectrum {
        roots,
        re_min,
        spectral_abscissa,
        nodes,
        verification,
    }
}

fn cluster_radius(z: Complex64, scale: f64) -> f64 {
    1e-3 * (z.norm() + 0.01 * scale)
}

/// Turn candidate points into refined, de-duplicated roots with multiplicities.
fn resolve(qp: &QuasiPolynomial, cand: &[Complex64], scale: f64) -> Vec<Root> {
    // Single-linkage clusters of candidates closer than the cluster radius.
    let mut label: Vec<usize> = (0..cand.len()).collect();
    for i in 0..cand.len() {
        for j in 0..i {
            if (cand[i] - cand[j]).norm() < cluster_radius(cand[i], scale) {
                let (a, b) = (find(&mut label, i), find(&mut label, j));
                label[a] = b;
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<Complex64>> = Default::default();
    for (i, &z) in cand.iter().enumerate() {
        let r = find(&mut label, i);
        groups.entry(r).or_default().push(z);
    }
    let mut out: Vec<Root> = Vec::new();
    for members in groups.values() {
        let mut c = members.iter().sum::<Complex64>() / members.len() as f64;
        let rho = cluster_radius(c, scale);
        if c.im < -rho {
            continue; // the conjugate cluster handles it
        }
        if c.im.abs() <= rho {
            c.im = 0.0;
        }
        for r in resolve_cluster(qp, c, members, scale) {
            push_unique(&mut out, r, scale);
            if r.im.abs() > 0.0 {
                push_unique(&mut out, Root { im: -r.im, ..r }, scale);
            }
        }
    }
    out
}

fn find(label: &mut [usize], mut i: usize) -> usize {
    while label[i] != i {
        label[i] = label[label[i]];
        i = label[i];
    }
    i
}

fn push_unique(out: &mut Vec<Root>, r: Root, scale: f64) {
    let tol = 1e-7 * (r.value().norm() + 0.01 * scale);
    if let Some(existing) = out
        .iter_mut()
        .find(|e| (e.value() - r.value()).norm() < tol)
    {
        existing.multiplicity = existing.multiplicity.max(r.multiplicity);
    } else {
        out.push(r);
    }
}

fn residual(qp: &QuasiPolynomial, s: Complex64) -> f64 {
    qp.eval(s).norm() / qp.term_scale(s, 0).max(f64::MIN_POSITIVE)
}

/// Newton on `f^{(d)}` from `s`: converges quadratically to a root of multiplicity `d + 1` of
/// `f` (a simple root of `f^{(d)}`).
fn newton_on_derivative(
    qp: &QuasiPolynomial,
    mut s: Complex64,
    d: usize,
    scale: f64,
) -> Option<Complex64> {
    let mut buf = [Complex64::new(0.0, 0.0); 6];
    for _ in 0..80 {
        qp.derivatives(s, &mut buf[..d + 2]);
        let den = buf[d + 1];
        if den.norm() == 0.0 {
            return None;
        }
        let step = buf[d] / den;
        s -= step;
        if !(s.re.is_finite() && s.im.is_finite()) {
            return None;
        }
        if step.norm() <= 4.0 * f64::EPSILON * (s.norm() + scale) {
            return Some(s);
        }
    }
    // Slow convergence (e.g. a multiple root treated as simple) still ends near the root.
    Some(s)
}

/// `true` when `f^{(j)}(s)` is numerically zero for all `j < m`.
fn has_multiplicity(qp: &QuasiPolynomial, s: Complex64, m: usize) -> bool {
    let mut buf = [Complex64::new(0.0, 0.0); 6];
    qp.derivatives(s, &mut buf[..m]);
    (0..m).all(|j| buf[j].norm() <= 1e-7 * qp.term_scale(s, j).max(f64::MIN_POSITIVE))
}

fn resolve_cluster(
    qp: &QuasiPolynomial,
    centre: Complex64,
    members: &[Complex64],
    scale: f64,
) -> Vec<Root> {
    let c = members.len().min(4);
    // A cluster of c candidates is most likely one root of multiplicity c.
    for m in (2..=c).rev() {
        if let Some(s) = newton_on_derivative(qp, centre, m - 1, scale) {
            if (s - centre).norm() < 10.0 * cluster_radius(centre, scale)
                && has_multiplicity(qp, s, m)
            {
                return vec![Root {
                    re: s.re,
                    im: s.im,
                    multiplicity: m,
                    residual: residual(qp, s),
                }];
            }
        }
    }
    // Otherwise distinct (possibly close) simple roots: Newton deflated by those already found.
    let mut found: Vec<Complex64> = Vec::new();
    for &z0 in members.iter().take(4) {
        let start = if c == 1 || members.len() == 1 {
            centre
        } else {
            z0
        };
        if let Some(s) = deflated_newton(qp, start, &found, scale) {
            if !found
                .iter()
                .any(|f| (f - s).norm() < 1e-7 * (s.norm() + 0.01 * scale))
            {
                found.push(s);
            }
        }
    }
    found
        .into_iter()
        .map(|s| {
            let s = if s.im.abs() <= 1e-10 * (s.norm() + scale) {
                Complex64::new(s.re, 0.0)
            } else {
                s
            };
            Root {
                re: s.re,
                im: s.im,
                multiplicity: 1,
                residual: residual(qp, s),
            }
        })
        .collect()
}

fn deflated_newton(
    qp: &QuasiPolynomial,
    mut s: Complex64,
    found: &[Complex64],
    scale: f64,
) -> Option<Complex64> {
    let mut buf = [Complex64::new(0.0, 0.0); 2];
    for _ in 0..100 {
        qp.derivatives(s, &mut buf);
        if buf[0].norm() == 0.0 {
            return Some(s);
        }
        let mut ratio = buf[1] / buf[0];
        for &r in found {
            ratio -= 1.0 / (s - r);
        }
        if ratio.norm() == 0.0 {
            return None;
        }
        let step = 1.0 / ratio;
        s -= step;
        if !(s.re.is_finite() && s.im.is_finite()) {
            return None;
        }
        if step.norm() <= 4.0 * f64::EPSILON * (s.norm() + scale) {
            return Some(s);
        }
    }
    (residual(qp, s) < 1e-8).then_some(s)
}
