//! Two routes to the same bytes: tandem-ros's hand-written CDR encoder for Twist and
//! Odometry, and tandem-bag's generic decoder driven by the ros2msg text of those types (as
//! rosbag2 stores it in a bag). Every numeric field must read back as written.

use tandem_bag::Schema;
use tandem_ros::wire::msg::*;

const SEP: &str =
    "================================================================================\n";

fn twist_def() -> String {
    format!("Vector3  linear\nVector3  angular\n{SEP}MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n")
}

fn odometry_def() -> String {
    [
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
        "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n",
        "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n",
        "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n",
        "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n",
        "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n",
        "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n",
        "MSG: geometry_msgs/Twist\nVector3  linear\nVector3  angular\n",
        "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n",
    ]
    .join(SEP)
}

fn get(s: &Schema, path: &str, bytes: &[u8]) -> f64 {
    s.read(&s.path(path).unwrap(), bytes).unwrap().unwrap()
}

#[test]
fn generic_decoder_reads_tandem_ros_twist_bytes() {
    let t = Twist {
        linear: Vector3 {
            x: 0.25,
            y: -1.5,
            z: 3.0,
        },
        angular: Vector3 {
            x: 1e-9,
            y: 0.0,
            z: -0.75,
        },
    };
    let b = t.to_cdr();
    let s = Schema::parse("geometry_msgs/msg/Twist", &twist_def()).unwrap();
    assert_eq!(get(&s, "linear.x", &b), 0.25);
    assert_eq!(get(&s, "linear.y", &b), -1.5);
    assert_eq!(get(&s, "linear.z", &b), 3.0);
    assert_eq!(get(&s, "angular.x", &b), 1e-9);
    assert_eq!(get(&s, "angular.z", &b), -0.75);
    // One byte short of the last field.
    assert!(s
        .read(&s.path("angular.z").unwrap(), &b[..b.len() - 1])
        .is_err());
}

#[test]
fn generic_decoder_reads_tandem_ros_odometry_bytes() {
    let mut pc = [0.0; 36];
    for (i, c) in pc.iter_mut().enumerate() {
        *c = i as f64 * 0.5;
    }
    let mut tc = [0.0; 36];
    tc[35] = -2.0;
    let o = Odometry {
        header: Header {
            stamp: Time {
                sec: 1_797_000_123,
                nanosec: 999_999_999,
            },
            // Lengths 8 and 13 with their NULs: the fields after them realign to 8.
            frame_id: "r1/odom".into(),
        },
        child_frame_id: "r1/base_link".into(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: 1.0,
                    y: 2.0,
                    z: -3.0,
                },
                orientation: Quaternion::from_yaw(0.5),
            },
            covariance: pc,
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: 0.5,
                    y: 0.0,
                    z: 0.0,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 1.25,
                },
            },
            covariance: tc,
        },
    };
    let b = o.to_cdr();
    let s = Schema::parse("nav_msgs/msg/Odometry", &odometry_def()).unwrap();
    assert_eq!(get(&s, "header.stamp.sec", &b), 1_797_000_123.0);
    assert_eq!(get(&s, "header.stamp.nanosec", &b), 999_999_999.0);
    assert_eq!(get(&s, "pose.pose.position.z", &b), -3.0);
    let q = Quaternion::from_yaw(0.5);
    assert_eq!(get(&s, "pose.pose.orientation.z", &b), q.z);
    assert_eq!(get(&s, "pose.pose.orientation.w", &b), q.w);
    for i in [0, 1, 17, 35] {
        assert_eq!(
            get(&s, &format!("pose.covariance[{i}]"), &b),
            i as f64 * 0.5
        );
    }
    assert_eq!(get(&s, "twist.twist.linear.x", &b), 0.5);
    assert_eq!(get(&s, "twist.twist.angular.z", &b), 1.25);
    assert_eq!(get(&s, "twist.covariance[35]", &b), -2.0);
    // And the typed decoder agrees that these bytes are an Odometry.
    assert_eq!(Odometry::from_cdr(&b).unwrap(), o);
}

#[test]
fn generic_decoder_reads_tandem_ros_float64_multi_array_bytes() {
    // The .msg text as rosbag2 stores it for std_msgs/msg/Float64MultiArray (written here,
    // not taken from tandem-ros): the relative names resolve in std_msgs.
    let def = [
        "MultiArrayLayout layout\nfloat64[] data\n",
        "MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n",
        "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n",
    ]
    .join(SEP);
    let m = Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![MultiArrayDimension {
                label: "joints".into(),
                size: 2,
                stride: 2,
            }],
            data_offset: 0,
        },
        data: vec![3.25, -11.5],
    };
    let b = m.to_cdr();
    let s = Schema::parse("std_msgs/msg/Float64MultiArray", &def).unwrap();
    assert_eq!(get(&s, "data[0]", &b), 3.25);
    assert_eq!(get(&s, "data[1]", &b), -11.5);
    assert_eq!(get(&s, "layout.data_offset", &b), 0.0);
    // And the definition tandem-ros writes into its bags parses the same bytes alike.
    let own = Schema::parse(
        "std_msgs/msg/Float64MultiArray",
        &<Float64MultiArray as RosMessage>::msg_definition(),
    )
    .unwrap();
    assert_eq!(get(&own, "data[1]", &b), -11.5);
    let flat = Float64MultiArray::flat(vec![0.5]).to_cdr();
    assert_eq!(get(&s, "data[0]", &flat), 0.5);
}
