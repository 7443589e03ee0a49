use thiserror::Error;

/// Bad input to a robot, formation, trajectory or cascade model, or a run that could not
/// finish.
///
/// `name` fields are paths into the library's own types ([`crate::FormationConfig`] field
/// names such as `step`, `gains[2]`, `robots[0].point`); a front end that reads another
/// format maps them to its own keys with [`RobotError::rename`].
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum RobotError {
    /// A parameter was NaN or infinite.
    #[error("{name} must be a finite number, got {}", tandem_json::Num(*.value))]
    NotFinite {
        /// Parameter name.
        name: String,
        /// Offending value.
        value: f64,
    },
    /// A parameter outside its accepted range.
    #[error("{name} = {} is out of range: accepted {accepted}", tandem_json::Num(*.value))]
    OutOfRange {
        /// Parameter name.
        name: String,
        /// Offending value.
        value: f64,
        /// The accepted range, in words.
        accepted: String,
    },
    /// A period that is not a whole multiple of the integration step.
    #[error(
        "{name} = {} s must be a whole multiple of the integration step {} s",
        tandem_json::Num(*.period),
        tandem_json::Num(*.step)
    )]
    StepNotMultiple {
        /// Parameter name.
        name: String,
        /// The period \[s\].
        period: f64,
        /// The integration step \[s\].
        step: f64,
    },
    /// More integration steps than a run supports.
    #[error(
        "{name}: duration / step = {steps:.3e} integration steps; at most {max:.0e} are supported"
    )]
    TooManySteps {
        /// Parameter name (the step).
        name: String,
        /// Steps asked for.
        steps: f64,
        /// The bound.
        max: f64,
    },
    /// More robots than one formation supports.
    #[error("{name}: {count} robots; at most {max} robots are supported in one formation")]
    TooManyRobots {
        /// Parameter name (the robot list).
        name: String,
        /// Robots given.
        count: usize,
        /// The bound ([`crate::engine::MAX_ROBOTS`]).
        max: usize,
    },
    /// More robot-steps than one run supports.
    #[error(
        "{name}: {robots} robots x {steps:.3e} integration steps = {work:.3e} robot-steps; at \
         most {max:.0e} are supported (shorten the duration or enlarge the step)",
        work = *robots as f64 * steps
    )]
    TooMuchWork {
        /// Parameter name (the step).
        name: String,
        /// Robots.
        robots: usize,
        /// Integration steps.
        steps: f64,
        /// The bound ([`crate::engine::MAX_ROBOT_STEPS`]).
        max: f64,
    },
    /// More recorded rows than a run writes.
    #[error(
        "{name}: {rows} recorded rows exceed the bound of {max} rows; use a sample period of \
         at least {min_period:.6e} s"
    )]
    TooManyRows {
        /// Parameter name (the sample period).
        name: String,
        /// Rows asked for.
        rows: u64,
        /// The bound.
        max: u64,
        /// The smallest sample period (a multiple of the step) that fits \[s\].
        min_period: f64,
    },
    /// A formation gain too high for the sampled law at this control period.
    #[error(
        "{name} = {} 1/s is out of range: accepted < 2 / control period = {} 1/s \
         (sampled every {} s, the error e[n+1] = (1 - k Tc) e[n] diverges for \
         k Tc >= 2; k Tc < 1 avoids oscillation)",
        tandem_json::Num(*gain),
        tandem_json::Num(2.0 / control_period),
        tandem_json::Num(*control_period)
    )]
    GainTooHighForPeriod {
        /// Parameter name.
        name: String,
        /// The gain \[1/s\].
        gain: f64,
        /// The control period \[s\].
        control_period: f64,
    },
    /// A desired distance that reaches zero.
    #[error(
        "{name} must stay > 0 m at every time: it reaches {value} m at t = {time} s (the \
         bearing of two coincident points is undefined)"
    )]
    DistanceNotPositive {
        /// Parameter name.
        name: String,
        /// Lowest value found \[m\].
        value: f64,
        /// When \[s\].
        time: f64,
    },
    /// Two robots that start at (nearly) the same point.
    #[error(
        "{name}: {first} and {second} start at the same point ({distance:.3e} m apart, below \
         {limit} m: the bearing is undefined)"
    )]
    SameStart {
        /// Parameter name.
        name: String,
        /// First robot.
        first: String,
        /// Second robot.
        second: String,
        /// Their distance \[m\].
        distance: f64,
        /// The limit \[m\].
        limit: f64,
    },
    /// The simulated state left the finite numbers (an input far outside its physical
    /// range, or a diverging loop).
    #[error(
        "the simulation diverged at t = {time} s: {what} is no longer finite (check the \
         magnitudes of the poses, the trajectory and the gains)"
    )]
    Diverged {
        /// When \[s\].
        time: f64,
        /// What became non-finite.
        what: &'static str,
    },
    /// The consumer of the recorded samples failed (e.g. a full disk).
    #[error("recording the samples failed: {0}")]
    Sink(String),
    /// The run was stopped from outside (its caller's stop flag) at time `time`.
    #[error("the run was cancelled at t = {time} s")]
    Cancelled {
        /// Simulated time reached \[s\].
        time: f64,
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

impl RobotError {
    /// The same error with its parameter name mapped by `f` (for example from the
    /// library's `step` to a file's `simulation.step`). Errors without a name are returned
    /// unchanged.
    #[must_use]
    pub fn rename(mut self, f: impl FnOnce(&str) -> String) -> Self {
        if let Some(n) = self.name_mut() {
            *n = f(n);
        }
        self
    }

    /// The parameter name, if the error has one.
    #[must_use]
    pub fn name(&self) -> Option<&str> {
        match self {
            Self::NotFinite { name, .. }
            | Self::OutOfRange { name, .. }
            | Self::StepNotMultiple { name, .. }
            | Self::TooManySteps { name, .. }
            | Self::TooManyRobots { name, .. }
            | Self::TooMuchWork { name, .. }
            | Self::TooManyRows { name, .. }
            | Self::GainTooHighForPeriod { name, .. }
            | Self::DistanceNotPositive { name, .. }
            | Self::SameStart { name, .. }
            | Self::Invalid { name, .. } => Some(name),
            _ => None,
        }
    }

    fn name_mut(&mut self) -> Option<&mut String> {
        match self {
            Self::NotFinite { name, .. }
            | Self::OutOfRange { name, .. }
            | Self::StepNotMultiple { name, .. }
            | Self::TooManySteps { name, .. }
            | Self::TooManyRobots { name, .. }
            | Self::TooMuchWork { name, .. }
            | Self::TooManyRows { name, .. }
            | Self::GainTooHighForPeriod { name, .. }
            | Self::DistanceNotPositive { name, .. }
            | Self::SameStart { name, .. }
            | Self::Invalid { name, .. } => Some(name),
            _ => None,
        }
    }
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

/// Largest coordinate magnitude accepted for a position \[m\]: beyond it the plots and the
/// millimetre resolution of the run are meaningless.
pub const MAX_COORDINATE: f64 = 1e6;

/// `value` if finite and within ±[`MAX_COORDINATE`].
pub(crate) fn coordinate(name: &str, value: f64) -> Result<f64, RobotError> {
    if finite(name, value)?.abs() <= MAX_COORDINATE {
        Ok(value)
    } else {
        Err(RobotError::OutOfRange {
            name: name.to_string(),
            value,
            accepted: format!("|value| <= {MAX_COORDINATE:e} m"),
        })
    }
}
