//! The `sim-robot` node: a [`SimRobot`] stepped in real time, commanded on `/NAME/cmd_vel`
//! (`geometry_msgs/msg/Twist`: `linear.x` the axle-centre speed, `angular.z` the yaw rate)
//! and publishing `/NAME/odom` (`nav_msgs/msg/Odometry`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::session::{RosNode, SessionOptions};
use crate::sim::SimRobot;
use crate::wire::cdr::CdrError;
use crate::wire::msg::{
    Header, Odometry, Point, Pose, PoseWithCovariance, Quaternion, Time, Twist,
    TwistWithCovariance, Vector3,
};
use crate::RosError;
use tandem_robot::actuator::RobotState;

/// Variance reported for the simulated pose and twist components that the robot integrates
/// (x, y, yaw; v, ω): the simulator's state is exact up to rounding, so the honest variance
/// is tiny but not zero (a standard deviation of 1 µm, 1 µrad, 1 µm/s, 1 µrad/s). z, roll
/// and pitch, and the lateral and vertical velocities, are fixed at 0 by the planar,
/// non-holonomic model: their variance is 0.
pub const STATE_VARIANCE: f64 = 1e-12;

/// Options of the `sim-robot` node.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotNodeOptions {
    /// Odometry rate \[Hz\], in (0, 1000].
    pub odom_rate: f64,
    /// Stop (zero command) when no command came for this long \[s\], > 0.
    pub cmd_timeout: f64,
    /// Stop the node after this long \[s\] (none: until `stop` is set).
    pub duration: Option<f64>,
}

impl Default for RobotNodeOptions {
    fn default() -> Self {
        Self {
            odom_rate: 50.0,
            cmd_timeout: 0.5,
            duration: None,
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
            if !(d.is_finite() && d > 0.0) {
                return Err(RosError::Arg {
                    flag: "--duration",
                    why: format!("{d}: accepted a finite time > 0 s"),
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

/// The odometry message of a robot state: axle-centre pose in `NAME/odom`, body twist in
/// `NAME/base_link` (REP-105), stamped `stamp`.
#[must_use]
pub fn odometry_of(name: &str, s: &RobotState, stamp: Time) -> Odometry {
    let v = STATE_VARIANCE;
    Odometry {
        header: Header {
            stamp,
            frame_id: format!("{name}/odom"),
        },
        child_frame_id: format!("{name}/base_link"),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: s.pose.x,
                    y: s.pose.y,
                    z: 0.0,
                },
                orientation: Quaternion::from_yaw(s.pose.phi),
            },
            covariance: diagonal_covariance([v, v, 0.0, 0.0, 0.0, v]),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: s.signals.v,
                    y: 0.0,
                    z: 0.0,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: s.signals.w,
                },
            },
            covariance: diagonal_covariance([v, 0.0, 0.0, 0.0, 0.0, v]),
        },
    }
}

/// Wall-clock time as a ROS stamp.
#[must_use]
pub fn now_stamp() -> Time {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Time {
        sec: i32::try_from(d.as_secs()).unwrap_or(i32::MAX),
        nanosec: d.subsec_nanos(),
    }
}

/// What a `sim-robot` run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotRunReport {
    /// The final state.
    pub state: RobotState,
    /// Commands received.
    pub commands: u64,
    /// Odometry messages published.
    pub odometry: i64,
    /// Integration steps that ran late by more than one control period (the host could not
    /// keep up).
    pub late_steps: u64,
}

#[derive(Default)]
struct Inbox {
    last: Option<(f64, f64, Instant)>,
    count: u64,
    bad: Option<CdrError>,
}

/// Run the robot in real time until `stop` is set or the duration ends. A command that does
/// not decode ends the run with [`RosError::Decode`].
pub fn run_sim_robot(
    session: &SessionOptions,
    mut robot: SimRobot,
    opts: &RobotNodeOptions,
    stop: &AtomicBool,
) -> Result<RobotRunReport, RosError> {
    opts.validate()?;
    let name = robot.name().to_string();
    let z = session.open()?;
    let mut node = RosNode::new(z, session, &name)?;
    let odom_topic = format!("/{name}/odom");
    let cmd_topic = format!("/{name}/cmd_vel");
    let odom = node.publisher::<Odometry>(&odom_topic)?;
    let inbox = Arc::new(Mutex::new(Inbox::default()));
    let sink = Arc::clone(&inbox);
    let _sub = node.subscribe::<Twist, _>(&cmd_topic, move |r| {
        if let Ok(mut b) = sink.lock() {
            match r {
                Ok(m) => {
                    b.last = Some((m.message.linear.x, m.message.angular.z, Instant::now()));
                    b.count += 1;
                }
                Err(e) => {
                    b.bad.get_or_insert(e);
                }
            }
        }
    })?;
    let step = robot.step_size();
    let per_odom = ((1.0 / (opts.odom_rate * step)).round() as u64).max(1);
    let timeout = Duration::from_secs_f64(opts.cmd_timeout);
    let start = Instant::now();
    let end = opts.duration.map(|d| start + Duration::from_secs_f64(d));
    let mut k: u64 = 0;
    let mut late = 0u64;
    let mut commands = 0;
    odom.publish(&odometry_of(&name, &robot.state(), now_stamp()))?;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if end.is_some_and(|e| now >= e) {
            break;
        }
        let (cmd, count, bad) = match inbox.lock() {
            Ok(mut b) => (b.last, b.count, b.bad.take()),
            Err(_) => (None, 0, None),
        };
        if let Some(source) = bad {
            return Err(RosError::Decode {
                topic: cmd_topic,
                source,
            });
        }
        commands = count;
        let (v, w) = match cmd {
            Some((v, w, at)) if now.duration_since(at) <= timeout => (v, w),
            _ => (0.0, 0.0),
        };
        robot.command(v, w);
        let target = (now.duration_since(start).as_secs_f64() / step) as u64;
        if target > k + 1 {
            late += target - k - 1;
        }
        while k < target {
            robot.step();
            k += 1;
            if k.is_multiple_of(per_odom) {
                odom.publish(&odometry_of(&name, &robot.state(), now_stamp()))?;
            }
        }
        let next = start + Duration::from_secs_f64((k + 1) as f64 * step);
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
    }
    Ok(RobotRunReport {
        state: robot.state(),
        commands,
        odometry: odom.published(),
        late_steps: late,
    })
}
