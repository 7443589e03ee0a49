//! Roots of retarded quasi-polynomials `f(s) = P0(s) + P1(s) e^{−hs}` (`deg P1 < deg P0`),
//! the characteristic functions of linear time-delay systems, computed exactly in the delay.
//!
//! Method:
//! 1. **Candidates** — Chebyshev pseudospectral discretisation of the infinitesimal generator
//!    of the equivalent delay-differential equation (Breda, Maset & Vermiglio, *SIAM J. Sci.
//!    Comput.* 27(2):482–495, 2005, doi:10.1137/030601600); its eigenvalues approximate the
//!    rightmost characteristic roots with spectral accuracy.
//! 2. **Refinement** — Newton's method on the exact `f`; clustered candidates are resolved as a
//!    multiple root (Newton on `f^{(m−1)}`, checked by the vanishing of lower derivatives) or,
//!    failing that, as distinct roots by deflated Newton.
//! 3. **Verification** — an argument-principle count of the roots inside a region that provably
//!    contains every root with `Re s > re_min` (see [`root_bound`]); a mismatch refines the
//!    discretisation and retries, and is reported, never hidden.
//!
//! ```
//! use tandem_spectrum::{rightmost_roots, QuasiPolynomial, RootOptions};
//! // s + e^{-s}: rightmost roots are W_k(-1), the Lambert W branches k = 0, -1.
//! let qp = QuasiPolynomial::new(vec![0.0, 1.0], vec![1.0], 1.0).unwrap();
//! let sp = rightmost_roots(&qp, &RootOptions::with_re_min(-2.0)).unwrap();
//! let sa = sp.spectral_abscissa.unwrap();
//! assert!((sa - (-0.318_131_505_204_764_1)).abs() < 1e-12);
//! ```
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

mod argument;
mod error;
mod igd;
mod quasi;
mod roots;

pub use argument::count_roots_in_rectangle;
pub use error::SpectrumError;
pub use quasi::QuasiPolynomial;
pub use roots::{rightmost_roots, root_bound, Root, RootOptions, Spectrum, Verification};
