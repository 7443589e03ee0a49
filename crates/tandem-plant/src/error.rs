use thiserror::Error;

/// Bad input to a plant or a simulation.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum PlantError {
    /// A parameter was NaN or infinite.
    #[error("{name} must be a finite number, got {value}")]
    NotFinite {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
    },
    /// A parameter outside its accepted range.
    #[error("{name} = {value} is out of range: accepted {accepted}")]
    OutOfRange {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// The accepted range, in words.
        accepted: &'static str,
    },
    /// An unknown built-in plant name.
    #[error("unknown plant '{name}': built-in plants are {known}")]
    UnknownPlant {
        /// The name given.
        name: String,
        /// Comma-separated list of known names.
        known: String,
    },
    /// A controller configuration error.
    #[error(transparent)]
    Pi(#[from] tandem_pi::PiError),
}

/// `value` if finite, else [`PlantError::NotFinite`].
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64, PlantError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PlantError::NotFinite { name, value })
    }
}

/// `value` if finite and > 0.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, PlantError> {
    finite(name, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(PlantError::OutOfRange {
            name,
            value,
            accepted: "> 0",
        })
    }
}
