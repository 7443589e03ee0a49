//! Scenario files for the formation simulation (TOML, every table `deny_unknown_fields`).
//!
//! The schema is made of the domain types themselves: the trajectory is a
//! [`tandem_robot::PlanarPath`], the desired distance and bearing are
//! [`tandem_robot::Scalar`]s, the formation gains a [`tandem_robot::FormationGains`] and
//! each wheel plant a [`tandem_plant::Fopdt`], so serde checks kinds, fields and ranges and
//! names what it refuses.
//!
//! [`Scenario::parse`] reads a file's text, [`Scenario::parse_with_overrides`] applies
//! `--set KEY=VALUE` edits to the parsed document, [`Scenario::builtin`] is the paper's system
//! ([`DEFAULT_TOML`]), and [`Scenario::validate`] checks every value, designs each wheel's PI
//! and returns a [`ValidScenario`] ready to simulate. Units: SI and radians.
//!
//! ```
//! use tandem_scenario::Scenario;
//!
//! let scn = Scenario::parse_with_overrides(
//!     tandem_scenario::DEFAULT_TOML,
//!     &["simulation.duration=5".into(), "evaluation.settling_time=1".into()],
//! )?;
//! let valid = scn.validate()?;
//! assert_eq!(valid.steps(), 5000);
//! // PI-sigma on the paper's right wheel (eq. (3)): Kp = 0.2384 V/(rad/s).
//! assert!((valid.designs()[0].kp - 0.2384).abs() < 1e-4);
//! # Ok::<(), tandem_scenario::ScenarioError>(())
//! ```
#![warn(missing_docs)]

mod build;
mod overrides;

use serde::{Deserialize, Serialize};
use tandem_plant::Fopdt;
use tandem_robot::law::LawName;
use tandem_robot::shape::Orientation;
use tandem_robot::strict;
use tandem_robot::{InnerLoop, PlanarPath, Scalar};
use tandem_tuning::rules::MethodName;
use thiserror::Error;

pub use build::{Actuator, ValidScenario, WheelDesign};

/// The built-in default scenario (the paper's two-robot formation).
pub const DEFAULT_TOML: &str = include_str!("default.toml");

/// Largest scenario text accepted \[bytes\]: a scenario is a few kilobytes, waypoint tables
/// included; the bound keeps a device or FIFO from exhausting memory.
pub const MAX_SCENARIO_BYTES: u64 = 4 * 1024 * 1024;

/// Why a scenario cannot be used.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// Invalid TOML, a value of the wrong type or range, or an unknown key, at a place in
    /// the text.
    #[error("line {line}, column {column} (`{snippet}`): {message}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// 1-based column (in characters).
        column: usize,
        /// The line's text, trimmed and shortened.
        snippet: String,
        /// What is wrong (one line).
        message: String,
    },
    /// The document is valid TOML but not a scenario, with no position (after overrides).
    #[error("{0}")]
    Schema(String),
    /// An override `KEY=VALUE` that cannot be applied.
    #[error("--set {spec}: {reason}")]
    Override {
        /// The override as given.
        spec: String,
        /// Why.
        reason: String,
    },
    /// A value outside its physical range; its name is the scenario key.
    #[error(transparent)]
    Robot(#[from] tandem_robot::RobotError),
    /// A wheel's PI could not be designed.
    #[error("{key}: {source}")]
    Tuning {
        /// The robot's wheel key (`robots[0] (r1).right_wheel`).
        key: String,
        /// The tuning error.
        source: tandem_tuning::TuningError,
    },
    /// Anything else, with the key it concerns.
    #[error("{key}: {reason}")]
    Invalid {
        /// The key.
        key: String,
        /// Why.
        reason: String,
    },
    /// The scenario text is larger than [`MAX_SCENARIO_BYTES`].
    #[error("the scenario is larger than the bound of {max} bytes")]
    TooLarge {
        /// The bound \[bytes\].
        max: u64,
    },
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// `[simulation]`.
    pub simulation: Simulation,
    /// `[output]`.
    #[serde(default)]
    pub output: Output,
    /// `[trajectory]`: the desired path of the formation centre.
    pub trajectory: PlanarPath,
    /// `[formation]`.
    pub formation: Formation,
    /// `[evaluation]`.
    #[serde(default)]
    pub evaluation: Evaluation,
    /// `[safety]`: the collision-avoidance filter (off by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<Safety>,
    /// `[[robots]]`: two for a pair, two or more for a shape.
    pub robots: Vec<Robot>,
}

/// `[safety]`: control barrier functions on the robots' points ([`tandem_robot::safety`]).
/// Its values are checked whether or not the filter is enabled.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Safety {
    /// Turn the filter on.
    #[serde(default)]
    pub enabled: bool,
    /// Clearance kept beyond the sum of the radii \[m\] (default 0.05).
    #[serde(default = "default_margin")]
    pub margin: f64,
    /// Barrier decay rate γ \[1/s\] (default 2.0: well below 1/(h + T) of the paper's
    /// wheels, so the margin absorbs the wheel loops' lag).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// The deadlock rule: `"right_hand"` (default) or `"none"`.
    #[serde(default)]
    pub deadlock: DeadlockRule,
    /// The right-hand rule's push per unit of approach speed, in \[0, 1\] (default 0.5).
    #[serde(default = "default_deadlock_gain")]
    pub deadlock_gain: f64,
    /// How far ahead the barrier looks \[s\]: `"auto"` (default: each robot's largest
    /// `h + T` of its actuator plants) or a number of seconds in \[0, 10\].
    #[serde(default)]
    pub horizon: HorizonSetting,
}

/// `[safety] horizon`: `"auto"` or seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub enum HorizonSetting {
    /// Each robot's largest `h + T`.
    #[default]
    Auto,
    /// Seconds.
    Seconds(f64),
}

impl<'de> Deserialize<'de> for HorizonSetting {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Seconds(f64),
            Word(String),
        }
        match Raw::deserialize(d)? {
            Raw::Seconds(t) => Ok(Self::Seconds(t)),
            Raw::Word(w) if w == "auto" => Ok(Self::Auto),
            Raw::Word(w) => Err(serde::de::Error::custom(format!(
                "horizon must be \"auto\" or a number of seconds, got \"{w}\""
            ))),
        }
    }
}

fn default_margin() -> f64 {
    0.05
}
fn default_gamma() -> f64 {
    2.0
}
fn default_deadlock_gain() -> f64 {
    0.5
}

/// `[safety] deadlock`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DeadlockRule {
    /// [`tandem_robot::safety::Deadlock::RightHand`] (the default).
    #[default]
    RightHand,
    /// The plain QP.
    None,
}

/// `[formation] kind`: the formation family, [`tandem_robot::FormationKind`].
pub use tandem_robot::FormationKind;

/// Formation gains: one number for every coordinate, or a list.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum Gains {
    /// The same gain for every coordinate \[1/s\].
    All(f64),
    /// One per coordinate \[1/s\].
    Each(Vec<f64>),
}

impl Gains {
    /// The numbers given.
    pub(crate) fn numbers(&self) -> Vec<f64> {
        match self {
            Self::All(k) => vec![*k],
            Self::Each(v) => v.clone(),
        }
    }
}

/// Anti-windup of every wheel PI.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AntiWindupRule {
    /// Conditional integration (clamping), the default.
    #[default]
    Conditional,
    /// Back-calculation with tracking time `Tt = Ti` (Åström & Hägglund 2006, §3.5).
    BackCalculation,
    /// None: the textbook linear PI, which winds up.
    None,
}

/// `[simulation]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    /// Simulated time \[s\].
    pub duration: f64,
    /// Integration step \[s\].
    pub step: f64,
    /// Control period \[s\] (default: `step`), a whole multiple of `step`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_period: Option<f64>,
    /// `"pi"` (default) or `"ideal"`.
    #[serde(default = "default_inner")]
    pub inner_loop: InnerLoop,
    /// Seed of the measurement noise (default 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Wheel PI anti-windup (default conditional integration).
    #[serde(default)]
    pub anti_windup: AntiWindupRule,
}

fn default_inner() -> InnerLoop {
    InnerLoop::Pi
}
fn default_seed() -> u64 {
    1
}
fn default_sample() -> f64 {
    0.01
}
fn default_radius() -> f64 {
    0.13
}

/// `[output]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Period of the rows of `timeseries.csv` \[s\] (default 0.01), a multiple of the step.
    #[serde(default = "default_sample")]
    pub sample_period: f64,
}

impl Default for Output {
    fn default() -> Self {
        Self {
            sample_period: default_sample(),
        }
    }
}

/// `[formation]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Formation {
    /// `"pair"` (default) or `"shape"`.
    #[serde(default)]
    pub kind: FormationKind,
    /// The law: `"pair"` for a pair; `"slots"` (default) or `"coordinates"` for a shape.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub law: Option<LawName>,
    /// Pair: desired distance D \[m\], a number or a time function.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance: Option<Scalar>,
    /// Pair: desired bearing Φ_C \[rad\], a number or a time function.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bearing: Option<Scalar>,
    /// Diagonal of K \[1/s\], all > 0 (Theorem 1). Pair: exactly four, for
    /// `(x_C, y_C, D, Φ_C)`. Coordinates: one number, or one per coordinate (`2N`). Slots:
    /// one number, one per robot (`N`) or one per coordinate (`2N`). Default 1.0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gains: Option<Gains>,
    /// Shape: the formation heading, `"path"` (the trajectory's tangent, default) or an
    /// angle \[rad\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<Orientation>,
}

/// `[evaluation]`: the settling time and the verdict's limits.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Evaluation {
    /// Errors are also summarised from this time on \[s\] (default 10 % of the duration).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settling_time: Option<f64>,
    /// Pair: max |e_xc|, |e_yc| after settling \[m\]. Shape: max `|P_i − P_i,d|` of every
    /// robot after settling (the tracking check, default 0.05 m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_position_error: Option<f64>,
    /// Pair: max `|P_i − P_i,d|` of both robots after settling \[m\] (default 0.05).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_tracking_error: Option<f64>,
    /// Max |e_D| after settling \[m\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_distance_error: Option<f64>,
    /// Max |e_Φ| after settling \[rad\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_bearing_error: Option<f64>,
    /// Max fraction of control periods with a saturated actuator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_saturation_fraction: Option<f64>,
    /// Max fraction of control periods with one robot's limits active (default 0.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_limits_fraction: Option<f64>,
    /// A robot held by the filter without progress for this long has stalled \[s\]
    /// (default 5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stall_time: Option<f64>,
}

/// `[[robots]]`: the keys every kind has, and the kind with its own keys
/// ([`RobotKind`]). An unknown key is refused with the kind named.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Robot {
    /// Name: unique, 1 to 64 printable characters.
    pub name: String,
    /// `[x, y, heading]`: point P \[m\] and heading \[rad\], exactly three numbers.
    pub pose: [f64; 3],
    /// Shape formations: `[x, y]` in the formation frame (x forward, y left) \[m\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub offset: Option<[f64; 2]>,
    /// Voltage limit of every actuator \[V\].
    pub voltage_limit: f64,
    /// Body radius for the collision check \[m\] (default 0.13).
    pub radius: f64,
    /// PI tuning of every actuator (default sigma): the tuning crate's own method names.
    pub tuning: MethodName,
    /// λ \[s\] for `tuning = "lambda"` (default 3T of each plant).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// τc \[s\] for `tuning = "simc"` (default h of each plant).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_c: Option<f64>,
    /// White noise on each measured actuator speed \[rad/s\] (default 0).
    pub speed_noise: f64,
    /// `[robots.ros]`: how `tandem-ros` reaches this robot on ROS 2 (every key optional).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ros: Option<RobotRos>,
    /// The kind and its keys.
    #[serde(flatten)]
    pub kind: RobotKind,
}

/// `[robots.ros]`: a robot's ROS 2 interface for `tandem-ros`. Every key is optional: the
/// defaults (`/<name>/cmd_vel`, `/<name>/odom`, the distribution's command type, `odom`)
/// are `tandem-ros`'s, which also checks the names against ROS 2's rules.
#[derive(Debug, Clone, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RobotRos {
    /// Namespace of the robot's topics (`/robot1`); relative topic names resolve in it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub namespace: Option<String>,
    /// Topic of the velocity commands (`cmd_vel`, or `/diff_drive_controller/cmd_vel`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cmd_topic: Option<String>,
    /// Topic of the odometry (`odom`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub odom_topic: Option<String>,
    /// Topic of a world-frame `geometry_msgs/msg/PoseStamped` for `pose_source = "pose"`
    /// (`pose`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_topic: Option<String>,
    /// Message type of the commands.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cmd_type: Option<CmdType>,
    /// Where the robot's world pose comes from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_source: Option<PoseSource>,
    /// Frame the world poses are in (`frame_id` checked for `odom_in_world` and `pose`;
    /// default `world`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_frame: Option<String>,
    /// The ros2_control forward command controller that takes the wheel voltages, for
    /// `tandem-ros experiment` and `autotune` (commands on `<namespace>/<controller>/commands`;
    /// default `forward_command_controller`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
    /// The wheel joints in the controller's command order (its `joints` parameter; default
    /// `<name>_left_wheel_joint`, `<name>_right_wheel_joint`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<Vec<String>>,
}

/// `[robots.ros] cmd_type`: the message a robot's base controller takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CmdType {
    /// `geometry_msgs/msg/TwistStamped` (Jazzy's `diff_drive_controller`, Nav2 Jazzy).
    TwistStamped,
    /// `geometry_msgs/msg/Twist` (Humble and older stacks).
    Twist,
    /// `ackermann_msgs/msg/AckermannDriveStamped` (car-like and tricycle robots only).
    AckermannDriveStamped,
}

/// `[robots.ros] pose_source`: how a robot's measured pose becomes a world pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// The odometry pose, composed with the robot's scenario start pose: odometry at
    /// (0, 0, 0) means "at my start pose" (a real robot's odometry starts there).
    #[default]
    Odom,
    /// A world-frame `geometry_msgs/msg/PoseStamped` (motion capture); the odometry still
    /// gives the twist.
    Pose,
    /// Odometry already in the shared world frame (localisation).
    OdomInWorld,
}

/// Longest name accepted in `[robots.ros]` (a topic, namespace or frame) \[bytes\].
pub const MAX_ROS_NAME: usize = 256;

/// `[[robots]] kind` and that kind's own keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RobotKind {
    /// Differential drive, controlled at an off-axle point (the default).
    Differential(DifferentialKeys),
    /// Car-like (bicycle model, rear drive), controlled at a point ahead of the rear axle.
    Ackermann(SteeredKeys),
    /// A steered, driven front wheel, controlled at a point ahead of the rear axle.
    Tricycle(SteeredKeys),
}

impl RobotKind {
    /// `"differential"`, `"ackermann"` or `"tricycle"`.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Self::Differential(_) => "differential",
            Self::Ackermann(_) => "ackermann",
            Self::Tricycle(_) => "tricycle",
        }
    }
}

/// A differential robot's own keys.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DifferentialKeys {
    /// r \[m\], the wheels' radius.
    pub wheel_radius: f64,
    /// l \[m\] (2l = wheel separation).
    pub half_track: f64,
    /// a \[m\], non-zero: P ahead of the wheel axle.
    pub point_offset: f64,
    /// Right wheel plant (design).
    pub right_wheel: Fopdt,
    /// Left wheel plant (design).
    pub left_wheel: Fopdt,
    /// Simulated right wheel, when it differs from the design plant (plant mismatch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_wheel_actual: Option<Fopdt>,
    /// Simulated left wheel, when it differs from the design plant.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_wheel_actual: Option<Fopdt>,
    /// `[Kp, Ki]` of the right wheel for `tuning = "manual"` \[V/(rad/s), V/rad\].
    #[serde(
        default,
        deserialize_with = "strict::option_array",
        skip_serializing_if = "Option::is_none"
    )]
    pub right_gains: Option<[f64; 2]>,
    /// `[Kp, Ki]` of the left wheel for `tuning = "manual"`.
    #[serde(
        default,
        deserialize_with = "strict::option_array",
        skip_serializing_if = "Option::is_none"
    )]
    pub left_gains: Option<[f64; 2]>,
}

/// A steered robot's own keys (Ackermann or tricycle).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SteeredKeys {
    /// Radius of the driven wheel \[m\]: the rear wheel (Ackermann) or the front wheel
    /// (tricycle).
    pub wheel_radius: f64,
    /// Wheelbase L \[m\] > 0: rear axle to the front axle or wheel.
    pub wheelbase: f64,
    /// a \[m\] > 0: P ahead of the rear axle.
    pub point_offset: f64,
    /// Steering angle limit \[rad\], in (0, π/2).
    pub max_steering_angle: f64,
    /// Steering rate limit \[rad/s\] > 0.
    pub max_steering_rate: f64,
    /// Traction plant, voltage → driven-wheel speed \[(rad/s)/V, s, s\].
    pub drive: Fopdt,
    /// Steering servo plant, voltage → steering angle \[rad/V, s, s\].
    pub steering: Fopdt,
    /// Simulated traction plant, when it differs from `drive`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive_actual: Option<Fopdt>,
    /// Simulated steering plant, when it differs from `steering`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steering_actual: Option<Fopdt>,
}

/// Exactly `N` numbers ([`strict::array`]).
struct Strict<const N: usize>([f64; N]);

impl<'de, const N: usize> Deserialize<'de> for Strict<N> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        strict::array(d).map(Self)
    }
}

const DIFFERENTIAL_KEYS: [&str; 9] = [
    "wheel_radius",
    "half_track",
    "point_offset",
    "right_wheel",
    "left_wheel",
    "right_wheel_actual",
    "left_wheel_actual",
    "right_gains",
    "left_gains",
];
const STEERED_KEYS: [&str; 9] = [
    "wheel_radius",
    "wheelbase",
    "point_offset",
    "max_steering_angle",
    "max_steering_rate",
    "drive",
    "steering",
    "drive_actual",
    "steering_actual",
];
const COMMON_KEYS: [&str; 11] = [
    "name",
    "ros",
    "kind",
    "pose",
    "offset",
    "voltage_limit",
    "radius",
    "tuning",
    "lambda",
    "tau_c",
    "speed_noise",
];

/// Every key any kind has, read one at a time (so an error in a value keeps its place).
#[derive(Default)]
struct RawRobot {
    name: Option<String>,
    kind: Option<String>,
    pose: Option<[f64; 3]>,
    offset: Option<[f64; 2]>,
    voltage_limit: Option<f64>,
    radius: Option<f64>,
    tuning: Option<MethodName>,
    lambda: Option<f64>,
    tau_c: Option<f64>,
    speed_noise: Option<f64>,
    ros: Option<RobotRos>,
    wheel_radius: Option<f64>,
    half_track: Option<f64>,
    point_offset: Option<f64>,
    right_wheel: Option<Fopdt>,
    left_wheel: Option<Fopdt>,
    right_wheel_actual: Option<Fopdt>,
    left_wheel_actual: Option<Fopdt>,
    right_gains: Option<[f64; 2]>,
    left_gains: Option<[f64; 2]>,
    wheelbase: Option<f64>,
    max_steering_angle: Option<f64>,
    max_steering_rate: Option<f64>,
    drive: Option<Fopdt>,
    steering: Option<Fopdt>,
    drive_actual: Option<Fopdt>,
    steering_actual: Option<Fopdt>,
    /// Keys given, in order.
    given: Vec<String>,
}

struct RobotVisitor;

impl<'de> serde::de::Visitor<'de> for RobotVisitor {
    type Value = Robot;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a robot table")
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Robot, A::Error> {
        use serde::de::Error;
        let mut r = RawRobot::default();
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "name" => r.name = Some(map.next_value()?),
                "kind" => r.kind = Some(map.next_value()?),
                "pose" => r.pose = Some(map.next_value::<Strict<3>>()?.0),
                "offset" => r.offset = Some(map.next_value::<Strict<2>>()?.0),
                "voltage_limit" => r.voltage_limit = Some(map.next_value()?),
                "radius" => r.radius = Some(map.next_value()?),
                "tuning" => r.tuning = Some(map.next_value()?),
                "lambda" => r.lambda = Some(map.next_value()?),
                "tau_c" => r.tau_c = Some(map.next_value()?),
                "speed_noise" => r.speed_noise = Some(map.next_value()?),
                "ros" => r.ros = Some(map.next_value()?),
                "wheel_radius" => r.wheel_radius = Some(map.next_value()?),
                "half_track" => r.half_track = Some(map.next_value()?),
                "point_offset" => r.point_offset = Some(map.next_value()?),
                "right_wheel" => r.right_wheel = Some(map.next_value()?),
                "left_wheel" => r.left_wheel = Some(map.next_value()?),
                "right_wheel_actual" => r.right_wheel_actual = Some(map.next_value()?),
                "left_wheel_actual" => r.left_wheel_actual = Some(map.next_value()?),
                "right_gains" => r.right_gains = Some(map.next_value::<Strict<2>>()?.0),
                "left_gains" => r.left_gains = Some(map.next_value::<Strict<2>>()?.0),
                "wheelbase" => r.wheelbase = Some(map.next_value()?),
                "max_steering_angle" => r.max_steering_angle = Some(map.next_value()?),
                "max_steering_rate" => r.max_steering_rate = Some(map.next_value()?),
                "drive" => r.drive = Some(map.next_value()?),
                "steering" => r.steering = Some(map.next_value()?),
                "drive_actual" => r.drive_actual = Some(map.next_value()?),
                "steering_actual" => r.steering_actual = Some(map.next_value()?),
                _ => {
                    map.next_value::<serde::de::IgnoredAny>()?;
                }
            }
            r.given.push(key);
        }
        let label = r
            .name
            .as_deref()
            .map(|n| format!("robot {:?}: ", one_line(n)))
            .unwrap_or_default();
        let kind = r.kind.clone().unwrap_or_else(|| "differential".into());
        let own: &[&str] = match kind.as_str() {
            "differential" => &DIFFERENTIAL_KEYS,
            "ackermann" | "tricycle" => &STEERED_KEYS,
            other => {
                return Err(A::Error::custom(format!(
                    "{label}unknown kind {:?}: expected \"differential\", \"ackermann\" or \
                     \"tricycle\"",
                    one_line(other)
                )))
            }
        };
        if let Some(k) = r
            .given
            .iter()
            .find(|k| !COMMON_KEYS.contains(&k.as_str()) && !own.contains(&k.as_str()))
        {
            let mut keys: Vec<&str> = COMMON_KEYS.to_vec();
            keys.extend(own);
            return Err(A::Error::custom(format!(
                "{label}kind = \"{kind}\": unknown key `{}` (a {kind} robot takes: {})",
                one_line(k),
                keys.join(", ")
            )));
        }
        let need = |v: Option<f64>, k: &str| {
            v.ok_or_else(|| {
                A::Error::custom(format!("{label}kind = \"{kind}\": missing key `{k}`"))
            })
        };
        let need_plant = |v: Option<Fopdt>, k: &str| {
            v.ok_or_else(|| {
                A::Error::custom(format!("{label}kind = \"{kind}\": missing key `{k}`"))
            })
        };
        let name = r
            .name
            .clone()
            .ok_or_else(|| A::Error::custom(format!("kind = \"{kind}\": missing key `name`")))?;
        let pose = r
            .pose
            .ok_or_else(|| A::Error::custom(format!("{label}missing key `pose`")))?;
        let voltage_limit = need(r.voltage_limit, "voltage_limit")?;
        if let Some(ros) = &r.ros {
            check_ros(ros, &kind).map_err(|e| A::Error::custom(format!("{label}{e}")))?;
        }
        let kind = match kind.as_str() {
            "differential" => RobotKind::Differential(DifferentialKeys {
                wheel_radius: need(r.wheel_radius, "wheel_radius")?,
                half_track: need(r.half_track, "half_track")?,
                point_offset: need(r.point_offset, "point_offset")?,
                right_wheel: need_plant(r.right_wheel, "right_wheel")?,
                left_wheel: need_plant(r.left_wheel, "left_wheel")?,
                right_wheel_actual: r.right_wheel_actual,
                left_wheel_actual: r.left_wheel_actual,
                right_gains: r.right_gains,
                left_gains: r.left_gains,
            }),
            steered => {
                let keys = SteeredKeys {
                    wheel_radius: need(r.wheel_radius, "wheel_radius")?,
                    wheelbase: need(r.wheelbase, "wheelbase")?,
                    point_offset: need(r.point_offset, "point_offset")?,
                    max_steering_angle: need(r.max_steering_angle, "max_steering_angle")?,
                    max_steering_rate: need(r.max_steering_rate, "max_steering_rate")?,
                    drive: need_plant(r.drive, "drive")?,
                    steering: need_plant(r.steering, "steering")?,
                    drive_actual: r.drive_actual,
                    steering_actual: r.steering_actual,
                };
                if steered == "tricycle" {
                    RobotKind::Tricycle(keys)
                } else {
                    RobotKind::Ackermann(keys)
                }
            }
        };
        Ok(Robot {
            name,
            pose,
            offset: r.offset,
            voltage_limit,
            radius: r.radius.unwrap_or_else(default_radius),
            tuning: r.tuning.unwrap_or_default(),
            lambda: r.lambda,
            tau_c: r.tau_c,
            speed_noise: r.speed_noise.unwrap_or(0.0),
            ros: r.ros,
            kind,
        })
    }
}

/// The checks of `[robots.ros]` that need no ROS rules: name lengths and characters, and
/// `ackermann_drive_stamped` only for a steered kind.
fn check_ros(ros: &RobotRos, kind: &str) -> Result<(), String> {
    for (key, v) in [
        ("namespace", &ros.namespace),
        ("cmd_topic", &ros.cmd_topic),
        ("odom_topic", &ros.odom_topic),
        ("pose_topic", &ros.pose_topic),
        ("world_frame", &ros.world_frame),
    ] {
        if let Some(v) = v {
            if v.is_empty() || v.len() > MAX_ROS_NAME || !v.chars().all(|c| c.is_ascii_graphic()) {
                return Err(format!(
                    "ros.{key} = {:?}: accepted 1 to {MAX_ROS_NAME} printable ASCII characters \
                     without spaces",
                    one_line(v)
                ));
            }
        }
    }
    if ros.cmd_type == Some(CmdType::AckermannDriveStamped) && kind == "differential" {
        return Err(
            "ros.cmd_type = \"ackermann_drive_stamped\" needs kind = \"ackermann\" or \
             \"tricycle\" (a differential robot takes \"twist_stamped\" or \"twist\")"
                .into(),
        );
    }
    Ok(())
}

impl<'de> Deserialize<'de> for Robot {
    /// A table: the common keys, `kind` (default `"differential"`) and that kind's keys;
    /// any other key is refused with the kind named.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(RobotVisitor)
    }
}

impl Scenario {
    /// Parse a scenario's TOML text. Errors give the line and column, on one line.
    pub fn parse(text: &str) -> Result<Self, ScenarioError> {
        if text.len() as u64 > MAX_SCENARIO_BYTES {
            return Err(ScenarioError::TooLarge {
                max: MAX_SCENARIO_BYTES,
            });
        }
        toml::from_str(text).map_err(|e| syntax_error(text, &e))
    }

    /// Parse a scenario's TOML text, then apply overrides `key=value` to the parsed
    /// document in place (see [`overrides`](Scenario::parse_with_overrides)); `key` is a dotted
    /// path (`simulation.duration`, `robots.1.tuning`, `formation.gains`), `value` one TOML
    /// value (`20.0`, `[2.0, 2.0, 1.0, 1.0]`, `"ideal"`), or a bare word taken as a string.
    /// Every override must name an existing key, so a typo is an error. The file must be a
    /// valid scenario on its own, so errors in it keep their line and column.
    pub fn parse_with_overrides(text: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        let scenario = Self::parse(text)?;
        if overrides.is_empty() {
            return Ok(scenario);
        }
        let mut doc: toml::Table = toml::from_str(text).map_err(|e| syntax_error(text, &e))?;
        for o in overrides {
            overrides::apply(&mut doc, o)?;
        }
        toml::Value::Table(doc)
            .try_into()
            .map_err(|e: toml::de::Error| {
                ScenarioError::Schema(format!(
                    "after --set {}: {}",
                    overrides.join(" --set "),
                    one_line(e.message())
                ))
            })
    }

    /// The built-in default scenario.
    pub fn builtin() -> Result<Self, ScenarioError> {
        Self::parse(DEFAULT_TOML)
    }
}

/// A TOML error as one line with its position.
fn syntax_error(text: &str, e: &toml::de::Error) -> ScenarioError {
    let message = one_line(e.message());
    match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            let text_line = text.lines().nth(line - 1).unwrap_or("");
            let text_line = text_line.split('#').next().unwrap_or("").trim();
            let snippet = if text_line.chars().count() > 60 {
                format!("{}...", text_line.chars().take(60).collect::<String>())
            } else {
                text_line.to_string()
            };
            ScenarioError::Syntax {
                line,
                column,
                snippet,
                message,
            }
        }
        None => ScenarioError::Schema(message),
    }
}

/// Newlines folded, and at most 300 characters.
fn one_line(s: &str) -> String {
    let s = s.split_whitespace().collect::<Vec<_>>().join(" ");
    if s.chars().count() > 300 {
        format!("{}...", s.chars().take(300).collect::<String>())
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use tandem_robot::law::LawName;

    #[test]
    fn default_parses_and_builds() {
        let s = Scenario::builtin().unwrap();
        let valid = s.validate().unwrap();
        let designs = valid.designs();
        assert_eq!(designs.len(), 4);
        assert_eq!(valid.steps(), 200_000);
        // PI-sigma of seed-right, as in `tandem tune`.
        assert_abs_diff_eq!(designs[0].kp, 0.2384, epsilon = 1e-4);
    }

    fn err(text: &str) -> String {
        match Scenario::parse(text).and_then(|s| s.validate().map(|_| ())) {
            Ok(()) => panic!("accepted:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    /// A shape of `n` differential robots on a 1 m lattice.
    fn fleet(n: usize, duration: f64) -> String {
        let sp = duration / 10.0;
        let mut t = format!(
            "[simulation]\nduration = {duration}\nstep = 0.001\ncontrol_period = 0.001\n\
             [output]\nsample_period = {sp}\n[evaluation]\nsettling_time = 1.0\n\
             [trajectory]\nkind = \"line\"\nstart = [0.0, 0.0]\nvelocity = [0.1, 0.0]\n\
             [formation]\nkind = \"shape\"\ngains = 0.5\n"
        );
        for i in 0..n {
            let (x, y) = ((i % 20) as f64, (i / 20) as f64);
            t += &format!(
                "[[robots]]\nname = \"r{i}\"\npose = [{x}, {y}, 0.0]\noffset = [{x}, {y}]\n\
                 wheel_radius = 0.035\nhalf_track = 0.1\npoint_offset = 0.1\nvoltage_limit = 12.0\nradius = 0.13\n\
                 right_wheel = {{ k = 1.0646, h = 0.084, T = 0.056 }}\n\
                 left_wheel = {{ k = 1.0646, h = 0.084, T = 0.056 }}\n"
            );
        }
        t
    }

    #[test]
    fn regression_fleet_size_and_work_are_capped_naming_the_cap() {
        // 1000 robots took 22.5 s before the cap; now refused before any design is made.
        let e = err(&fleet(1000, 1.0));
        assert!(e.contains("robots: 1000 robots; at most 256"), "{e}");
        // 10 robots for 3e5 s at 1 ms: 3e8 steps (under the step cap) but 3e9 robot-steps.
        let e = err(&fleet(10, 3e5));
        assert!(
            e.contains("simulation.step") && e.contains("at most 2e9 are supported"),
            "{e}"
        );
        // The cap itself is accepted.
        Scenario::parse(&fleet(256, 1.0))
            .unwrap()
            .validate()
            .unwrap();
    }

    #[test]
    fn regression_sigma_ms_is_refused_in_scenarios_with_the_way_out() {
        let e = err(&DEFAULT_TOML.replacen("tuning = \"sigma\"", "tuning = \"sigma_ms\"", 1));
        assert!(
            e.contains("needs an Ms limit") && e.contains("--max-ms"),
            "{e}"
        );
    }

    #[test]
    fn robots_ros_table_is_typed_and_checked() {
        let text = format!(
            "{DEFAULT_TOML}\n[robots.ros]\nnamespace = \"/bot2\"\ncmd_topic = \"/diff_drive_controller/cmd_vel\"\n\
             cmd_type = \"twist\"\npose_source = \"odom_in_world\"\nworld_frame = \"map\"\n"
        );
        let s = Scenario::parse(&text).unwrap();
        assert_eq!(s.robots[0].ros, None);
        let ros = s.robots[1].ros.as_ref().unwrap();
        assert_eq!(ros.namespace.as_deref(), Some("/bot2"));
        assert_eq!(
            ros.cmd_topic.as_deref(),
            Some("/diff_drive_controller/cmd_vel")
        );
        assert_eq!(ros.cmd_type, Some(CmdType::Twist));
        assert_eq!(ros.pose_source, Some(PoseSource::OdomInWorld));
        assert_eq!(ros.world_frame.as_deref(), Some("map"));
        assert_eq!(ros.odom_topic, None);
        s.validate().unwrap();
        // Overrides reach the table's keys.
        let o =
            Scenario::parse_with_overrides(&text, &["robots.1.ros.cmd_topic=\"wheel_cmd\"".into()])
                .unwrap();
        assert_eq!(
            o.robots[1].ros.as_ref().unwrap().cmd_topic.as_deref(),
            Some("wheel_cmd")
        );
        // Unknown keys, bad values, a differential robot on Ackermann messages.
        let e = err(&format!("{DEFAULT_TOML}\n[robots.ros]\ncmd_topc = \"x\"\n"));
        assert!(e.contains("unknown field `cmd_topc`"), "{e}");
        let e = err(&format!(
            "{DEFAULT_TOML}\n[robots.ros]\ncmd_type = \"twisty\"\n"
        ));
        assert!(e.contains("twist_stamped"), "{e}");
        let e = err(&format!(
            "{DEFAULT_TOML}\n[robots.ros]\npose_source = \"gps\"\n"
        ));
        assert!(e.contains("odom_in_world"), "{e}");
        let e = err(&format!(
            "{DEFAULT_TOML}\n[robots.ros]\ncmd_topic = \"a b\"\n"
        ));
        assert!(e.contains("ros.cmd_topic") && e.contains("r2"), "{e}");
        let e = err(&format!(
            "{DEFAULT_TOML}\n[robots.ros]\ncmd_type = \"ackermann_drive_stamped\"\n"
        ));
        assert!(e.contains("needs kind = \"ackermann\""), "{e}");
        let car = include_str!("../../../scenarios/mixed3.toml");
        let text = format!("{car}\n[robots.ros]\ncmd_type = \"ackermann_drive_stamped\"\n");
        let s = Scenario::parse(&text);
        // The last robot of mixed3 is differential: refused; the car (first) takes it.
        assert!(s.is_err());
        let text = car.replacen(
            "[[robots]]",
            "[[robots]]\nros = { cmd_type = \"ackermann_drive_stamped\" }",
            1,
        );
        let s = Scenario::parse(&text).unwrap();
        assert_eq!(
            s.robots[0].ros.as_ref().unwrap().cmd_type,
            Some(CmdType::AckermannDriveStamped)
        );
    }

    #[test]
    fn bad_scenarios_name_the_problem() {
        let e = err("[simulation\nduration = 1");
        assert!(e.contains("line 1"), "{e}");
        let e = err(&DEFAULT_TOML.replace("seed = 1 ", "seed = 1\nfoo = 2 "));
        assert!(e.contains("unknown field `foo`"), "{e}");
        let e = err(&DEFAULT_TOML.replacen("point_offset = 0.1", "point_offset = 0.0", 1));
        assert!(e.contains("point_offset"), "{e}");
        let e = err(&DEFAULT_TOML.replace(
            "gains = [1.0, 1.0, 1.0, 1.0]",
            "gains = [1.0, -1.0, 1.0, 1.0]",
        ));
        assert!(e.contains("gains[1]") && e.contains("Theorem 1"), "{e}");
        let e = err(&DEFAULT_TOML.replace("pose = [0.05, 0.3, 0.0]", "pose = [-0.1, -0.35, 0.0]"));
        assert!(e.contains("same point"), "{e}");
        let e = err(&DEFAULT_TOML.replace("step = 0.001 ", "step = -0.001 "));
        assert!(e.contains("simulation.step"), "{e}");
        let e = err(&DEFAULT_TOML.replace("duration = 200.0", "duration = nan"));
        assert!(e.contains("simulation.duration"), "{e}");
        let e = err(&DEFAULT_TOML.replacen("wheel_radius = 0.035", "wheel_radius = 0.0", 1));
        assert!(e.contains("wheel_radius"), "{e}");
        // Finite but beyond a vehicle: named with the bound.
        let e = err(&DEFAULT_TOML.replacen("wheel_radius = 0.035", "wheel_radius = 1e300", 1));
        assert!(
            e.contains("wheel_radius") && e.contains("at most 10 m"),
            "{e}"
        );
        let e = err(&DEFAULT_TOML.replacen("half_track = 0.1", "half_track = 1e9", 1));
        assert!(
            e.contains("half_track") && e.contains("at most 100 m"),
            "{e}"
        );
        let e = err(&DEFAULT_TOML.replacen("radius = 0.13", "radius = -1", 1));
        assert!(e.contains("radius"), "{e}");
        let e = err(&DEFAULT_TOML.replace("control_period = 0.001", "control_period = 0.0015"));
        assert!(
            e.contains("control_period") && e.contains("multiple"),
            "{e}"
        );
        let e = err(&DEFAULT_TOML.replacen("tuning = \"sigma\"", "tuning = \"pid\"", 1));
        assert!(
            e.contains("unknown variant `pid`") && e.contains("`manual`"),
            "{e}"
        );
        let three = format!(
            "{DEFAULT_TOML}\n{}",
            &DEFAULT_TOML[DEFAULT_TOML.rfind("[[robots]]").unwrap()..]
        )
        .replace(
            "name = \"r2\"\npose = [0.05, 0.3, 0.0]",
            "name = \"r3\"\npose = [1.0, 1.0, 0.0]",
        );
        let e = err(&three);
        assert!(
            e.contains("exactly two robots") && e.contains("got 3"),
            "{e}"
        );
        let e = err(&DEFAULT_TOML.replace("duration = 200.0", "duration = 1e5"));
        assert!(
            e.contains("sample_period") && e.contains("exceed the bound"),
            "{e}"
        );
        let e = err(&DEFAULT_TOML.replacen("h = 0.084", "h = -0.084", 1));
        assert!(e.contains("right_wheel"), "{e}");
    }

    /// A shape of three robots: a differential one, a tricycle and a car.
    fn kinds_toml() -> String {
        let d = DEFAULT_TOML;
        let base = &d[..d.find("[[robots]]").unwrap()];
        let base = base
            .replace(
                "distance = 0.5                # desired D, m\nbearing = 1.5707963267948966  # desired Phi_C, rad (robot 2 to the left of robot 1)\ngains = [1.0, 1.0, 1.0, 1.0]  # diagonal of K for (x_C, y_C, D, Phi_C), 1/s",
                "kind = \"shape\"\ngains = 0.5",
            )
            .replace("max_position_error = 0.01       # m, |e_xc|, |e_yc| after settling\n", "")
            .replace("max_distance_error = 0.01       # m\n", "")
            .replace("max_bearing_error = 0.02        # rad\n", "");
        let steered = |name: &str, kind: &str, x: f64, oy: f64| {
            format!(
                "[[robots]]\nname = \"{name}\"\nkind = \"{kind}\"\npose = [{x}, {oy}, 0.0]\noffset = [0.0, {oy}]\nwheelbase = 0.3\npoint_offset = 0.4\nmax_steering_angle = 0.6\nmax_steering_rate = 2.0\nwheel_radius = 0.05\nvoltage_limit = 12.0\nradius = 0.25\ndrive = {{ k = 2.0, h = 0.02, T = 0.1 }}\nsteering = {{ k = 0.5, h = 0.01, T = 0.05 }}\n"
            )
        };
        format!(
            "{base}[[robots]]\nname = \"d\"\npose = [0.0, 0.0, 0.0]\noffset = [0.0, 0.0]\nwheel_radius = 0.035\nhalf_track = 0.1\npoint_offset = 0.1\nvoltage_limit = 12.0\nright_wheel = {{ k = 1.0646, h = 0.084, T = 0.056 }}\nleft_wheel = {{ k = 1.1257, h = 0.0954, T = 0.0333 }}\n{}{}",
            steered("t", "tricycle", 0.0, 1.5),
            steered("c", "ackermann", 0.0, -1.5)
        )
    }

    #[test]
    fn robot_kinds_carry_only_their_own_keys() {
        let text = kinds_toml();
        let v = Scenario::parse(&text).unwrap().validate().unwrap();
        let kinds: Vec<_> = v.config().robots.iter().map(|r| r.kind().name()).collect();
        assert_eq!(kinds, ["differential", "tricycle", "ackermann"]);
        assert_eq!(v.law(), LawName::Slots);
        assert_eq!(v.designs().len(), 6);
        // A differential key on a tricycle, a steered key on a differential robot.
        let e = err(&text.replacen(
            "kind = \"tricycle\"\n",
            "kind = \"tricycle\"\nhalf_track = 0.1\n",
            1,
        ));
        assert!(
            e.contains("kind = \"tricycle\"") && e.contains("`half_track`"),
            "{e}"
        );
        let e = err(&text.replacen(
            "wheel_radius = 0.035\n",
            "wheel_radius = 0.035\nwheelbase = 0.3\n",
            1,
        ));
        assert!(
            e.contains("kind = \"differential\"") && e.contains("`wheelbase`"),
            "{e}"
        );
        // A tricycle without a wheelbase, a typo, an unknown kind.
        let e = err(&text.replacen(
            "kind = \"tricycle\"\npose = [0, 1.5, 0.0]\noffset = [0.0, 1.5]\nwheelbase = 0.3\n",
            "kind = \"tricycle\"\npose = [0, 1.5, 0.0]\noffset = [0.0, 1.5]\n",
            1,
        ));
        assert!(e.contains("tricycle") && e.contains("`wheelbase`"), "{e}");
        let e = err(&text.replacen("max_steering_rate", "max_steering_rte", 1));
        assert!(
            e.contains("`max_steering_rte`") && e.contains("tricycle"),
            "{e}"
        );
        let e = err(&text.replacen("kind = \"tricycle\"", "kind = \"unicycle\"", 1));
        assert!(e.contains("unicycle"), "{e}");
        // Values keep their line.
        let e = err(&text.replacen("wheelbase = 0.3", "wheelbase = -0.3", 1));
        assert!(e.contains("wheelbase"), "{e}");
    }

    #[test]
    fn fastest_tuning_and_laws_in_a_scenario() {
        let text =
            kinds_toml().replacen("left_wheel = {", "tuning = \"fastest\"\nleft_wheel = {", 1);
        let v = Scenario::parse(&text).unwrap().validate().unwrap();
        assert_eq!(v.designs()[0].method, "fastest");
        assert_eq!(v.designs()[2].method, "sigma");
        let coords = kinds_toml().replace(
            "kind = \"shape\"",
            "kind = \"shape\"\nlaw = \"coordinates\"",
        );
        assert_eq!(
            Scenario::parse(&coords).unwrap().validate().unwrap().law(),
            LawName::Coordinates
        );
        let e = err(&DEFAULT_TOML.replace("distance = 0.5 ", "law = \"slots\"\ndistance = 0.5 "));
        assert!(e.contains("formation.law"), "{e}");
    }

    #[test]
    fn bad_evaluation_and_safety_values_are_refused_with_their_key() {
        let text = kinds_toml();
        for (edit, key) in [
            ("[evaluation]\nstall_time = 0.0\n", "evaluation.stall_time"),
            ("[evaluation]\nstall_time = -1.0\n", "evaluation.stall_time"),
            (
                "[evaluation]\nmax_position_error = nan\n",
                "evaluation.max_position_error",
            ),
            (
                "[evaluation]\nmax_position_error = -0.1\n",
                "evaluation.max_position_error",
            ),
            (
                "[evaluation]\nmax_limits_fraction = 0.0\n",
                "evaluation.max_limits_fraction",
            ),
            ("[safety]\nmargin = nan\n", "safety.margin"),
            ("[safety]\nenabled = false\ngamma = -1.0\n", "safety.gamma"),
            (
                "[safety]\nenabled = true\ndeadlock_gain = 3.0\n",
                "safety.deadlock_gain",
            ),
        ] {
            let (table, line) = edit.split_once('\n').unwrap();
            let t = if text.contains(table) {
                text.replacen(&format!("{table}\n"), edit, 1)
            } else {
                format!("{table}\n{line}{text}")
            };
            let e = err(&t);
            assert!(e.contains(key), "{edit}: {e}");
        }
        // Two slots closer than the two bodies (and the margin) need.
        let e = err(&text.replacen("offset = [0.0, 1.5]", "offset = [0.0, 0.3]", 1));
        assert!(
            e.contains("offset") && e.contains("cannot be reached"),
            "{e}"
        );
        // Names: duplicate, empty, control characters.
        let e = err(&text.replacen("name = \"t\"", "name = \"d\"", 1));
        assert!(e.contains("unique"), "{e}");
        let e = err(&text.replacen("name = \"t\"", "name = \"\"", 1));
        assert!(e.contains("robots[1].name"), "{e}");
        let e = err(&text.replacen("name = \"t\"", "name = \"a\\nb\"", 1));
        assert!(e.contains("control character") && !e.contains('\n'), "{e}");
    }

    #[test]
    fn regression_issue7_array_lengths_are_exact() {
        let e = err(&DEFAULT_TOML.replace(
            "gains = [1.0, 1.0, 1.0, 1.0]",
            "gains = [1.0, 1.0, 1.0, 1.0, 9.0]",
        ));
        assert!(e.contains("4 numbers, got 5"), "{e}");
        let manual = DEFAULT_TOML.replacen(
            "tuning = \"sigma\"",
            "tuning = \"manual\"\nright_gains = [0.2, 4.0, 1.0]\nleft_gains = [0.15, 3.5]",
            1,
        );
        let e = err(&manual);
        assert!(
            e.contains("2 numbers, got 3") && e.starts_with("line 4"),
            "{e}"
        );
        let e = err(&DEFAULT_TOML.replacen("pose = [-0.1, -0.35, 0.0]", "pose = [-0.1, -0.35]", 1));
        assert!(e.contains("3 numbers, got 2"), "{e}");
    }

    #[test]
    fn regression_issue7_sample_period_longer_than_duration_refused() {
        let e = err(&DEFAULT_TOML.replace("sample_period = 0.01", "sample_period = 300.0"));
        assert!(
            e.contains("output.sample_period") && e.contains("<= duration"),
            "{e}"
        );
    }

    #[test]
    fn regression_issue7_huge_pose_named() {
        let e =
            err(&DEFAULT_TOML.replacen("pose = [-0.1, -0.35, 0.0]", "pose = [1e300, 0.0, 0.0]", 1));
        assert!(e.contains("robots[0] (r1).pose[0]"), "{e}");
    }

    #[test]
    fn regression_issue7_sample_period_advice_is_accepted() {
        let text = DEFAULT_TOML
            .replace("duration = 200.0", "duration = 20000.0")
            .replace("sample_period = 0.01", "sample_period = 0.001");
        let e = err(&text);
        let advice: f64 = e
            .rsplit("at least ")
            .next()
            .and_then(|s| s.trim_end_matches(" s").parse().ok())
            .unwrap_or_else(|| panic!("no advice in: {e}"));
        let ok = text.replace(
            "sample_period = 0.001",
            &format!("sample_period = {advice}"),
        );
        Scenario::parse(&ok).unwrap().validate().unwrap();
        let step_below = advice - 0.001;
        let bad = text.replace(
            "sample_period = 0.001",
            &format!("sample_period = {step_below}"),
        );
        assert!(err(&bad).contains("exceed the bound"));
    }

    #[test]
    fn regression_issue7_errors_are_one_line() {
        for text in [
            "[simulation\nduration = 1".to_string(),
            DEFAULT_TOML.replace("seed = 1 ", "seed = 1\nfoo = 2 "),
            DEFAULT_TOML.replace("kind = \"sine\"", "kind = \"spiral\""),
            DEFAULT_TOML.replacen("h = 0.084", "h = -0.084", 1),
        ] {
            let e = err(&text);
            assert!(!e.contains('\n') && e.starts_with("line "), "{e}");
        }
        let e = err(&DEFAULT_TOML.replace("kind = \"sine\"", "kind = \"spiral\""));
        assert!(e.contains("spiral") && e.contains("lemniscate"), "{e}");
    }

    #[test]
    fn regression_issue7_set_errors_name_the_override() {
        let e = Scenario::parse_with_overrides(
            DEFAULT_TOML,
            &["simulation.inner_loop=perfect".to_string()],
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("--set simulation.inner_loop=perfect") && e.contains("perfect"),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
        // An error in the file itself keeps its position, with or without overrides.
        let bad = DEFAULT_TOML.replace("seed = 1 ", "seed = 1\nfoo = 2 ");
        let e = Scenario::parse_with_overrides(&bad, &["simulation.duration=20".to_string()])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("line 12, column 1") && e.contains("foo"),
            "{e}"
        );
    }

    #[test]
    fn manual_gains_and_rule_parameters() {
        let manual = DEFAULT_TOML.replacen(
            "tuning = \"sigma\"",
            "tuning = \"manual\"\nright_gains = [0.2, 4.0]\nleft_gains = [0.15, 3.5]",
            1,
        );
        let v = Scenario::parse(&manual).unwrap().validate().unwrap();
        let d = v.designs();
        assert_eq!(d[0].method, "manual");
        assert_abs_diff_eq!(d[0].kp, 0.2, epsilon = 1e-15);
        assert_abs_diff_eq!(d[1].ki, 3.5, epsilon = 1e-15);
        let unstable = manual.replace("right_gains = [0.2, 4.0]", "right_gains = [2.0, 40.0]");
        let e = err(&unstable);
        assert!(e.contains("right_gains") && e.contains("stabilise"), "{e}");
        let missing = DEFAULT_TOML.replacen("tuning = \"sigma\"", "tuning = \"manual\"", 1);
        assert!(err(&missing).contains("right_gains"));
        let lam = DEFAULT_TOML.replacen(
            "tuning = \"sigma\"",
            "tuning = \"lambda\"\nlambda = 0.05",
            1,
        );
        let v = Scenario::parse(&lam).unwrap().validate().unwrap();
        let d = v.designs();
        // Kc = T / (k (h + λ)) with λ = 0.05 on seed-right.
        let kc = 0.056 / (1.0646 * (0.084 + 0.05));
        approx::assert_relative_eq!(d[0].kp, kc, max_relative = 1e-12);
        let stray =
            DEFAULT_TOML.replacen("tuning = \"sigma\"", "tuning = \"sigma\"\ntau_c = 0.1", 1);
        assert!(err(&stray).contains("tau_c"));
    }

    #[test]
    fn overrides_set_existing_keys_only() {
        let sets = [
            "simulation.duration=20".to_string(),
            "simulation.inner_loop=ideal".to_string(),
            "robots.1.tuning=\"lambda\"".to_string(),
            "formation.gains=[2.0, 2.0, 1.0, 1.0]".to_string(),
        ];
        let s = Scenario::parse_with_overrides(DEFAULT_TOML, &sets).unwrap();
        assert_abs_diff_eq!(s.simulation.duration, 20.0, epsilon = 1e-12);
        assert_eq!(s.simulation.inner_loop, InnerLoop::Ideal);
        assert_eq!(s.robots[1].tuning, MethodName::Lambda);
        assert_eq!(
            s.formation.gains,
            Some(Gains::Each(vec![2.0, 2.0, 1.0, 1.0]))
        );
        for (bad, want) in [
            ("simulation.durration=3", "durration"),
            ("robots.5.tuning=sigma", "'5'"),
            ("nonsense", "KEY=VALUE"),
            ("simulation.duration=\"long\"", "duration"),
        ] {
            let e = Scenario::parse_with_overrides(DEFAULT_TOML, &[bad.to_string()])
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{bad}: {e}");
        }
    }

    #[test]
    fn scalar_functions_and_every_trajectory_kind() {
        for traj in [
            "kind = \"line\"\nvelocity = [0.1, 0.0]",
            "kind = \"circle\"\nradius = 2.0\nomega = 0.05",
            "kind = \"lemniscate\"\nscale = 2.0\nomega = 0.05",
            "kind = \"waypoints\"\npoints = [[0, 0, 0], [50, 3, 1], [100, 5, 0]]",
        ] {
            let text = DEFAULT_TOML.replace(
                "kind = \"sine\"\nspeed = 0.1\namplitude = 0.5\nomega = 0.1",
                traj,
            );
            let text = text.replace(
                "distance = 0.5  ",
                "distance = { kind = \"sine\", offset = 0.5, amplitude = 0.1, omega = 0.2 }  ",
            );
            Scenario::parse(&text).unwrap().validate().unwrap();
        }
        let e = err(&DEFAULT_TOML.replace("omega = 0.1\n", "omega = 0.1\nradius = 3\n"));
        assert!(e.contains("radius"), "{e}");
    }
}
