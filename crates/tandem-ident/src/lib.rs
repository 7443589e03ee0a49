//! Identification of wheel-speed plants `G(s) = k e^{−hs}/(Ts+1)` from measured data, as in the
//! paper's section 3 ("System parameter's identification", PSO), made trustworthy:
//!
//! * [`data`] — streaming CSV loading within size caps, with line-precise validation;
//! * [`model`] — the exact response of the FOPDT model to a zero-order-hold input on any
//!   (also non-uniform) time grid, the delay exact (modified z-transform on uniform grids);
//! * [`pso`] — a seeded global-best particle swarm with Clerc–Kennedy constriction;
//! * [`identify`](mod@identify) — the estimator (variable projection, profile scan, PSO,
//!   refinement, coarse to fine) and its report (fit %, RMSE, residuals, standard errors,
//!   how the optimum was established, warnings);
//! * [`excitation`] — the signals an identification experiment plays (step, PRBS,
//!   multistep, chirp) on one wheel at a time or all;
//! * [`experiment`] — the record of an identification experiment (`experiment.json`)
//!   and each wheel's record cut from its bag;
//! * [`synth`] — synthetic data for tutorials and the demo.
//!
//! Units: SI by default — time \[s\], input \[V\], output \[rad/s\]; the estimator is
//! unit-agnostic and [`identify::Units`] labels other units in the report.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

pub mod data;
mod diagnostics;
mod error;
pub mod excitation;
pub mod experiment;
mod fine;
pub mod identify;
mod lm;
pub mod model;
pub mod pso;
mod record;
mod report;
mod residuals;
mod scan;
mod search;
pub mod synth;
mod uncertainty;

pub use data::{Columns, Dataset};
pub use error::IdentError;
pub use identify::{
    identify, identify_until, Bounds, Covariance, IdentOptions, Identification,
    IdentificationSchema, IntervalMethod, Parameter, WarningCode,
};
