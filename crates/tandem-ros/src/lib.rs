//! tandem on ROS 2 over Zenoh, wire-compatible with `rmw_zenoh_cpp` (ROS 2 **Jazzy** and
//! later; see [`wire::rmw::Distro`]):
//!
//! * [`wire`] — CDR encoding of `geometry_msgs/msg/Twist` and `nav_msgs/msg/Odometry`, RIHS01
//!   type hashes computed from the type descriptions, data key expressions, the attachment
//!   and the liveliness tokens of rmw_zenoh;
//! * [`session`] — the zenoh session (peer mode, multicast scouting off unless asked) and a
//!   ROS 2 node on it;
//! * [`sim`] — a simulated robot of any kind: the library's actuator models, named;
//! * [`robot_node`] — that robot as the `sim-robot` node, in real time;
//! * [`formation_node`] — the library's formation controller as a node on measured
//!   odometry, for any scenario, writing the same outputs as `tandem simulate`.
//!
//! Units: SI and radians.
#![warn(missing_docs)]

pub mod formation_node;
pub mod robot_node;
pub mod session;
pub mod sim;
pub mod wire;

use thiserror::Error;

/// Why a `tandem-ros` operation failed.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RosError {
    /// A robot name that the scenario does not have.
    #[error("unknown robot '{name}' (the scenario has {})", known.join(", "))]
    UnknownRobot {
        /// The name asked for.
        name: String,
        /// The names the scenario has.
        known: Vec<String>,
    },
    /// A bad argument: the flag and the accepted range.
    #[error("{flag}: {why}")]
    Arg {
        /// The flag.
        flag: &'static str,
        /// What is wrong and what is accepted.
        why: String,
    },
    /// A name, token or attachment rule.
    #[error(transparent)]
    Rmw(#[from] wire::rmw::RmwError),
    /// The scenario is not valid.
    #[error(transparent)]
    Scenario(#[from] tandem_scenario::ScenarioError),
    /// Writing the run's outputs failed.
    #[error(transparent)]
    Run(#[from] tandem_run::RunError),
    /// A message received that does not decode.
    #[error("a message on {topic} does not decode: {source}")]
    Decode {
        /// The topic.
        topic: String,
        /// The CDR error.
        source: wire::cdr::CdrError,
    },
    /// The robot model could not be built.
    #[error("robot model: {0}")]
    Model(String),
    /// Zenoh failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// No odometry came from a robot in time.
    #[error("no odometry from {robot} on {topic} within {waited:.1} s (is its sim-robot running and connected?)")]
    NoOdometry {
        /// The robot.
        robot: String,
        /// The topic.
        topic: String,
        /// How long the node waited \[s\].
        waited: f64,
    },
}

impl RosError {
    /// Exit status for a command-line front end: 2 for bad input (arguments, names,
    /// scenarios, messages that do not decode), 1 for the rest.
    #[must_use]
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::UnknownRobot { .. }
            | Self::Arg { .. }
            | Self::Rmw(_)
            | Self::Scenario(_)
            | Self::Decode { .. } => 2,
            Self::Run(tandem_run::RunError::Scenario(_))
            | Self::Run(tandem_run::RunError::Io {
                what: "cannot read",
                ..
            }) => 2,
            _ => 1,
        }
    }
}
