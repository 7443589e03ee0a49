//! The `sim-robot` node: a [`SimRobot`] stepped in real time, as a real robot's base
//! controller behaves on ROS 2.
//!
//! * It subscribes its command topic (`/NAME/cmd_vel` by default) in the interface's type:
//!   `geometry_msgs/msg/TwistStamped` or `Twist` (`linear.x` the kinematic centre's speed,
//!   `angular.z` the yaw rate), or `ackermann_msgs/msg/AckermannDriveStamped` for a steered
//!   robot.
//! * A command that does not decode, has a non-finite field, or is outside the physical
//!   range ([`crate::sim::check_physical`]) is dropped and counted, with at most one warning
//!   per topic per second; the others are clamped to what the actuators reach
//!   ([`tandem_robot::kinds::RobotSetup::clamp_twist`]). The node never stops on input and
//!   its state stays finite.
//! * It publishes `nav_msgs/msg/Odometry` on its odometry topic as a real robot does: in its
//!   own frame `NAME/odom`, starting at (0, 0, 0) where it starts ([`OdomOrigin::Start`]),
//!   or in the world frame ([`OdomOrigin::World`]); `/tf` (`NAME/odom` → `NAME/base_link`)
//!   and `joint_states` (its wheels), so RViz shows it; and, if asked, its true world pose as
//!   a `geometry_msgs/msg/PoseStamped` (a motion-capture stand-in).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::interface::RobotInterface;
use crate::session::{DropWarning, RosNode, SessionOptions, TopicHealth};
use crate::sim::{check_physical, SimRobot};
use crate::wire::msg::{
    AckermannDriveStamped, Header, JointState, Odometry, Point, Pose, PoseStamped,
    PoseWithCovariance, Quaternion, TfMessage, Time, TransformStamped, Twist, TwistStamped,
    TwistWithCovariance, Vector3,
};
use crate::RosError;
use tandem_robot::actuator::{ActuatorSample, RobotState};
use tandem_robot::kinematics;
use tandem_scenario::CmdType;

/// Variance reported for the simulated pose and twist components that the robot integrates
/// (x, y, yaw; v, ω): the simulator's state is exact up to rounding, so the honest variance
/// is tiny but not zero (a standard deviation of 1 µm, 1 µrad, 1 µm/s, 1 µrad/s). z, roll
/// and pitch, and the lateral and vertical velocities, are fixed at 0 by the planar,
/// non-holonomic model: their variance is 0.
pub const STATE_VARIANCE: f64 = 1e-12;

/// Where the published odometry's origin is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OdomOrigin {
    /// The robot's own `NAME/odom` frame, (0, 0, 0) where it started (a real robot's).
    #[default]
    Start,
    /// The world frame (the interface's `world_frame`): the true pose.
    World,
}

impl OdomOrigin {
    /// Parse `start` or `world`.
    pub fn parse(s: &str) -> Result<Self, RosError> {
        match s {
            "start" => Ok(Self::Start),
            "world" => Ok(Self::World),
            _ => Err(RosError::Arg {
                flag: "--odom-origin",
                why: format!("'{s}': accepted start or world"),
            }),
        }
    }
}

/// Options of the `sim-robot` node.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotNodeOptions {
    /// Odometry rate \[Hz\], in (0, 1000].
    pub odom_rate: f64,
    /// Stop (zero command) when no command came for this long \[s\], > 0.
    pub cmd_timeout: f64,
    /// Stop the node after this long \[s\] (none: until `stop` is set).
    pub duration: Option<f64>,
    /// Origin of the published odometry.
    pub odom_origin: OdomOrigin,
    /// Also publish the true world pose on the interface's pose topic.
    pub publish_pose: bool,
}

impl Default for RobotNodeOptions {
    fn default() -> Self {
        Self {
            odom_rate: 50.0,
            cmd_timeout: 0.5,
            duration: None,
            odom_origin: OdomOrigin::Start,
            publish_pose: false,
        }
    }
}

impl RobotNodeOptions {
    /// Check the ranges.
    pub fn validate(&self) -> Result<(), RosError> {
        if !(self.odom_rate.is_finite() && self.odom_rate > 0.0 && self.odom_rate <= 1000.0) {
            return Err(RosError::Arg {
                flag: "--odom-rate",
                why: format!("{}: accepted (0, 1000] Hz", self.odom_rate),
            });
        }
        if !(self.cmd_timeout.is_finite() && self.cmd_timeout > 0.0 && self.cmd_timeout <= 3600.0) {
            return Err(RosError::Arg {
                flag: "--cmd-timeout",
                why: format!("{}: accepted (0, 3600] s", self.cmd_timeout),
            });
        }
        if let Some(d) = self.duration {
            if !(d.is_finite() && d > 0.0 && d <= 1e7) {
                return Err(RosError::Arg {
                    flag: "--duration",
                    why: format!("{d}: accepted a finite time in (0, 1e7] s"),
                });
            }
        }
        Ok(())
    }
}

/// The row-major 6×6 covariance with `diag` on the diagonal.
#[must_use]
pub fn diagonal_covariance(diag: [f64; 6]) -> [f64; 36] {
    let mut c = [0.0; 36];
    for (i, d) in diag.iter().enumerate() {
        c[i * 7] = *d;
    }
    c
}

fn ros_pose(p: &kinematics::Pose) -> Pose {
    Pose {
        position: Point {
            x: p.x,
            y: p.y,
            z: 0.0,
        },
        orientation: Quaternion::from_yaw(p.phi),
    }
}

/// The odometry message of a pose and the actuators' signals: the pose in `frame`, the body
/// twist in `child` (REP-105), stamped `stamp`.
#[must_use]
pub fn odometry_in(
    frame: &str,
    child: &str,
    pose: &kinematics::Pose,
    signals: &ActuatorSample,
    stamp: Time,
) -> Odometry {
    let v = STATE_VARIANCE;
    Odometry {
        header: Header {
            stamp,
            frame_id: frame.to_string(),
        },
        child_frame_id: child.to_string(),
        pose: PoseWithCovariance {
            pose: ros_pose(pose),
            covariance: diagonal_covariance([v, v, 0.0, 0.0, 0.0, v]),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: signals.v,
                    y: 0.0,
                    z: 0.0,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: signals.w,
                },
            },
            covariance: diagonal_covariance([v, 0.0, 0.0, 0.0, 0.0, v]),
        },
    }
}

/// The odometry message of a robot state: pose in `NAME/odom`, body twist in
/// `NAME/base_link` (REP-105), stamped `stamp`; the pose as the state gives it.
#[must_use]
pub fn odometry_of(name: &str, s: &RobotState, stamp: Time) -> Odometry {
    odometry_in(
        &format!("{name}/odom"),
        &format!("{name}/base_link"),
        &s.pose,
        &s.signals,
        stamp,
    )
}

/// `pose` seen from `origin`: the pose in a frame whose origin is `origin` (the odometry
/// of a robot that started at `origin`).
#[must_use]
pub fn relative_to(origin: &kinematics::Pose, pose: &kinematics::Pose) -> kinematics::Pose {
    let (s, c) = origin.phi.sin_cos();
    let (dx, dy) = (pose.x - origin.x, pose.y - origin.y);
    kinematics::Pose {
        x: c * dx + s * dy,
        y: -s * dx + c * dy,
        phi: pose.phi - origin.phi,
    }
}

/// The inverse of [`relative_to`]: a pose given in the frame whose origin is `origin`,
/// in the outer frame.
#[must_use]
pub fn compose(origin: &kinematics::Pose, local: &kinematics::Pose) -> kinematics::Pose {
    let (s, c) = origin.phi.sin_cos();
    kinematics::Pose {
        x: origin.x + c * local.x - s * local.y,
        y: origin.y + s * local.x + c * local.y,
        phi: origin.phi + local.phi,
    }
}

/// Wall-clock time as a ROS stamp.
#[must_use]
pub fn now_stamp() -> Time {
    stamp_of(SystemTime::now())
}

/// A wall-clock time as a ROS stamp (times before 1970 give 0, saturates at `i32::MAX` s).
#[must_use]
pub fn stamp_of(t: SystemTime) -> Time {
    let d = t.duration_since(UNIX_EPOCH).unwrap_or_default();
    Time {
        sec: i32::try_from(d.as_secs()).unwrap_or(i32::MAX),
        nanosec: d.subsec_nanos(),
    }
}

/// Real-time stepping of a simulation of fixed step: how many steps are due at a time,
/// counting those run late (more than one step behind: the host could not keep up), and the
/// sleep until the next. The `sim-robot` node and its ros2_control mode step through it.
#[derive(Debug, Clone)]
pub struct StepClock {
    start: Instant,
    step: f64,
    k: u64,
    target: u64,
    late: u64,
}

impl StepClock {
    /// A clock of step `step` \[s\] (> 0) from `start`, no step taken.
    #[must_use]
    pub fn new(start: Instant, step: f64) -> Self {
        Self {
            start,
            step,
            k: 0,
            target: 0,
            late: 0,
        }
    }

    /// The index of the next step due at `now` (1, 2, ...: the step it brings the
    /// simulation to), counting it taken; `None` when the simulation has caught up.
    pub fn next_due(&mut self, now: Instant) -> Option<u64> {
        if self.k >= self.target {
            let target = (now.duration_since(self.start).as_secs_f64() / self.step) as u64;
            if target <= self.k {
                return None;
            }
            if target > self.k + 1 {
                self.late += target - self.k - 1;
            }
            self.target = target;
        }
        self.k += 1;
        Some(self.k)
    }

    /// Sleep until the next step is due.
    pub fn sleep_to_next(&self) {
        let next = self.start + Duration::from_secs_f64((self.k + 1) as f64 * self.step);
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
    }

    /// Steps run late so far.
    #[must_use]
    pub fn late_steps(&self) -> u64 {
        self.late
    }
}

/// What a `sim-robot` run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotRunReport {
    /// The final state (world frame).
    pub state: RobotState,
    /// Commands accepted.
    pub commands: u64,
    /// Commands dropped (did not decode, not finite, outside the physical range).
    pub dropped: u64,
    /// Accepted commands clamped to what the actuators reach.
    pub clamped: u64,
    /// Odometry messages published.
    pub odometry: i64,
    /// Integration steps that ran late by more than one control period (the host could not
    /// keep up).
    pub late_steps: u64,
}

/// What the `sim-robot` node wants its user to know (the library does not print).
#[derive(Debug, Clone, PartialEq)]
pub enum RobotEvent {
    /// The keys it publishes and subscribes.
    Interface {
        /// Data keys published.
        publishes: Vec<String>,
        /// Data keys subscribed.
        subscribes: Vec<String>,
    },
    /// No router yet: still trying.
    WaitingForRouter {
        /// Attempts so far.
        attempts: u64,
        /// Why the last failed.
        why: String,
    },
    /// Commands were dropped (at most one event per second).
    Dropped(DropWarning),
}

#[derive(Default)]
struct Inbox {
    last: Option<(f64, f64, Instant)>,
    seq: u64,
}

/// Run the robot in real time until `stop` is set or the duration ends. No received message
/// ends the run: see the module documentation.
pub fn run_sim_robot(
    session: &SessionOptions,
    mut robot: SimRobot,
    iface: &RobotInterface,
    opts: &RobotNodeOptions,
    stop: &AtomicBool,
    mut events: impl FnMut(&RobotEvent),
) -> Result<RobotRunReport, RosError> {
    opts.validate()?;
    let name = robot.name().to_string();
    let z = session.open_until(stop, |attempts, why| {
        events(&RobotEvent::WaitingForRouter {
            attempts,
            why: why.to_string(),
        })
    })?;
    let mut node = RosNode::new(z, session, &format!("sim_{name}"))?;
    let odom = node.publisher::<Odometry>(&iface.odom_topic)?;
    let tf = node.publisher::<TfMessage>("/tf")?;
    let joints_topic = crate::wire::rmw::resolve_topic(&iface.namespace, "joint_states")?;
    let joints = node.publisher::<JointState>(&joints_topic)?;
    let pose_pub = if opts.publish_pose {
        Some(node.publisher::<PoseStamped>(&iface.pose_topic)?)
    } else {
        None
    };
    let inbox = Arc::new(Mutex::new(Inbox::default()));
    let health = TopicHealth::new(&iface.cmd_topic);
    let reach = robot.setup().twist_reach();
    let store = {
        let inbox = Arc::clone(&inbox);
        move |v: f64, w: f64| -> Result<(), String> {
            check_physical(&reach, v, w)?;
            let mut b = inbox
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            b.last = Some((v, w, Instant::now()));
            b.seq += 1;
            Ok(())
        }
    };
    let sub = match iface.cmd_type {
        CmdType::Twist => {
            node.subscribe_checked::<Twist, _>(&iface.cmd_topic, Arc::clone(&health), move |m| {
                store(m.message.linear.x, m.message.angular.z)
            })?
        }
        CmdType::TwistStamped => node.subscribe_checked::<TwistStamped, _>(
            &iface.cmd_topic,
            Arc::clone(&health),
            move |m| store(m.message.twist.linear.x, m.message.twist.angular.z),
        )?,
        CmdType::AckermannDriveStamped => {
            let model = robot.clone();
            node.subscribe_checked::<AckermannDriveStamped, _>(
                &iface.cmd_topic,
                Arc::clone(&health),
                move |m| {
                    let d = m.message.drive;
                    let (v, w) = model.twist_of_steering(d.speed, d.steering_angle)?;
                    store(v, w)
                },
            )?
        }
    };
    let mut publishes = vec![
        odom.key().to_string(),
        tf.key().to_string(),
        joints.key().to_string(),
    ];
    if let Some(p) = &pose_pub {
        publishes.push(p.key().to_string());
    }
    events(&RobotEvent::Interface {
        publishes,
        subscribes: vec![sub.key().to_string()],
    });

    let (odom_frame, base_frame) = match opts.odom_origin {
        OdomOrigin::Start => (format!("{name}/odom"), format!("{name}/base_link")),
        OdomOrigin::World => (iface.world_frame.clone(), format!("{name}/base_link")),
    };
    let start_pose = robot.start_pose();
    let step = robot.step_size();
    let start = Instant::now();
    let start_wall = SystemTime::now();
    // Each message is stamped with the time its state is of (the start plus the steps
    // taken), not the time it leaves: a step run late, in a catch-up, keeps its own time.
    let publish_all = |robot: &SimRobot, k: u64| -> Result<(), RosError> {
        let s = robot.state();
        let stamp = stamp_of(start_wall + Duration::from_secs_f64(k as f64 * step));
        let pose = match opts.odom_origin {
            OdomOrigin::Start => relative_to(&start_pose, &s.pose),
            OdomOrigin::World => s.pose,
        };
        odom.publish(&odometry_in(
            &odom_frame,
            &base_frame,
            &pose,
            &s.signals,
            stamp,
        ))?;
        let q = Quaternion::from_yaw(pose.phi);
        let header = Header {
            stamp,
            frame_id: odom_frame.clone(),
        };
        tf.publish(&TfMessage {
            transforms: vec![TransformStamped {
                header: header.clone(),
                child_frame_id: base_frame.clone(),
                translation: Vector3 {
                    x: pose.x,
                    y: pose.y,
                    z: 0.0,
                },
                rotation: q,
            }],
        })?;
        let (names, position, velocity) = robot.joints();
        joints.publish(&JointState {
            header: Header {
                stamp,
                frame_id: base_frame.clone(),
            },
            name: names.iter().map(|n| (*n).to_string()).collect(),
            position: position.to_vec(),
            velocity: velocity.to_vec(),
            effort: Vec::new(),
        })?;
        if let Some(p) = &pose_pub {
            p.publish(&PoseStamped {
                header: Header {
                    stamp,
                    frame_id: iface.world_frame.clone(),
                },
                pose: ros_pose(&s.pose),
            })?;
        }
        Ok(())
    };

    let per_odom = ((1.0 / (opts.odom_rate * step)).round() as u64).max(1);
    let timeout = Duration::from_secs_f64(opts.cmd_timeout);
    let end = opts.duration.map(|d| start + Duration::from_secs_f64(d));
    let mut clock = StepClock::new(start, step);
    let mut seen_seq = 0u64;
    let mut clamped = 0u64;
    publish_all(&robot, 0)?;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if end.is_some_and(|e| now >= e) {
            break;
        }
        if let Some(w) = health.warning(now) {
            events(&RobotEvent::Dropped(w));
        }
        let (cmd, seq) = {
            let b = inbox
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            (b.last, b.seq)
        };
        let (v, w) = match cmd {
            Some((v, w, at)) if now.duration_since(at) <= timeout => (v, w),
            _ => (0.0, 0.0),
        };
        // Physical range checked on receipt: this only clamps to the actuators' reach.
        if let Ok(c) = robot.command_checked(v, w) {
            if c.clamped && seq != seen_seq {
                clamped += 1;
            }
        }
        seen_seq = seq;
        while let Some(k) = clock.next_due(now) {
            robot.step();
            if k.is_multiple_of(per_odom) {
                publish_all(&robot, k)?;
            }
        }
        clock.sleep_to_next();
    }
    if let Some(w) = health.warning(Instant::now() + Duration::from_secs(2)) {
        events(&RobotEvent::Dropped(w));
    }
    Ok(RobotRunReport {
        state: robot.state(),
        commands: health.accepted(),
        dropped: health.dropped(),
        clamped,
        odometry: odom.published(),
        late_steps: clock.late_steps(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_clock_catches_up_and_counts_late_steps() {
        let step = 1e-3;
        let start = Instant::now();
        let mut c = StepClock::new(start, step);
        // 10.5 steps after the start: steps 1 to 10 are due, 9 of them late.
        let now = start + Duration::from_secs_f64(10.5 * step);
        let due: Vec<u64> = std::iter::from_fn(|| c.next_due(now)).collect();
        assert_eq!(due, (1..=10).collect::<Vec<_>>());
        assert_eq!(c.late_steps(), 9);
        // On time: one step, none late.
        let now = start + Duration::from_secs_f64(11.2 * step);
        assert_eq!(std::iter::from_fn(|| c.next_due(now)).count(), 1);
        assert_eq!(c.late_steps(), 9);
    }

    #[test]
    fn relative_and_compose_invert_each_other() {
        let o = kinematics::Pose {
            x: 1.0,
            y: -2.0,
            phi: 0.7,
        };
        let p = kinematics::Pose {
            x: 1.5,
            y: -1.0,
            phi: 1.2,
        };
        let l = relative_to(&o, &p);
        let back = compose(&o, &l);
        assert!((back.x - p.x).abs() < 1e-12 && (back.y - p.y).abs() < 1e-12);
        assert!((back.phi - p.phi).abs() < 1e-12);
        // The origin itself is (0, 0, 0) in its own frame.
        let z = relative_to(&o, &o);
        assert_eq!((z.x, z.y, z.phi), (0.0, 0.0, 0.0));
        // A point straight ahead of the origin is on the local x axis.
        let ahead = kinematics::Pose {
            x: 1.0 + 0.7f64.cos(),
            y: -2.0 + 0.7f64.sin(),
            phi: 0.7,
        };
        let l = relative_to(&o, &ahead);
        assert!((l.x - 1.0).abs() < 1e-12 && l.y.abs() < 1e-12);
        assert!(OdomOrigin::parse("moon").is_err());
    }
}
