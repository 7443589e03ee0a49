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
//!
//! ```
//! use tandem_robot::formation::{control_law, geometry, tracking_error};
//! use tandem_robot::{FormationGains, FormationState};
//!
//! // Two points 0.6 m apart on the x axis; the formation should be 0.5 m apart, bearing π/2.
//! let q = [-0.3, 0.0, 0.3, 0.0];
//! let p = geometry(&q);
//! assert!((p.distance - 0.6).abs() < 1e-12 && p.bearing.abs() < 1e-12);
//! let desired = FormationState { xc: 0.0, yc: 0.0, distance: 0.5, bearing: std::f64::consts::FRAC_PI_2 };
//! let e = tracking_error(&desired, &p);
//! let k = FormationGains::new([1.0; 4]).unwrap();
//! // Eq. (7) with a resting target: the points move to close the distance and turn the pair.
//! let qd = control_law(&q, &e, &[0.0; 4], &k);
//! assert!(qd[0] > 0.0 && qd[2] < 0.0); // towards each other along x
//! assert!(qd[1] < 0.0 && qd[3] > 0.0); // and rotating counter-clockwise
//! ```
#![warn(missing_docs)]

pub mod cascade;
mod error;
pub mod formation;
pub mod kinematics;
pub mod safety;
pub mod shape;
pub mod strict;
pub mod trajectory;

pub use cascade::{
    simulate, CascadeConfig, InnerLoop, RobotSetup, SampleSink, Summary, ValidCascade, WheelSetup,
};
pub use error::{RobotError, MAX_COORDINATE};
pub use formation::{FormationGains, FormationState};
pub use kinematics::DiffDrive;
pub use trajectory::{PlanarPath, PlanarSpline, Scalar, Spline};
