//! Wheel-speed plants `G(s) = k e^{-hs} / (T s + 1)` (first order plus dead time, FOPDT),
//! their exact-delay sampled-data simulation, and step-response metrics.
//!
//! Units: input in volts \[V\], output wheel speed \[rad/s\], times in seconds \[s\].
//! The delay is never approximated: sample intervals are split exactly where the delayed
//! input switches, so a zero-order-hold input gives the exact plant response at any sample
//! period, whether or not `h` is a multiple of it.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

pub mod continuous;
mod error;
mod fopdt;
pub mod metrics;
pub mod noise;
pub mod segment;
pub mod sim;
pub mod uncertainty;

pub use continuous::{
    continuous_metrics, continuous_metrics_until, continuous_response, digital_response, Accuracy,
    Convergence, EarlyStop, ResponseRun, ResponseSpec,
};
pub use error::PlantError;
pub use fopdt::Fopdt;
pub use metrics::{DisturbanceMetrics, StepMetrics};
pub use sim::{DelayedFopdt, LoopResponse, LoopSpec};
pub use uncertainty::{BoxSpread, PlantBox, RelativeGaussian, Uncertainty, UncertaintySpec, Width};
