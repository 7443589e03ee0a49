use thiserror::Error;

/// Bad input to a plant or a simulation.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum PlantError {
    /// A parameter was NaN or infinite.
    #[error("{name} must be a finite number, got {}", tandem_json::Num(*.value))]
    NotFinite {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
    },
    /// A parameter outside its accepted range.
    #[error("{name} = {} is out of range: accepted {accepted}", tandem_json::Num(*.value))]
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
    /// A record period not shorter than the horizon (a run of one or two samples).
    #[error("record period {period} s must be shorter than the duration {duration} s")]
    RecordPeriodNotBelowDuration {
        /// Record period \[s\].
        period: f64,
        /// Horizon \[s\].
        duration: f64,
    },
    /// A control period not shorter than the horizon.
    #[error("control period {period} s must be shorter than the duration {duration} s")]
    ControlPeriodNotBelowDuration {
        /// Control period \[s\].
        period: f64,
        /// Horizon \[s\].
        duration: f64,
    },
    /// More recorded samples than the memory bound allows.
    #[error("{samples:.3e} recorded samples exceed the bound of {bound} per response (memory)")]
    TooManyRecorded {
        /// Samples asked for.
        samples: f64,
        /// The bound.
        bound: usize,
    },
    /// More integration steps than the time bound allows.
    #[error(
        "duration {duration} s at integration step {step:.3e} s needs {steps:.3e} steps, \
         above the bound of {bound:.0e}"
    )]
    TooManySteps {
        /// Horizon \[s\].
        duration: f64,
        /// Integration step \[s\].
        step: f64,
        /// Steps needed.
        steps: f64,
        /// The bound.
        bound: f64,
    },
    /// A delay line longer than the memory bound allows.
    #[error("the delay line needs {points:.3e} points, above the bound of {bound:.0e} (memory)")]
    DelayLineTooLong {
        /// Points needed.
        points: f64,
        /// The bound.
        bound: f64,
    },
    /// The simulated loop diverged to non-finite values.
    #[error("the response diverged (non-finite) at t = {} s", tandem_json::Num(*.time))]
    Diverged {
        /// Time \[s\].
        time: f64,
    },
    /// A bad plant uncertainty (a box, intervals or a covariance).
    #[error("uncertainty of {parameter}: {why}")]
    Uncertainty {
        /// `k`, `h`, `T`, or `k, h and T`.
        parameter: &'static str,
        /// Why, in words, with the values.
        why: String,
    },
    /// An uncertainty spec that does not parse.
    #[error("{why}")]
    UncertaintySpec {
        /// Why, in words.
        why: String,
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
