//! Chebyshev pseudospectral discretisation of the infinitesimal generator
//! (Breda, Maset & Vermiglio 2005) for `y^{(n)} + Σ a_i y^{(i)}(t) + Σ b_i y^{(i)}(t−h) = 0`.

use nalgebra::{DMatrix, Schur};
use num_complex::Complex64;

use crate::{QuasiPolynomial, SpectrumError};

/// Companion matrices `(A0, A1)` of `x' = A0 x(t) + A1 x(t−h)` whose characteristic function
/// is `f(s) / a_n` (`a_n` the leading coefficient of `P0`).
fn companion(qp: &QuasiPolynomial) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = qp.degree();
    let an = qp.p0()[n];
    let mut a0 = DMatrix::zeros(n, n);
    let mut a1 = DMatrix::zeros(n, n);
    for i in 0..n.saturating_sub(1) {
        a0[(i, i + 1)] = 1.0;
    }
    for i in 0..n {
        a0[(n - 1, i)] = -qp.p0()[i] / an;
    }
    for (i, b) in qp.p1().iter().enumerate() {
        a1[(n - 1, i)] = -b / an;
    }
    (a0, a1)
}

/// Chebyshev differentiation matrix on `x_j = cos(jπ/N)`, `j = 0..=N` (Trefethen,
/// *Spectral Methods in MATLAB*, 2000, `cheb.m`), diagonal by the negative-sum trick.
fn cheb(nn: usize) -> (Vec<f64>, DMatrix<f64>) {
    let x: Vec<f64> = (0..=nn)
        .map(|j| (std::f64::consts::PI * j as f64 / nn as f64).cos())
        .collect();
    let c = |i: usize| {
        let base = if i == 0 || i == nn { 2.0 } else { 1.0 };
        if i.is_multiple_of(2) {
            base
        } else {
            -base
        }
    };
    let mut d = DMatrix::zeros(nn + 1, nn + 1);
    for i in 0..=nn {
        let mut sum = 0.0;
        for j in 0..=nn {
            if i != j {
                let v = c(i) / (c(j) * (x[i] - x[j]));
                d[(i, j)] = v;
                sum += v;
            }
        }
        d[(i, i)] = -sum;
    }
    (x, d)
}

/// Eigenvalues of the discretised generator with `nn` Chebyshev intervals on `[−h, 0]`.
pub(crate) fn generator_eigenvalues(
    qp: &QuasiPolynomial,
    nn: usize,
) -> Result<Vec<Complex64>, SpectrumError> {
    let n = qp.degree();
    let (a0, a1) = companion(qp);
    if qp.is_polynomial() {
        return eig(a0);
    }
    let (_, d) = cheb(nn);
    let dim = n * (nn + 1);
    let mut a = DMatrix::zeros(dim, dim);
    // Block row 0: x'(0) = A0 x(0) + A1 x(−h); node 0 is θ = 0, node N is θ = −h.
    a.view_mut((0, 0), (n, n)).copy_from(&a0);
    a.view_mut((0, n * nn), (n, n)).copy_from(&a1);
    // Other rows: spectral derivative d/dθ = (2/h) d/dx of the collocated state.
    let scale = 2.0 / qp.h();
    for i in 1..=nn {
        for j in 0..=nn {
            let v = scale * d[(i, j)];
            for k in 0..n {
                a[(n * i + k, n * j + k)] = v;
            }
        }
    }
    eig(a)
}

fn eig(a: DMatrix<f64>) -> Result<Vec<Complex64>, SpectrumError> {
    let dim = a.nrows();
    let schur = Schur::try_new(a, f64::EPSILON, 100_000).ok_or(SpectrumError::EigenFailed(dim))?;
    Ok(schur.complex_eigenvalues().iter().copied().collect())
}
