use thiserror::Error;

/// Bad input to a robot, formation, trajectory or cascade model.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum RobotError {
    /// A parameter was NaN or infinite.
    #[error("{name} must be a finite number, got {value}")]
    NotFinite {
        /// Parameter name.
        name: String,
        /// Offending value.
        value: f64,
    },
    /// A parameter outside its accepted range.
    #[error("{name} = {value} is out of range: accepted {accepted}")]
    OutOfRange {
        /// Parameter name.
        name: String,
        /// Offending value.
        value: f64,
        /// The accepted range, in words.
        accepted: String,
    },
    /// Anything else that makes a configuration unusable, with the reason.
    #[error("{name}: {reason}")]
    Invalid {
        /// What is wrong.
        name: String,
        /// Why.
        reason: String,
    },
    /// A plant or simulation error from `tandem-plant`.
    #[error(transparent)]
    Plant(#[from] tandem_plant::PlantError),
    /// A controller configuration error from `tandem-pi`.
    #[error(transparent)]
    Pi(#[from] tandem_pi::PiError),
}

/// `value` if finite.
pub(crate) fn finite(name: &str, value: f64) -> Result<f64, RobotError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(RobotError::NotFinite {
            name: name.to_string(),
            value,
        })
    }
}

/// `value` if finite and > 0.
pub(crate) fn positive(name: &str, value: f64) -> Result<f64, RobotError> {
    if finite(name, value)? > 0.0 {
        Ok(value)
    } else {
        Err(RobotError::OutOfRange {
            name: name.to_string(),
            value,
            accepted: "> 0".to_string(),
        })
    }
}
