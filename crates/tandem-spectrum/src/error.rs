use thiserror::Error;

/// Bad input to the root finder.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SpectrumError {
    /// A coefficient or parameter was NaN or infinite.
    #[error("{name} must be finite, got {value}")]
    NotFinite {
        /// Which input.
        name: &'static str,
        /// Offending value.
        value: f64,
    },
    /// Negative delay.
    #[error("delay h = {0} is out of range: accepted h >= 0 s")]
    NegativeDelay(f64),
    /// `P0` is identically zero (no finite spectrum).
    #[error("P0 must have at least one non-zero coefficient")]
    ZeroPolynomial,
    /// `deg P1 >= deg P0`: a neutral (or advanced) quasi-polynomial, not supported.
    #[error(
        "deg P1 = {deg_p1} >= deg P0 = {deg_p0}: only retarded quasi-polynomials \
         (deg P1 < deg P0) are supported"
    )]
    NotRetarded {
        /// Degree of `P0`.
        deg_p0: usize,
        /// Degree of `P1`.
        deg_p1: usize,
    },
    /// The right-region bound `re_min` was not finite.
    #[error("re_min must be finite, got {0}")]
    BadRegion(f64),
    /// The eigenvalue solver did not converge.
    #[error("eigenvalue computation did not converge for a discretisation of size {0}")]
    EigenFailed(usize),
}
