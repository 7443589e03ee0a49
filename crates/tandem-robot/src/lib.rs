//! Robots and formations for tandem (paper sections 2 and 4):
//!
//! * [`kinematics`] — differential drive controlled at an off-axle point, eq. (1), its
//!   inverse and the wheel-speed map;
//! * [`formation`] — the two-robot geometry `p = (x_C, y_C, D, Φ_C)`, eq. (6), its Jacobian
//!   and the tracking law `q̇_ref = J⁺ (ṗ_d + K e)`, eq. (7);
//! * [`trajectory`] — desired paths and time functions with analytic derivatives;
//! * [`cascade`] — the full simulation of Fig. 4 down to each wheel's digital PI and FOPDT
//!   plant (exact delay).
//!
//! Units: SI and radians (m, s, rad, rad/s, V).
#![warn(missing_docs)]

pub mod cascade;
mod error;
pub mod formation;
pub mod kinematics;
pub mod trajectory;

pub use cascade::{simulate, CascadeConfig, InnerLoop, Outcome, RobotSetup, Summary, WheelSetup};
pub use error::RobotError;
pub use formation::{FormationGains, FormationState};
pub use kinematics::DiffDrive;
pub use trajectory::{PlanarPath, Scalar, Spline};
