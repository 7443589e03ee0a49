//! Robots and formations for tandem (paper sections 2 and 4), and the one formation engine
//! that every front end drives:
//!
//! * [`kinematics`] — differential drive controlled at an off-axle point, eq. (1), its
//!   inverse and the wheel-speed map;
//! * [`formation`] — the two-robot geometry `p = (x_C, y_C, D, Φ_C)`, eq. (6), its Jacobian
//!   and the tracking law `q̇_ref = J⁺ (ṗ_d + K e)`, eq. (7);
//! * [`shape`] and [`law`] — the N-robot laws: eq. (7) on coordinates, and each point to its
//!   own slot;
//! * [`trajectory`] — desired paths and time functions with analytic derivatives;
//! * [`kinds`] — the robot kinds (differential, Ackermann, tricycle) and what the controller
//!   knows of each;
//! * [`controller`] — the [`FormationController`]: measured poses and time in, each robot's
//!   command out, with the law and the optional [`safety`] filter;
//! * [`actuator`] — the actuator models ([`actuator::DiffDrive`], [`actuator::Ackermann`],
//!   [`actuator::Tricycle`]): digital PIs on FOPDT plants, exact in the delay;
//! * [`engine`] — the simulation of a whole formation down to every actuator, and its
//!   [`Summary`] and verdict.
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

pub mod actuator;
pub mod controller;
pub mod engine;
mod error;
pub mod formation;
pub mod kinds;
pub mod kinematics;
pub mod law;
pub mod neighbours;
pub mod safety;
pub mod shape;
pub mod strict;
pub mod trajectory;

pub use controller::{Command, FormationController};
pub use engine::{
    simulate, simulate_until, FormationConfig, InnerLoop, SampleSink, Summary, Thresholds,
    ValidFormation,
};
pub use error::{RobotError, MAX_COORDINATE};
pub use formation::{FormationGains, FormationState};
pub use kinds::{DifferentialSetup, RobotSetup, SteeredSetup, WheelSetup};
pub use kinematics::DiffDrive;
pub use law::{FormationKind, Law, LawName};
pub use trajectory::{PlanarPath, PlanarSpline, Scalar, Spline};
