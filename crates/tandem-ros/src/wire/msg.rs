//! The ROS 2 messages tandem speaks, with their CDR encoding:
//! `geometry_msgs/msg/Twist` (commands) and `nav_msgs/msg/Odometry` (measurements), and the
//! messages they are built of. Field order and types follow the `.msg` definitions of ROS 2
//! Jazzy (unchanged in Kilted and Rolling).

use super::cdr::{CdrError, CdrReader, CdrWriter};
use super::typehash::{self, TypeDescription};

/// A message type with a CDR encoding and a ROS 2 type description.
pub trait RosMessage: Sized {
    /// ROS 2 interface name, e.g. `geometry_msgs/msg/Twist`.
    const TYPE_NAME: &'static str;
    /// DDS type name, e.g. `geometry_msgs::msg::dds_::Twist_` (used in key expressions).
    const DDS_TYPE_NAME: &'static str;
    /// Append the fields (no header).
    fn write(&self, w: &mut CdrWriter);
    /// Read the fields (after the header).
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError>;
    /// The type description of REP 2011 (this type and every type it refers to).
    fn type_description() -> TypeDescription;

    /// The CDR payload: little-endian encapsulation header, then the fields.
    #[must_use]
    fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.write(&mut w);
        w.finish()
    }

    /// Decode a whole CDR payload (header included); trailing data beyond padding is refused.
    fn from_cdr(payload: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(payload)?;
        let m = Self::read(&mut r)?;
        r.end(Self::TYPE_NAME)?;
        Ok(m)
    }

    /// The RIHS01 type hash, `RIHS01_<64 hex digits>`.
    #[must_use]
    fn type_hash() -> String {
        typehash::rihs01(&Self::type_description())
    }
}

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the epoch of the clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, in `[0, 1e9)`.
    pub nanosec: u32,
}

impl Time {
    /// From seconds \[s\] (negative or non-finite times become 0; saturates at `i32::MAX`).
    #[must_use]
    pub fn from_secs_f64(t: f64) -> Self {
        if !(t.is_finite() && t > 0.0) {
            return Self::default();
        }
        let sec = t.floor().min(i32::MAX as f64);
        let nanosec = ((t - sec) * 1e9).round().clamp(0.0, 999_999_999.0) as u32;
        Self {
            sec: sec as i32,
            nanosec,
        }
    }

    /// As seconds \[s\].
    #[must_use]
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Header {
    /// Acquisition time.
    pub stamp: Time,
    /// Coordinate frame.
    pub frame_id: String,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Twist`: linear \[m/s\] and angular \[rad/s\] velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Linear velocity \[m/s\] (x forward in the body frame).
    pub linear: Vector3,
    /// Angular velocity \[rad/s\] (z is the yaw rate).
    pub angular: Vector3,
}

/// `geometry_msgs/msg/Point` \[m\].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion` (`w` last, as in the `.msg`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self::from_yaw(0.0)
    }
}

impl Quaternion {
    /// The rotation by `yaw` \[rad\] about z: `(0, 0, sin(yaw/2), cos(yaw/2))`.
    #[must_use]
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// The yaw \[rad\] in (−π, π] of this rotation (ZYX convention).
    #[must_use]
    pub fn yaw(&self) -> f64 {
        let (x, y, z, w) = (self.x, self.y, self.z, self.w);
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Position \[m\].
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseWithCovariance`: row-major 6×6 covariance over
/// `(x, y, z, rot x, rot y, rot z)` \[m², rad²\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseWithCovariance {
    /// Pose.
    pub pose: Pose,
    /// Covariance, row-major.
    pub covariance: [f64; 36],
}

/// `geometry_msgs/msg/TwistWithCovariance`: row-major 6×6 covariance over
/// `(vx, vy, vz, wx, wy, wz)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwistWithCovariance {
    /// Twist.
    pub twist: Twist,
    /// Covariance, row-major.
    pub covariance: [f64; 36],
}

/// `nav_msgs/msg/Odometry`: the pose in `header.frame_id`, the twist in `child_frame_id`.
#[derive(Debug, Clone, PartialEq)]
pub struct Odometry {
    /// Stamp and pose frame.
    pub header: Header,
    /// Frame of the twist (the body frame).
    pub child_frame_id: String,
    /// Pose estimate.
    pub pose: PoseWithCovariance,
    /// Velocity estimate, in the child frame.
    pub twist: TwistWithCovariance,
}

impl Time {
    fn write(&self, w: &mut CdrWriter) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            sec: r.i32("stamp.sec")?,
            nanosec: r.u32("stamp.nanosec")?,
        })
    }
}

impl Vector3 {
    fn write(&self, w: &mut CdrWriter) {
        w.f64(self.x);
        w.f64(self.y);
        w.f64(self.z);
    }
    fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, CdrError> {
        Ok(Self {
            x: r.finite_f64(field)?,
            y: r.finite_f64(field)?,
            z: r.finite_f64(field)?,
        })
    }
}

fn write_twist(t: &Twist, w: &mut CdrWriter) {
    t.linear.write(w);
    t.angular.write(w);
}

fn read_twist(r: &mut CdrReader<'_>) -> Result<Twist, CdrError> {
    Ok(Twist {
        linear: Vector3::read(r, "twist.linear")?,
        angular: Vector3::read(r, "twist.angular")?,
    })
}

fn write_cov(c: &[f64; 36], w: &mut CdrWriter) {
    for &v in c {
        w.f64(v);
    }
}

fn read_cov(r: &mut CdrReader<'_>, field: &'static str) -> Result<[f64; 36], CdrError> {
    let mut c = [0.0; 36];
    for v in &mut c {
        *v = r.finite_f64(field)?;
    }
    Ok(c)
}

impl RosMessage for Twist {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/Twist";
    const DDS_TYPE_NAME: &'static str = "geometry_msgs::msg::dds_::Twist_";
    fn write(&self, w: &mut CdrWriter) {
        write_twist(self, w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        read_twist(r)
    }
    fn type_description() -> TypeDescription {
        typehash::twist_description()
    }
}

impl RosMessage for Odometry {
    const TYPE_NAME: &'static str = "nav_msgs/msg/Odometry";
    const DDS_TYPE_NAME: &'static str = "nav_msgs::msg::dds_::Odometry_";
    fn write(&self, w: &mut CdrWriter) {
        self.header.stamp.write(w);
        w.string(&self.header.frame_id);
        w.string(&self.child_frame_id);
        let p = &self.pose.pose;
        w.f64(p.position.x);
        w.f64(p.position.y);
        w.f64(p.position.z);
        w.f64(p.orientation.x);
        w.f64(p.orientation.y);
        w.f64(p.orientation.z);
        w.f64(p.orientation.w);
        write_cov(&self.pose.covariance, w);
        write_twist(&self.twist.twist, w);
        write_cov(&self.twist.covariance, w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let stamp = Time::read(r)?;
        let frame_id = r.string("header.frame_id")?;
        let child_frame_id = r.string("child_frame_id")?;
        let f = "pose.pose";
        let position = Point {
            x: r.finite_f64(f)?,
            y: r.finite_f64(f)?,
            z: r.finite_f64(f)?,
        };
        let orientation = Quaternion {
            x: r.finite_f64(f)?,
            y: r.finite_f64(f)?,
            z: r.finite_f64(f)?,
            w: r.finite_f64(f)?,
        };
        let pose_cov = read_cov(r, "pose.covariance")?;
        let twist = read_twist(r)?;
        let twist_cov = read_cov(r, "twist.covariance")?;
        Ok(Self {
            header: Header { stamp, frame_id },
            child_frame_id,
            pose: PoseWithCovariance {
                pose: Pose {
                    position,
                    orientation,
                },
                covariance: pose_cov,
            },
            twist: TwistWithCovariance {
                twist,
                covariance: twist_cov,
            },
        })
    }
    fn type_description() -> TypeDescription {
        typehash::odometry_description()
    }
}
