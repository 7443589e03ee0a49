use thiserror::Error;

/// Why a design or an analysis was refused.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum TuningError {
    /// A method that needs a dead time got `h = 0`.
    #[error("method '{method}' needs a dead time h > 0 (got h = 0): {why}")]
    NeedsDelay {
        /// Method name.
        method: &'static str,
        /// Why, in words.
        why: &'static str,
    },
    /// A method defined only for stable plants got `T < 0`.
    #[error(
        "method '{method}' is defined for open-loop stable plants (T > 0) only, got T = {}; \
         use 'sigma' or 'manual' for unstable plants",
        tandem_json::Num(*.t)
    )]
    UnstablePlant {
        /// Method name.
        method: &'static str,
        /// The time constant \[s\].
        t: f64,
    },
    /// No PI-sigma design exists (e.g. unstable plant with too large a delay).
    #[error("no PI-sigma design: {0}")]
    NoSigmaDesign(String),
    /// A tuning parameter outside its range.
    #[error("{name} = {} is out of range: accepted {accepted}", tandem_json::Num(*.value))]
    BadParameter {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// The accepted range.
        accepted: &'static str,
    },
    /// Unknown method name.
    #[error(
        "unknown method '{0}': accepted sigma, lambda, haalman, simc, amigo, fastest, manual, all"
    )]
    UnknownMethod(String),
    /// No PI meets the constraints of a constrained design.
    #[error("no PI meets the constraint {constraint}: {detail}")]
    Infeasible {
        /// The constraint that bites.
        constraint: &'static str,
        /// Details.
        detail: String,
    },
    /// A method of a single-method request failed.
    #[error("method '{method}': {source}")]
    Method {
        /// Method name.
        method: &'static str,
        /// Why.
        source: Box<TuningError>,
    },
    /// Every method of a list failed.
    #[error("no method could be applied: {reasons}")]
    NoMethodApplies {
        /// The reasons, said once when all are the same.
        reasons: String,
    },
    /// Responses were asked for but every loop is unstable.
    #[error("no stable design to write: every closed loop is unstable")]
    NothingToWrite,
    /// The search was stopped by its caller (a `*_until` entry point's flag was set) before it
    /// finished; nothing it found is returned.
    #[error("{what} stopped before it finished (cancelled)")]
    Cancelled {
        /// What was stopped, e.g. `the fastest search`.
        what: &'static str,
    },
    /// Writing output failed.
    #[error("write error: {0}")]
    Io(String),
    /// Plant or simulation error.
    #[error(transparent)]
    Plant(#[from] tandem_plant::PlantError),
    /// Controller configuration error.
    #[error(transparent)]
    Pi(#[from] tandem_pi::PiError),
    /// Root-finder error.
    #[error(transparent)]
    Spectrum(#[from] tandem_spectrum::SpectrumError),
}

/// `value` if finite and > 0.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, TuningError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(TuningError::BadParameter {
            name,
            value,
            accepted: "a finite number > 0",
        })
    }
}
