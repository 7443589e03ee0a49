//! PI tuning and analysis for wheel-speed loops `C(s) = Kp + Ki/s` around
//! `G(s) = k e^{−hs}/(Ts+1)`, exact in the delay.
//!
//! * [`rules`] — tuning rules: PI-sigma (maximum exponential decay), lambda, Haalman, SIMC,
//!   AMIGO and manual gains.
//! * [`closed_loop`] — the characteristic quasi-polynomial `Δ(s) = T s² + s + k e^{−hs}(Kp s + Ki)`
//!   and its rightmost roots.
//! * [`region`] — D-partition stability regions in the (Kp, Ki) plane for decay levels σ.
//! * [`margins`](mod@margins) — gain, phase and delay margins, maximum sensitivity.
//! * [`fastest`](mod@fastest) — the smallest settling time under overshoot, Ms, fragility
//!   and uncertainty constraints.
//! * [`robust`] — plant uncertainty boxes and worst-case analysis.
//! * [`pipeline`] — several designs at once: analyse a list, pick the fastest without
//!   overshoot, write responses as CSV.
//! * [`analysis`] — everything above for one design, ready for tables and JSON.
//!
//! Units: seconds, rad/s, volts; `Kp` in V/(rad/s), `Ki` in V/rad.
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

pub mod analysis;
pub mod closed_loop;
mod error;
pub mod fastest;
pub mod margins;
pub mod pipeline;
pub mod region;
pub mod robust;
pub mod rules;

pub use analysis::{analyse, AnalysisOptions, DesignReport};
pub use error::TuningError;
pub use fastest::{fastest, fastest_until, FastestInfo, FastestSpec};
pub use margins::{margins, Margins};
pub use region::{stability_region, StabilityRegion};
pub use robust::{worst_case, PlantBox, RobustReport};
pub use rules::{dedup_methods, tune, tune_until, Design, Method};
