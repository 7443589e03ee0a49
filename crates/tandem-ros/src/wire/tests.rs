//! Golden bytes derived by hand from the CDR rules (see `cdr.rs`) and the `.msg` definitions,
//! and the type hashes ROS 2 publishes for these messages.

use super::cdr::CdrError;
use super::msg::*;
use super::rmw::*;
use super::typehash;

const TWIST_HASH: &str = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a";
const ODOM_HASH: &str = "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0";

#[test]
fn type_hashes_match_ros2() {
    // Computed here from the type descriptions (REP 2011), compared with the hashes that
    // ROS 2 Jazzy's generated type support carries.
    assert_eq!(Twist::type_hash(), TWIST_HASH);
    assert_eq!(Odometry::type_hash(), ODOM_HASH);
    // One field changed changes the hash: the test can fail.
    let mut d = Twist::type_description();
    d.main.fields[0].name = "linea";
    assert_ne!(typehash::rihs01(&d), TWIST_HASH);
}

#[test]
fn type_hashes_of_the_other_messages_match_ros2() {
    // From Python rosbags 0.11.9 (`get_typestore(Stores.ROS2_JAZZY).hash_rihs01`, the
    // AckermannDrive types registered from their .msg text), an implementation independent
    // of this crate's.
    for (got, want) in [
        (
            TwistStamped::type_hash(),
            "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
        ),
        (
            PoseStamped::type_hash(),
            "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
        ),
        (
            AckermannDriveStamped::type_hash(),
            "RIHS01_48ca7612a08d3bb72744fd98b71b7cf2ea24c6ad50fa4e1aa0bbad963c90d8cf",
        ),
        (
            TfMessage::type_hash(),
            "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
        ),
        (
            JointState::type_hash(),
            "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
        ),
        (
            // Also the value in rmw_zenoh users' generated tables (e.g. the
            // `std_msgs/msg/Float64MultiArray` entry of a published Jazzy hash list).
            Float64MultiArray::type_hash(),
            "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
        ),
    ] {
        assert_eq!(got, want);
    }
}

#[test]
fn new_messages_round_trip_and_refuse_hostile_sequences() {
    let h = Header {
        stamp: Time { sec: 7, nanosec: 9 },
        frame_id: "base_link".into(),
    };
    let ts = TwistStamped {
        header: h.clone(),
        twist: Twist {
            linear: Vector3 {
                x: 0.25,
                y: 0.0,
                z: 0.0,
            },
            angular: Vector3 {
                x: 0.0,
                y: 0.0,
                z: -0.5,
            },
        },
    };
    assert_eq!(TwistStamped::from_cdr(&ts.to_cdr()).unwrap(), ts);
    // Header first: sec, nanosec, the frame id's length 10 ("base_link" and its NUL).
    assert_eq!(&ts.to_cdr()[4..16], &[7, 0, 0, 0, 9, 0, 0, 0, 10, 0, 0, 0]);
    let ps = PoseStamped {
        header: h.clone(),
        pose: Pose {
            position: Point {
                x: 1.0,
                y: -2.0,
                z: 0.0,
            },
            orientation: Quaternion::from_yaw(0.3),
        },
    };
    assert_eq!(PoseStamped::from_cdr(&ps.to_cdr()).unwrap(), ps);
    let ad = AckermannDriveStamped {
        header: h.clone(),
        drive: AckermannDrive {
            steering_angle: 0.25,
            speed: 0.5,
            ..Default::default()
        },
    };
    assert_eq!(AckermannDriveStamped::from_cdr(&ad.to_cdr()).unwrap(), ad);
    let tf = TfMessage {
        transforms: vec![TransformStamped {
            header: h.clone(),
            child_frame_id: "r1/base_link".into(),
            translation: Vector3 {
                x: 1.0,
                y: 2.0,
                z: 0.0,
            },
            rotation: Quaternion::from_yaw(1.0),
        }],
    };
    assert_eq!(TfMessage::from_cdr(&tf.to_cdr()).unwrap(), tf);
    let js = JointState {
        header: h,
        name: vec!["left_wheel_joint".into(), "right_wheel_joint".into()],
        position: vec![1.0, 2.0],
        velocity: vec![0.1, 0.2],
        effort: vec![],
    };
    assert_eq!(JointState::from_cdr(&js.to_cdr()).unwrap(), js);
    // A sequence count of 2^32 - 1: refused before any allocation.
    let e = TfMessage::from_cdr(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff]).unwrap_err();
    assert!(matches!(e, CdrError::BadSequence { .. }), "{e}");
}

#[test]
fn canonical_json_of_twist_is_the_rep_2011_text() {
    let j = typehash::canonical_json(&Twist::type_description());
    let field = |n: &str, t: u8, nested: &str| {
        format!("{{\"name\": \"{n}\", \"type\": {{\"type_id\": {t}, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"{nested}\"}}}}")
    };
    let v3 = "geometry_msgs/msg/Vector3";
    let expected = format!(
        "{{\"type_description\": {{\"type_name\": \"geometry_msgs/msg/Twist\", \"fields\": [{}, {}]}}, \
         \"referenced_type_descriptions\": [{{\"type_name\": \"{v3}\", \"fields\": [{}, {}, {}]}}]}}",
        field("linear", 1, v3),
        field("angular", 1, v3),
        field("x", 11, ""),
        field("y", 11, ""),
        field("z", 11, "")
    );
    assert_eq!(j, expected);
}

#[test]
fn twist_golden_bytes() {
    let t = Twist {
        linear: Vector3 {
            x: 1.0,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 2.0,
            z: -0.5,
        },
    };
    #[rustfmt::skip]
    let expected: [u8; 52] = [
        // Encapsulation: representation id CDR_LE = 0x0001 (big-endian in the header), options 0.
        0x00, 0x01, 0x00, 0x00,
        // linear.x = 1.0 = 0x3FF0_0000_0000_0000, little-endian; body offset 0 (aligned to 8).
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xF0, 0x3F,
        // linear.y = 0.0, linear.z = 0.0.
        0, 0, 0, 0, 0, 0, 0, 0,
        0, 0, 0, 0, 0, 0, 0, 0,
        // angular.x = 0.0.
        0, 0, 0, 0, 0, 0, 0, 0,
        // angular.y = 2.0 = 0x4000_0000_0000_0000.
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40,
        // angular.z = -0.5 = 0xBFE0_0000_0000_0000 (sign bit, exponent 1022).
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xE0, 0xBF,
    ];
    assert_eq!(t.to_cdr(), expected);
    assert_eq!(Twist::from_cdr(&expected).unwrap(), t);
    // Truncated, NaN, trailing data: refused with the field named.
    assert!(matches!(
        Twist::from_cdr(&expected[..51]),
        Err(CdrError::Truncated { .. })
    ));
    let mut nan = expected;
    nan[44..52].copy_from_slice(&f64::NAN.to_le_bytes());
    let e = Twist::from_cdr(&nan).unwrap_err().to_string();
    assert!(e.contains("twist.angular") && e.contains("finite"), "{e}");
    let mut long = expected.to_vec();
    long.extend_from_slice(&[0; 8]);
    assert!(matches!(
        Twist::from_cdr(&long),
        Err(CdrError::Trailing { .. })
    ));
}

fn odom() -> Odometry {
    let mut pc = [0.0; 36];
    pc[0] = 0.25; // var(x)
    pc[35] = 0.5; // var(yaw)
    let mut tc = [0.0; 36];
    tc[7] = -1.0; // row 1, column 1 (var(vy)), an odd value to find
    Odometry {
        header: Header {
            stamp: Time {
                sec: 0x0102_0304,
                nanosec: 5,
            },
            frame_id: "r1/odom".into(),
        },
        child_frame_id: "r1/base_link".into(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: 1.0,
                    y: 2.0,
                    z: 0.0,
                },
                orientation: Quaternion::from_yaw(0.0),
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
                    z: 1.0,
                },
            },
            covariance: tc,
        },
    }
}

#[test]
fn odometry_golden_layout() {
    let b = odom().to_cdr();
    // Body offsets (after the 4-byte header): 0 sec, 4 nanosec, 8 len("r1/odom\0") = 8,
    // 12..20 the text, 20 len("r1/base_link\0") = 13, 24..37 the text, 3 bytes of padding to
    // align the first double at 40; position 40..64, orientation 64..96, pose covariance
    // 96..384 (36 doubles, no length: a fixed array), twist 384..432, twist covariance
    // 432..720. The payload is 4 + 720 bytes.
    assert_eq!(b.len(), 724);
    let body = &b[4..];
    assert_eq!(&b[..4], &[0, 1, 0, 0]);
    assert_eq!(&body[0..8], &[4, 3, 2, 1, 5, 0, 0, 0]);
    assert_eq!(&body[8..12], &[8, 0, 0, 0]);
    assert_eq!(&body[12..20], b"r1/odom\0");
    assert_eq!(&body[20..24], &[13, 0, 0, 0]);
    assert_eq!(&body[24..37], b"r1/base_link\0");
    assert_eq!(&body[37..40], &[0, 0, 0]);
    let f = |o: usize| f64::from_le_bytes(body[o..o + 8].try_into().unwrap());
    assert_eq!((f(40), f(48), f(56)), (1.0, 2.0, 0.0));
    assert_eq!((f(64), f(72), f(80), f(88)), (0.0, 0.0, 0.0, 1.0)); // x y z w
    assert_eq!((f(96), f(96 + 35 * 8)), (0.25, 0.5));
    assert_eq!((f(384), f(384 + 40)), (0.5, 1.0)); // linear.x, angular.z
    assert_eq!(f(432 + 7 * 8), -1.0);
    assert_eq!(Odometry::from_cdr(&b).unwrap(), odom());
    // A bad frame id (no NUL) is one clear error.
    let mut bad = b.clone();
    bad[4 + 19] = b'x';
    let e = Odometry::from_cdr(&bad).unwrap_err().to_string();
    assert!(e.contains("header.frame_id"), "{e}");
}

#[test]
fn quaternion_yaw_round_trip() {
    for &yaw in &[0.0, 0.3, -2.0, 3.1, -3.1] {
        let q = Quaternion::from_yaw(yaw);
        assert!((q.yaw() - yaw).abs() < 1e-12, "{yaw}");
        assert!((q.z * q.z + q.w * q.w - 1.0).abs() < 1e-15);
    }
    // An independent route: rotating the x axis by q gives (cos yaw, sin yaw).
    let q = Quaternion::from_yaw(0.7);
    let (x, y) = (
        1.0 - 2.0 * q.z * q.z,         // R00 with qx = qy = 0
        2.0 * (q.x * q.y + q.z * q.w), // R10
    );
    assert!((x - 0.7f64.cos()).abs() < 1e-15 && (y - 0.7f64.sin()).abs() < 1e-15);
}

#[test]
fn time_from_seconds() {
    let t = Time::from_secs_f64(12.25);
    assert_eq!((t.sec, t.nanosec), (12, 250_000_000));
    assert_eq!(t.as_secs_f64(), 12.25);
    assert_eq!(Time::from_secs_f64(f64::NAN), Time::default());
}

#[test]
fn key_expressions() {
    assert_eq!(
        topic_keyexpr::<Twist>(0, "/r1/cmd_vel").unwrap(),
        format!("0/r1/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}")
    );
    assert_eq!(
        topic_keyexpr::<Odometry>(7, "/r2/odom").unwrap(),
        format!("7/r2/odom/nav_msgs::msg::dds_::Odometry_/{ODOM_HASH}")
    );
    for bad in ["r1/cmd_vel", "/r1//cmd_vel", "/1r/x", "/r 1/x", "/"] {
        assert!(topic_keyexpr::<Twist>(0, bad).is_err(), "{bad}");
    }
    assert!(check_node_name("tandem_formation").is_ok());
    assert!(check_node_name("r-1").is_err());
}

#[test]
fn liveliness_tokens() {
    let n = NodeIdentity {
        domain: 0,
        zid: "1234abcd".into(),
        node_id: 0,
        namespace: "/".into(),
        name: "r1".into(),
    };
    assert_eq!(n.node_token(), "@ros2_lv/0/1234abcd/0/0/NN/%/%/r1");
    assert_eq!(
        n.topic_token::<Odometry>(1, EntityKind::Publisher, "/r1/odom", 10)
            .unwrap(),
        format!("@ros2_lv/0/1234abcd/0/1/MP/%/%/r1/%r1%odom/nav_msgs::msg::dds_::Odometry_/{ODOM_HASH}/::,10:,:,:,,")
    );
    assert_eq!(
        n.topic_token::<Twist>(2, EntityKind::Subscription, "/r1/cmd_vel", 42)
            .unwrap(),
        format!("@ros2_lv/0/1234abcd/0/2/MS/%/%/r1/%r1%cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}/::,:,:,:,,")
    );
}

#[test]
fn attachment_golden_bytes() {
    let gid: [u8; 16] = std::array::from_fn(|i| i as u8);
    let a = Attachment {
        sequence_number: 1,
        source_timestamp: 0x0102_0304_0506_0708,
        source_gid: gid,
    };
    let b = a.encode(AttachmentFormat::Values);
    #[rustfmt::skip]
    let mut expected = vec![
        // sequence_number: i64 little-endian.
        1, 0, 0, 0, 0, 0, 0, 0,
        // source_timestamp: i64 little-endian.
        8, 7, 6, 5, 4, 3, 2, 1,
        // source_gid: a sequence, LEB128 length 16 = 0x10, then the bytes.
        0x10,
    ];
    expected.extend(0u8..16);
    assert_eq!(b, expected);
    assert_eq!(b.len(), 33);
    assert_eq!(Attachment::decode(&b).unwrap(), a);
    // The keyed layout: each value after its name (LEB128 length, UTF-8 bytes).
    let k = a.encode(AttachmentFormat::Keyed);
    assert_eq!(&k[..16], b"\x0fsequence_number");
    assert_eq!(k.len(), 33 + 16 + 17 + 11);
    assert_eq!(Attachment::decode(&k).unwrap(), a);
    assert!(Attachment::decode(&b[..32]).is_err());
    let mut wrong = b.clone();
    wrong[16] = 24;
    assert!(Attachment::decode(&wrong).is_err());
    assert!(Distro::parse("iron").is_err());
    assert_eq!(Distro::parse("Jazzy").unwrap(), Distro::Jazzy);
}

#[test]
fn distros_select_the_attachment_and_the_type_hash() {
    for d in Distro::ALL {
        assert_eq!(Distro::parse(d.name()).unwrap(), d);
    }
    assert_eq!(
        Distro::Jazzy023.attachment_format(),
        AttachmentFormat::Keyed
    );
    for d in [
        Distro::Humble,
        Distro::Jazzy,
        Distro::Kilted,
        Distro::Rolling,
    ] {
        assert_eq!(d.attachment_format(), AttachmentFormat::Values);
    }
    let e = Distro::parse("iron").unwrap_err().to_string();
    assert!(
        e.contains("humble, jazzy-0.2.3, jazzy, kilted, rolling"),
        "{e}"
    );
    // Humble: the placeholder in data keys and tokens; the others: the RIHS01 hash.
    assert_eq!(
        topic_keyexpr_for::<Twist>(Distro::Humble, 0, "/r1/cmd_vel").unwrap(),
        "0/r1/cmd_vel/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported"
    );
    assert_eq!(
        topic_keyexpr_for::<Twist>(Distro::Kilted, 3, "/r1/cmd_vel").unwrap(),
        format!("3/r1/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}")
    );
    let id = NodeIdentity {
        domain: 0,
        zid: "ab".into(),
        node_id: 0,
        namespace: "/".into(),
        name: "n".into(),
    };
    let t = id
        .topic_token_for::<Twist>(Distro::Humble, 1, EntityKind::Publisher, "/r1/cmd_vel", 10)
        .unwrap();
    assert!(
        t.ends_with(
            "/%r1%cmd_vel/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported/::,10:,:,:,,"
        ),
        "{t}"
    );
    assert!(Distro::Jazzy.stamped_commands() && !Distro::Humble.stamped_commands());
}

#[test]
fn topics_resolve_in_a_namespace_and_tokens_parse_back() {
    assert_eq!(resolve_topic("/r1", "cmd_vel").unwrap(), "/r1/cmd_vel");
    assert_eq!(resolve_topic("r1", "cmd_vel").unwrap(), "/r1/cmd_vel");
    assert_eq!(resolve_topic("/", "cmd_vel").unwrap(), "/cmd_vel");
    assert_eq!(resolve_topic("", "odom").unwrap(), "/odom");
    assert_eq!(
        resolve_topic("/r1", "/diff_drive_controller/cmd_vel").unwrap(),
        "/diff_drive_controller/cmd_vel"
    );
    assert_eq!(
        resolve_topic("/fleet/r1/", "diff_drive_controller/cmd_vel").unwrap(),
        "/fleet/r1/diff_drive_controller/cmd_vel"
    );
    for bad in ["~/cmd_vel", "a//b", "{node}/x", "1abc"] {
        assert!(resolve_topic("/r1", bad).is_err(), "{bad}");
    }
    let id = NodeIdentity {
        domain: 0,
        zid: "ab12".into(),
        node_id: 0,
        namespace: "/".into(),
        name: "sim_r1".into(),
    };
    let t = id
        .topic_token::<Odometry>(3, EntityKind::Publisher, "/r1/odom", 10)
        .unwrap();
    let g = parse_token(&t).unwrap();
    assert!(g.publisher);
    assert_eq!(g.topic, "/r1/odom");
    assert_eq!(g.type_name, "nav_msgs/msg/Odometry");
    assert_eq!(g.type_hash, ODOM_HASH);
    assert_eq!(g.node, "sim_r1");
    assert!(parse_token(&id.node_token()).is_none());
    assert!(parse_token(&t.replace("@ros2_lv", "@ros3_lv")).is_none());
    assert!(parse_token(&t.replace("/MP/", "//")).is_none());
}

#[test]
fn gid_is_xxh3_128_of_the_liveliness_key_low_half_first() {
    // Golden values from Python `xxhash` 3 (xxh3_128_intdigest, the reference C code),
    // for the empty input, a node token (61 bytes), a publisher token (186 bytes, the
    // 129..=240 path of XXH3) and 300 bytes (the long-input path).
    let z = "aabbccddeeff00112233445566778899";
    let pub_token = format!(
        "@ros2_lv/0/{z}/0/10/MP/%/%/sim_r1/%r1%odom/nav_msgs::msg::dds_::Odometry_/{ODOM_HASH}/::,7:,:,:,,"
    );
    let x300 = "x".repeat(300);
    for (text, hash) in [
        ("", 0x99aa06d3014798d86001c324468d497f_u128),
        (
            &format!("@ros2_lv/0/{z}/0/0/NN/%/%/sim_r1") as &str,
            0x2377c9189fca0a982fc7ea59f96f4eb2,
        ),
        (&pub_token, 0xb3396c4febcc83d42e1f15cbd784c5e3),
        (&x300, 0x125237ea2ad7bc7aa5d1b4607dc83554),
    ] {
        let g = gid_of(text);
        assert_eq!(
            g[..8],
            ((hash as u64).to_le_bytes()),
            "{} bytes",
            text.len()
        );
        assert_eq!(g[8..], (((hash >> 64) as u64).to_le_bytes()));
    }
    assert_eq!(pub_token.len(), 186);
}

#[test]
fn float64_multi_array_golden_bytes_and_round_trip() {
    // A flat command vector, as `ros2 topic pub .../commands std_msgs/msg/Float64MultiArray
    // "{data: [1.5, -2.0]}"` sends it: no dimensions, offset 0, two doubles aligned to 8.
    let flat = Float64MultiArray::flat(vec![1.5, -2.0]);
    let mut want = vec![0, 1, 0, 0];
    want.extend_from_slice(&[0, 0, 0, 0]); // layout.dim: 0 elements
    want.extend_from_slice(&[0, 0, 0, 0]); // layout.data_offset
    want.extend_from_slice(&[2, 0, 0, 0]); // data: 2 elements (body offset 8)
    want.extend_from_slice(&[0, 0, 0, 0]); // padding to body offset 16
    want.extend_from_slice(&1.5f64.to_le_bytes());
    want.extend_from_slice(&(-2.0f64).to_le_bytes());
    assert_eq!(flat.to_cdr(), want);
    assert_eq!(Float64MultiArray::from_cdr(&want).unwrap(), flat);

    // With one labelled dimension: the string's NUL, then padding before the u32s.
    let m = Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![MultiArrayDimension {
                label: "x".into(),
                size: 2,
                stride: 2,
            }],
            data_offset: 0,
        },
        data: vec![1.5, -2.0],
    };
    let mut want = vec![0, 1, 0, 0];
    want.extend_from_slice(&[1, 0, 0, 0]); // dim: 1 element
    want.extend_from_slice(&[2, 0, 0, 0, b'x', 0, 0, 0]); // label "x" + NUL + 2 pad
    want.extend_from_slice(&[2, 0, 0, 0, 2, 0, 0, 0]); // size, stride
    want.extend_from_slice(&[0, 0, 0, 0]); // data_offset (body offset 20)
    want.extend_from_slice(&[2, 0, 0, 0]); // data count (body offset 24)
    want.extend_from_slice(&[0, 0, 0, 0]); // padding to 32
    want.extend_from_slice(&1.5f64.to_le_bytes());
    want.extend_from_slice(&(-2.0f64).to_le_bytes());
    assert_eq!(m.to_cdr(), want);
    assert_eq!(Float64MultiArray::from_cdr(&want).unwrap(), m);

    // A NaN element is refused (a command must be finite), naming the field.
    let mut bad = Float64MultiArray::flat(vec![f64::NAN]).to_cdr();
    let e = Float64MultiArray::from_cdr(&bad).unwrap_err();
    assert!(
        matches!(e, CdrError::NotFinite { field: "data", .. }),
        "{e}"
    );
    // Truncated inside the data.
    bad.truncate(bad.len() - 1);
    assert!(Float64MultiArray::from_cdr(&bad).is_err());
}
