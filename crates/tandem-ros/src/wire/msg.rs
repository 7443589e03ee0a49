//! The ROS 2 messages tandem speaks, with their CDR encoding: commands
//! (`geometry_msgs/msg/Twist`, `geometry_msgs/msg/TwistStamped`,
//! `ackermann_msgs/msg/AckermannDriveStamped`), measurements (`nav_msgs/msg/Odometry`,
//! `geometry_msgs/msg/PoseStamped`), what RViz shows (`tf2_msgs/msg/TFMessage`,
//! `sensor_msgs/msg/JointState`), ros2_control's forward command controller's commands
//! (`std_msgs/msg/Float64MultiArray`), and the messages they are built of. Field order and types follow the `.msg` definitions of ROS 2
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
    /// The `.msg` definition with every type it refers to, as rosbag2 stores it in a bag
    /// (schema encoding `ros2msg`; comments and constants left out).
    fn msg_definition() -> String;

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

/// `.msg` texts of the types used here, for [`RosMessage::msg_definition`].
mod def {
    pub const SEP: &str =
        "================================================================================\n";
    pub const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
    pub const HEADER: &str =
        "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
    pub const VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
    pub const POINT: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
    pub const QUATERNION: &str =
        "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
    pub const POSE: &str = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n";
    pub const TWIST: &str = "MSG: geometry_msgs/Twist\nVector3  linear\nVector3  angular\n";
    pub const TRANSFORM: &str =
        "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n";
    pub const TRANSFORM_STAMPED: &str = "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n";
    pub const MULTI_ARRAY_LAYOUT: &str =
        "MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n";
    pub const MULTI_ARRAY_DIMENSION: &str =
        "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n";
    pub const ACKERMANN: &str = "MSG: ackermann_msgs/AckermannDrive\nfloat32 steering_angle\nfloat32 steering_angle_velocity\nfloat32 speed\nfloat32 acceleration\nfloat32 jerk\n";

    /// The main text, then each dependency after a separator.
    pub fn join(main: &str, deps: &[&str]) -> String {
        let mut s = main.to_string();
        for d in deps {
            s.push_str(SEP);
            s.push_str(d);
        }
        s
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
    fn msg_definition() -> String {
        def::join("Vector3  linear\nVector3  angular\n", &[def::VECTOR3])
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
    fn msg_definition() -> String {
        def::join("std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n", &[def::HEADER, def::TIME, "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n", def::POSE, def::POINT, def::QUATERNION, "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n", def::TWIST, def::VECTOR3])
    }
    fn type_description() -> TypeDescription {
        typehash::odometry_description()
    }
}

impl Header {
    fn write(&self, w: &mut CdrWriter) {
        self.stamp.write(w);
        w.string(&self.frame_id);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let stamp = Time::read(r)?;
        let frame_id = r.string("header.frame_id")?;
        Ok(Self { stamp, frame_id })
    }
}

impl Point {
    fn write(&self, w: &mut CdrWriter) {
        w.f64(self.x);
        w.f64(self.y);
        w.f64(self.z);
    }
    fn read(r: &mut CdrReader<'_>, f: &'static str) -> Result<Self, CdrError> {
        Ok(Self {
            x: r.finite_f64(f)?,
            y: r.finite_f64(f)?,
            z: r.finite_f64(f)?,
        })
    }
}

impl Quaternion {
    fn write(&self, w: &mut CdrWriter) {
        w.f64(self.x);
        w.f64(self.y);
        w.f64(self.z);
        w.f64(self.w);
    }
    fn read(r: &mut CdrReader<'_>, f: &'static str) -> Result<Self, CdrError> {
        Ok(Self {
            x: r.finite_f64(f)?,
            y: r.finite_f64(f)?,
            z: r.finite_f64(f)?,
            w: r.finite_f64(f)?,
        })
    }
}

/// `geometry_msgs/msg/TwistStamped`: a [`Twist`] with a stamp and the frame it is in
/// (`base_link` for a base controller's command).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TwistStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The twist.
    pub twist: Twist,
}

impl RosMessage for TwistStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/TwistStamped";
    const DDS_TYPE_NAME: &'static str = "geometry_msgs::msg::dds_::TwistStamped_";
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        write_twist(&self.twist, w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Self {
            header: Header::read(r)?,
            twist: read_twist(r)?,
        })
    }
    fn msg_definition() -> String {
        def::join(
            "std_msgs/Header header\nTwist twist\n",
            &[def::HEADER, def::TIME, def::TWIST, def::VECTOR3],
        )
    }
    fn type_description() -> TypeDescription {
        typehash::twist_stamped_description()
    }
}

/// `geometry_msgs/msg/PoseStamped`: a pose in `header.frame_id` (motion capture,
/// localisation).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

impl RosMessage for PoseStamped {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseStamped";
    const DDS_TYPE_NAME: &'static str = "geometry_msgs::msg::dds_::PoseStamped_";
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        self.pose.position.write(w);
        self.pose.orientation.write(w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read(r)?;
        let position = Point::read(r, "pose.position")?;
        let orientation = Quaternion::read(r, "pose.orientation")?;
        Ok(Self {
            header,
            pose: Pose {
                position,
                orientation,
            },
        })
    }
    fn msg_definition() -> String {
        def::join(
            "std_msgs/Header header\nPose pose\n",
            &[
                def::HEADER,
                def::TIME,
                def::POSE,
                def::POINT,
                def::QUATERNION,
            ],
        )
    }
    fn type_description() -> TypeDescription {
        typehash::pose_stamped_description()
    }
}

/// `ackermann_msgs/msg/AckermannDrive` (`float32` fields on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AckermannDrive {
    /// Steering angle \[rad\] (positive left).
    pub steering_angle: f64,
    /// Steering angle velocity \[rad/s\] (0: as fast as possible).
    pub steering_angle_velocity: f64,
    /// Forward speed \[m/s\] (of the rear axle).
    pub speed: f64,
    /// Acceleration \[m/s²\] (0: as fast as possible).
    pub acceleration: f64,
    /// Jerk \[m/s³\] (0: as fast as possible).
    pub jerk: f64,
}

/// `ackermann_msgs/msg/AckermannDriveStamped`: a car-like robot's command.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AckermannDriveStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The command.
    pub drive: AckermannDrive,
}

impl RosMessage for AckermannDriveStamped {
    const TYPE_NAME: &'static str = "ackermann_msgs/msg/AckermannDriveStamped";
    const DDS_TYPE_NAME: &'static str = "ackermann_msgs::msg::dds_::AckermannDriveStamped_";
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        let d = &self.drive;
        for v in [
            d.steering_angle,
            d.steering_angle_velocity,
            d.speed,
            d.acceleration,
            d.jerk,
        ] {
            // Narrowed to the wire's float32 (a command's precision is far coarser).
            w.f32(v as f32);
        }
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read(r)?;
        let f = "drive";
        Ok(Self {
            header,
            drive: AckermannDrive {
                steering_angle: r.finite_f32(f)?,
                steering_angle_velocity: r.finite_f32(f)?,
                speed: r.finite_f32(f)?,
                acceleration: r.finite_f32(f)?,
                jerk: r.finite_f32(f)?,
            },
        })
    }
    fn msg_definition() -> String {
        def::join(
            "std_msgs/Header header\nAckermannDrive drive\n",
            &[def::HEADER, def::TIME, def::ACKERMANN],
        )
    }
    fn type_description() -> TypeDescription {
        typehash::ackermann_drive_stamped_description()
    }
}

/// `geometry_msgs/msg/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// Translation \[m\].
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `tf2_msgs/msg/TFMessage`: the transforms published on `/tf`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

impl RosMessage for TfMessage {
    const TYPE_NAME: &'static str = "tf2_msgs/msg/TFMessage";
    const DDS_TYPE_NAME: &'static str = "tf2_msgs::msg::dds_::TFMessage_";
    fn write(&self, w: &mut CdrWriter) {
        w.seq_len(self.transforms.len());
        for t in &self.transforms {
            t.header.write(w);
            w.string(&t.child_frame_id);
            t.translation.write(w);
            t.rotation.write(w);
        }
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let n = r.seq_len("transforms")?;
        let mut transforms = Vec::with_capacity(n.min(64));
        for _ in 0..n {
            let header = Header::read(r)?;
            let child_frame_id = r.string("child_frame_id")?;
            let translation = Vector3::read(r, "transform.translation")?;
            let rotation = Quaternion::read(r, "transform.rotation")?;
            transforms.push(TransformStamped {
                header,
                child_frame_id,
                translation,
                rotation,
            });
        }
        Ok(Self { transforms })
    }
    fn msg_definition() -> String {
        def::join(
            "geometry_msgs/TransformStamped[] transforms\n",
            &[
                def::TRANSFORM_STAMPED,
                def::HEADER,
                def::TIME,
                def::TRANSFORM,
                def::VECTOR3,
                def::QUATERNION,
            ],
        )
    }
    fn type_description() -> TypeDescription {
        typehash::tf_message_description()
    }
}

/// `sensor_msgs/msg/JointState`: joint names with positions \[rad\], velocities \[rad/s\]
/// and efforts (each list empty or as long as the names).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions \[rad\].
    pub position: Vec<f64>,
    /// Velocities \[rad/s\].
    pub velocity: Vec<f64>,
    /// Efforts (empty here).
    pub effort: Vec<f64>,
}

fn write_f64s(v: &[f64], w: &mut CdrWriter) {
    w.seq_len(v.len());
    for x in v {
        w.f64(*x);
    }
}

fn read_f64s(r: &mut CdrReader<'_>, field: &'static str) -> Result<Vec<f64>, CdrError> {
    let n = r.seq_len(field)?;
    let mut v = Vec::with_capacity(n.min(64));
    for _ in 0..n {
        v.push(r.finite_f64(field)?);
    }
    Ok(v)
}

impl RosMessage for JointState {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/JointState";
    const DDS_TYPE_NAME: &'static str = "sensor_msgs::msg::dds_::JointState_";
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.seq_len(self.name.len());
        for n in &self.name {
            w.string(n);
        }
        write_f64s(&self.position, w);
        write_f64s(&self.velocity, w);
        write_f64s(&self.effort, w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read(r)?;
        let n = r.seq_len("name")?;
        let mut name = Vec::with_capacity(n.min(64));
        for _ in 0..n {
            name.push(r.string("name")?);
        }
        Ok(Self {
            header,
            name,
            position: read_f64s(r, "position")?,
            velocity: read_f64s(r, "velocity")?,
            effort: read_f64s(r, "effort")?,
        })
    }
    fn msg_definition() -> String {
        def::join("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n", &[def::HEADER, def::TIME])
    }
    fn type_description() -> TypeDescription {
        typehash::joint_state_description()
    }
}

/// `std_msgs/msg/MultiArrayDimension`: one dimension of a multi-array's layout.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MultiArrayDimension {
    /// Label of the dimension (ros2_control leaves it empty).
    pub label: String,
    /// Number of elements along it.
    pub size: u32,
    /// Stride of the dimension (elements).
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`: the dimensions and the offset of the first element.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MultiArrayLayout {
    /// Dimensions, outermost first (ros2_control's controllers send none).
    pub dim: Vec<MultiArrayDimension>,
    /// Elements of padding before the data.
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`: what ros2_control's `forward_command_controller`
/// (and `JointGroupEffortController`-style controllers) take on `~/commands`, one element
/// per joint in the controller's joint order (here: motor voltages \[V\]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Float64MultiArray {
    /// Layout (empty for a flat command vector).
    pub layout: MultiArrayLayout,
    /// The elements (finite when decoded).
    pub data: Vec<f64>,
}

impl Float64MultiArray {
    /// A flat vector: no dimensions, offset 0.
    #[must_use]
    pub fn flat(data: Vec<f64>) -> Self {
        Self {
            layout: MultiArrayLayout::default(),
            data,
        }
    }
}

impl RosMessage for Float64MultiArray {
    const TYPE_NAME: &'static str = "std_msgs/msg/Float64MultiArray";
    const DDS_TYPE_NAME: &'static str = "std_msgs::msg::dds_::Float64MultiArray_";
    fn write(&self, w: &mut CdrWriter) {
        w.seq_len(self.layout.dim.len());
        for d in &self.layout.dim {
            w.string(&d.label);
            w.u32(d.size);
            w.u32(d.stride);
        }
        w.u32(self.layout.data_offset);
        write_f64s(&self.data, w);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let n = r.seq_len("layout.dim")?;
        let mut dim = Vec::with_capacity(n.min(8));
        for _ in 0..n {
            dim.push(MultiArrayDimension {
                label: r.string("layout.dim.label")?,
                size: r.u32("layout.dim.size")?,
                stride: r.u32("layout.dim.stride")?,
            });
        }
        let data_offset = r.u32("layout.data_offset")?;
        Ok(Self {
            layout: MultiArrayLayout { dim, data_offset },
            data: read_f64s(r, "data")?,
        })
    }
    fn msg_definition() -> String {
        def::join(
            "std_msgs/MultiArrayLayout layout\nfloat64[] data\n",
            &[def::MULTI_ARRAY_LAYOUT, def::MULTI_ARRAY_DIMENSION],
        )
    }
    fn type_description() -> TypeDescription {
        typehash::float64_multi_array_description()
    }
}
