//! tandem on ROS 2 over Zenoh, wire-compatible with `rmw_zenoh_cpp` (ROS 2 **Jazzy** and
//! later; see [`wire::rmw::Distro`]):
//!
//! * [`wire`] — CDR encoding of the messages (commands, odometry, poses, tf, joint states), RIHS01
//!   type hashes computed from the type descriptions, data key expressions, the attachment
//!   and the liveliness tokens of rmw_zenoh;
//! * [`session`] — the zenoh session (a client of the local router by default, or a peer;
//!   multicast scouting off unless asked) and a ROS 2 node on it;
//! * [`joint_states`] — a robot's joint states: chosen wheels' speeds and their freshness;
//! * [`interface`] — each robot's ROS 2 interface: topics, command type, pose source;
//! * [`sim`] — a simulated robot of any kind: the library's actuator models, named;
//! * [`recording`] — rosbag2 recordings of what a node sent and received;
//! * [`robot_node`] — that robot as the `sim-robot` node, in real time;
//! * [`ros2_control`] — its wheels as ros2_control exposes them (voltage commands on a
//!   forward command controller, joint states), the `sim-robot --ros2-control` mode;
//! * [`autotune`] — experiment, identification, design, export and a verification step on
//!   the robot in one run;
//! * [`experiment`] — an identification experiment: an excitation played on a robot's
//!   wheel motors, commands and joint states recorded;
//! * [`formation_node`] — the library's formation controller as a node on measured
//!   odometry, for any scenario, writing the same outputs as `tandem simulate`.
//!
//! Units: SI and radians.
#![warn(missing_docs)]

pub mod autotune;
pub mod experiment;
pub mod formation_node;
pub mod interface;
pub mod joint_states;
pub mod recording;
pub mod robot_node;
pub mod ros2_control;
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
    /// The run's rosbag2 recording failed.
    #[error("recording the rosbag: {0}")]
    Record(String),
    /// Zenoh failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// No joint state came from a robot in time (an experiment's start).
    #[error("no joint states on {topic} (sensor_msgs/msg/JointState) within {waited:.1} s: is the robot's joint_state_broadcaster running, in this namespace and domain?")]
    NoJointStates {
        /// The topic listened on.
        topic: String,
        /// How long it waited \[s\].
        waited: f64,
    },
    /// An experiment stopped early (its bag and `experiment.json` are written).
    #[error("experiment aborted: {0}")]
    Aborted(String),
    /// No odometry came from a robot in time.
    #[error("{0}")]
    NoOdometry(Box<MissingOdometry>),
}

/// A robot whose measurements did not come within the start timeout, and what the ROS graph
/// showed instead ([`RosError::NoOdometry`]).
#[derive(Debug, Clone, PartialEq, Error)]
#[error("no odometry from {robot} on {topic} ({type_name}) within {waited:.1} s; commands go to {cmd}; the ROS graph shows: {seen}")]
pub struct MissingOdometry {
    /// The robot.
    pub robot: String,
    /// The topic expected.
    pub topic: String,
    /// The type expected.
    pub type_name: String,
    /// How long the node waited \[s\].
    pub waited: f64,
    /// The command topic and type.
    pub cmd: String,
    /// What the liveliness graph shows with similar names.
    pub seen: String,
}

impl RosError {
    /// Exit status for a command-line front end: 2 for every error (bad input, no robot,
    /// a session that cannot open), so a script tells them from a run (0).
    #[must_use]
    pub fn exit_code(&self) -> i32 {
        2
    }
}

/// A message on one clean line: whitespace runs joined, and the source locations some
/// dependencies append (`at /…/src/x.rs:12.`) removed.
#[must_use]
pub fn clean_line(s: &str) -> String {
    let words: Vec<&str> = s.split_whitespace().collect();
    let mut out: Vec<&str> = Vec::with_capacity(words.len());
    let mut i = 0;
    while i < words.len() {
        let w = words[i];
        let is_loc = |w: &str| {
            let w = w.trim_end_matches(['.', ',', ')', ';']);
            w.contains(".rs:") || w.contains("/.cargo/") || w.contains("/rustc/")
        };
        if w == "at" && words.get(i + 1).is_some_and(|n| is_loc(n)) {
            i += 2;
            continue;
        }
        if is_loc(w) {
            i += 1;
            continue;
        }
        out.push(w);
        i += 1;
    }
    let s = out.join(" ");
    if s.chars().count() > 2000 {
        format!("{}...", s.chars().take(2000).collect::<String>())
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clean_line_drops_source_locations_and_newlines() {
        let s = "cannot open the session: Unable to connect to any of [tcp/127.0.0.1:9]!\n at /root/.cargo/registry/src/index.crates.io-1949cf8c6b5b557f/zenoh-1.10.2/src/net/runtime/orchestrator.rs:412.";
        assert_eq!(
            clean_line(s),
            "cannot open the session: Unable to connect to any of [tcp/127.0.0.1:9]!"
        );
        assert_eq!(clean_line("a\n  b"), "a b");
    }
}
