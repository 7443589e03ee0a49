//! tandem's request layer: the typed requests that every front end parses into, validated
//! once, with errors that name the field as both front ends spell it.
//!
//! - [`PlantRequest`]: a built-in plant or `k, h, T` (eq. (3) of the paper's model
//!   `G(s) = k e^{-hs} / (T s + 1)`).
//! - [`DesignRequest`]: the rule parameters, the manual gains, the `fastest` constraints, the
//!   uncertainty and the method list ([`DesignRequest::methods`], the only method-list
//!   parser).
//! - [`AnalysisRequest`]: horizon, recording period, settling band, control period.
//! - [`IdentifyRequest`]: columns, unit labels, swarm, bounds, refinement.
//! - [`RegionRequest`]: the decay levels and the boundary resolution of a region.
//!
//! Each derives `Deserialize` (the server's JSON bodies and query strings) and, with the
//! `clap` feature, `clap::Args` (the CLI flattens them). A [`RequestError`] names the CLI
//! flag and the JSON key: `--max-ms / max_ms: must be a finite number > 1, got 0.5`.
//!
//! Units: SI and radians throughout (k in (rad/s)/V, h and T in s, Kp in V/(rad/s), Ki in
//! V/rad, σ in 1/s).

#![warn(missing_docs)]

mod analysis;
mod design;
mod field;
mod identify;
pub mod lenient;
mod plant;
mod region;

pub use analysis::{AnalysisRequest, MAX_DURATION_SCALES};
pub use design::{resolve_uncertainty, split_list, DesignRequest, METHODS, METHOD_NAMES};
pub use field::{num, Field, RequestError};
pub use identify::{ident_field, IdentifyRequest};
pub use plant::PlantRequest;
pub use region::{RegionRequest, MAX_LEVELS, MAX_REGION_VERTICES};
