use num_complex::Complex64;

use crate::SpectrumError;

/// A quasi-polynomial `f(s) = P0(s) + P1(s) e^{−hs}` with real coefficients in ascending
/// order (`p0[i]` multiplies `s^i`) and delay `h >= 0` \[s\].
#[derive(Debug, Clone, PartialEq)]
pub struct QuasiPolynomial {
    p0: Vec<f64>,
    p1: Vec<f64>,
    h: f64,
}

fn trim(mut p: Vec<f64>) -> Vec<f64> {
    while p.last().is_some_and(|c| *c == 0.0) {
        p.pop();
    }
    p
}

impl QuasiPolynomial {
    /// Validated quasi-polynomial. Trailing zero coefficients are dropped; it must be retarded
    /// (`deg P1 < deg P0`), unless `h = 0`, when `P0 + P1` is an ordinary polynomial.
    pub fn new(p0: Vec<f64>, p1: Vec<f64>, h: f64) -> Result<Self, SpectrumError> {
        for &c in &p0 {
            if !c.is_finite() {
                return Err(SpectrumError::NotFinite {
                    name: "P0 coefficient",
                    value: c,
                });
            }
        }
        for &c in &p1 {
            if !c.is_finite() {
                return Err(SpectrumError::NotFinite {
                    name: "P1 coefficient",
                    value: c,
                });
            }
        }
        if !h.is_finite() {
            return Err(SpectrumError::NotFinite {
                name: "h",
                value: h,
            });
        }
        if h < 0.0 {
            return Err(SpectrumError::NegativeDelay(h));
        }
        let (mut p0, mut p1) = (trim(p0), trim(p1));
        if h == 0.0 || p1.is_empty() {
            // Delay-free: fold P1 into P0.
            if p0.len() < p1.len() {
                p0.resize(p1.len(), 0.0);
            }
            for (a, b) in p0.iter_mut().zip(&p1) {
                *a += b;
            }
            p0 = trim(p0);
            p1.clear();
            if p0.is_empty() {
                return Err(SpectrumError::ZeroPolynomial);
            }
            return Ok(Self { p0, p1, h: 0.0 });
        }
        if p0.is_empty() {
            return Err(SpectrumError::ZeroPolynomial);
        }
        if p1.len() >= p0.len() {
            return Err(SpectrumError::NotRetarded {
                deg_p0: p0.len() - 1,
                deg_p1: p1.len() - 1,
            });
        }
        Ok(Self { p0, p1, h })
    }

    /// Coefficients of `P0`, ascending.
    #[must_use]
    pub fn p0(&self) -> &[f64] {
        &self.p0
    }
    /// Coefficients of `P1`, ascending (empty when delay-free).
    #[must_use]
    pub fn p1(&self) -> &[f64] {
        &self.p1
    }
    /// Delay `h` \[s\] (0 when delay-free).
    #[must_use]
    pub fn h(&self) -> f64 {
        self.h
    }
    /// Degree of `P0`, the number of state variables of the equivalent DDE.
    #[must_use]
    pub fn degree(&self) -> usize {
        self.p0.len() - 1
    }
    /// `true` when there is no delayed term.
    #[must_use]
    pub fn is_polynomial(&self) -> bool {
        self.p1.is_empty()
    }

    /// `f(s)`.
    #[must_use]
    pub fn eval(&self, s: Complex64) -> Complex64 {
        let mut d = [Complex64::new(0.0, 0.0); 1];
        self.derivatives(s, &mut d);
        d[0]
    }

    /// `out[j] = f^{(j)}(s)` for `j < out.len()`, using
    /// `f^{(j)} = P0^{(j)} + e^{−hs} Σ_i C(j,i) (−h)^{j−i} P1^{(i)}`.
    pub fn derivatives(&self, s: Complex64, out: &mut [Complex64]) {
        let m = out.len();
        let p0d = poly_derivs(&self.p0, s, m);
        if self.p1.is_empty() {
            out.copy_from_slice(&p0d[..m]);
            return;
        }
        let p1d = poly_derivs(&self.p1, s, m);
        let e = (-self.h * s).exp();
        for j in 0..m {
            let mut acc = Complex64::new(0.0, 0.0);
            let mut binom = 1.0;
            for (i, p1di) in p1d.iter().enumerate().take(j + 1) {
                // C(j, i) built incrementally: C(j, i+1) = C(j, i) (j − i) / (i + 1).
                acc += binom * (-self.h).powi((j - i) as i32) * p1di;
                binom = binom * (j - i) as f64 / (i + 1) as f64;
            }
            out[j] = p0d[j] + e * acc;
        }
    }

    /// Magnitude scale of the terms of `f^{(j)}(s)`, used to judge "numerically zero".
    #[must_use]
    pub fn term_scale(&self, s: Complex64, j: usize) -> f64 {
        let abs0: Vec<f64> = self.p0.iter().map(|c| c.abs()).collect();
        let abs1: Vec<f64> = self.p1.iter().map(|c| c.abs()).collect();
        let r = Complex64::new(s.norm(), 0.0);
        let a = poly_derivs(&abs0, r, j + 1)[j].re;
        if abs1.is_empty() {
            return a;
        }
        let b = poly_derivs(&abs1, r, j + 1);
        let e = (-self.h * s.re).exp();
        let mut acc = 0.0;
        for (i, bi) in b.iter().enumerate() {
            acc += self.h.powi((j - i) as i32) * bi.re;
        }
        a + e * acc
    }
}

/// `[p(s), p'(s), …, p^{(m−1)}(s)]`: Horner on the coefficient list, differentiated in place.
fn poly_derivs(p: &[f64], s: Complex64, m: usize) -> Vec<Complex64> {
    let mut out = vec![Complex64::new(0.0, 0.0); m];
    let mut c: Vec<f64> = p.to_vec();
    for o in out.iter_mut() {
        if c.is_empty() {
            break;
        }
        *o = c
            .iter()
            .rev()
            .fold(Complex64::new(0.0, 0.0), |acc, &a| acc * s + a);
        c = c
            .iter()
            .enumerate()
            .skip(1)
            .map(|(i, &a)| a * i as f64)
            .collect();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        let qp = QuasiPolynomial::new(vec![2.0, 1.0, 0.056], vec![5.0, 0.3], 0.084).unwrap();
        let s = Complex64::new(-3.0, 7.0);
        let mut d = [Complex64::new(0.0, 0.0); 4];
        qp.derivatives(s, &mut d);
        let eps = 1e-5;
        for j in 0..3 {
            let mut a = [Complex64::new(0.0, 0.0); 4];
            let mut b = [Complex64::new(0.0, 0.0); 4];
            qp.derivatives(s + eps, &mut a);
            qp.derivatives(s - eps, &mut b);
            let fd = (a[j] - b[j]) / (2.0 * eps);
            assert!(
                (fd - d[j + 1]).norm() < 1e-6 * (1.0 + d[j + 1].norm()),
                "j={j}"
            );
        }
    }

    #[test]
    fn validation() {
        assert!(matches!(
            QuasiPolynomial::new(vec![1.0, 1.0], vec![1.0, 1.0], 1.0),
            Err(SpectrumError::NotRetarded { .. })
        ));
        assert!(QuasiPolynomial::new(vec![0.0], vec![], 1.0).is_err());
        assert!(QuasiPolynomial::new(vec![1.0, f64::NAN], vec![], 1.0).is_err());
        assert!(QuasiPolynomial::new(vec![1.0, 1.0], vec![1.0], -1.0).is_err());
        // h = 0 folds P1 into P0, so equal degrees are fine.
        let q = QuasiPolynomial::new(vec![1.0, 1.0], vec![1.0, 1.0], 0.0).unwrap();
        assert_eq!(q.p0(), &[2.0, 2.0]);
    }
}
