//! Identification of wheel-speed plants `G(s) = k e^{−hs}/(Ts+1)` from measured data, as in the
//! paper's section 3 ("System parameter's identification", PSO), made trustworthy:
//!
//! * [`data`] — CSV loading with line-precise validation;
//! * [`model`] — the exact response of the FOPDT model to a zero-order-hold input on any
//!   (also non-uniform) time grid, the delay exact;
//! * [`pso`] — a seeded global-best particle swarm with Clerc–Kennedy constriction;
//! * [`lm`] — Levenberg–Marquardt refinement;
//! * [`identify`](mod@identify) — the estimator and its report (fit %, RMSE, residuals,
//!   standard errors);
//! * [`synth`] — synthetic data for tests, tutorials and the demo.
//!
//! Units: time \[s\], input \[V\], output \[rad/s\].
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

pub mod data;
mod error;
pub mod identify;
pub mod lm;
pub mod model;
pub mod pso;
pub mod synth;

pub use data::{Columns, Dataset};
pub use error::IdentError;
pub use identify::{identify, Bounds, IdentOptions, Identification};
