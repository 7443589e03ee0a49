//! RIHS01 type hashes (REP 2011): the SHA-256 of a canonical JSON text of a message's type
//! description, that is, its fields and those of every type it refers to, sorted by name.
//!
//! The JSON is `{"type_description": T, "referenced_type_descriptions": [T, ...]}` with
//! `T = {"type_name": "pkg/msg/Name", "fields": [F, ...]}` and
//! `F = {"name": ..., "type": {"type_id": N, "capacity": N, "string_capacity": N,
//! "nested_type_name": "..."}}` (the default values are not hashed), written with `", "`
//! between items and `": "` after keys, no other whitespace, keys in that order, ASCII only.

use sha2::{Digest, Sha256};

/// Field type ids of `type_description_interfaces/msg/FieldType`.
pub mod type_id {
    /// A nested message.
    pub const NESTED: u8 = 1;
    /// `int32`.
    pub const INT32: u8 = 6;
    /// `uint32`.
    pub const UINT32: u8 = 7;
    /// `float32`.
    pub const FLOAT: u8 = 10;
    /// `float64`.
    pub const DOUBLE: u8 = 11;
    /// `string` (unbounded).
    pub const STRING: u8 = 17;
    /// Added to a type id for a fixed-size array `T[N]`.
    pub const ARRAY_OFFSET: u8 = 48;
    /// Added to a type id for an unbounded sequence `T[]`.
    pub const UNBOUNDED_SEQUENCE_OFFSET: u8 = 144;
}

/// One field of a type description.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Field name.
    pub name: &'static str,
    /// Type id (see [`type_id`]).
    pub type_id: u8,
    /// Array capacity (0 when not an array).
    pub capacity: u64,
    /// Bound of a bounded string (0 otherwise).
    pub string_capacity: u64,
    /// Type name of a nested message (empty otherwise).
    pub nested_type_name: &'static str,
}

/// One type: its name and fields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IndividualType {
    /// `pkg/msg/Name`.
    pub type_name: &'static str,
    /// Fields in declaration order.
    pub fields: Vec<Field>,
}

/// A type and every type it refers to, directly or not.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeDescription {
    /// The type itself.
    pub main: IndividualType,
    /// The types it refers to (sorted by name when hashed).
    pub referenced: Vec<IndividualType>,
}

fn json_string(s: &str, out: &mut String) {
    out.push('"');
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 || (c as u32) > 0x7e => {
                let mut buf = [0u16; 2];
                for u in c.encode_utf16(&mut buf) {
                    out.push_str(&format!("\\u{u:04x}"));
                }
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

fn json_type(t: &IndividualType, out: &mut String) {
    out.push_str("{\"type_name\": ");
    json_string(t.type_name, out);
    out.push_str(", \"fields\": [");
    for (i, f) in t.fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"name\": ");
        json_string(f.name, out);
        out.push_str(&format!(
            ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": ",
            f.type_id, f.capacity, f.string_capacity
        ));
        json_string(f.nested_type_name, out);
        out.push_str("}}");
    }
    out.push_str("]}");
}

/// The canonical JSON text that is hashed.
#[must_use]
pub fn canonical_json(d: &TypeDescription) -> String {
    let mut refs: Vec<&IndividualType> = d.referenced.iter().collect();
    refs.sort_by(|a, b| a.type_name.cmp(b.type_name));
    refs.dedup_by(|a, b| a.type_name == b.type_name);
    let mut out = String::with_capacity(4096);
    out.push_str("{\"type_description\": ");
    json_type(&d.main, &mut out);
    out.push_str(", \"referenced_type_descriptions\": [");
    for (i, t) in refs.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        json_type(t, &mut out);
    }
    out.push_str("]}");
    out
}

/// `RIHS01_` and the lowercase hex SHA-256 of [`canonical_json`].
#[must_use]
pub fn rihs01(d: &TypeDescription) -> String {
    let digest = Sha256::digest(canonical_json(d).as_bytes());
    let mut s = String::from("RIHS01_");
    for b in digest {
        s.push_str(&format!("{b:02x}"));
    }
    s
}

const fn prim(name: &'static str, type_id: u8) -> Field {
    Field {
        name,
        type_id,
        capacity: 0,
        string_capacity: 0,
        nested_type_name: "",
    }
}

const fn nested(name: &'static str, type_name: &'static str) -> Field {
    Field {
        name,
        type_id: type_id::NESTED,
        capacity: 0,
        string_capacity: 0,
        nested_type_name: type_name,
    }
}

const fn covariance() -> Field {
    Field {
        name: "covariance",
        type_id: type_id::DOUBLE + type_id::ARRAY_OFFSET,
        capacity: 36,
        string_capacity: 0,
        nested_type_name: "",
    }
}

fn xyz(type_name: &'static str) -> IndividualType {
    IndividualType {
        type_name,
        fields: vec![
            prim("x", type_id::DOUBLE),
            prim("y", type_id::DOUBLE),
            prim("z", type_id::DOUBLE),
        ],
    }
}

fn twist_type() -> IndividualType {
    IndividualType {
        type_name: "geometry_msgs/msg/Twist",
        fields: vec![
            nested("linear", "geometry_msgs/msg/Vector3"),
            nested("angular", "geometry_msgs/msg/Vector3"),
        ],
    }
}

/// `geometry_msgs/msg/Twist`: `Vector3 linear`, `Vector3 angular`.
#[must_use]
pub fn twist_description() -> TypeDescription {
    TypeDescription {
        main: twist_type(),
        referenced: vec![xyz("geometry_msgs/msg/Vector3")],
    }
}

/// `nav_msgs/msg/Odometry`: `std_msgs/Header header`, `string child_frame_id`,
/// `geometry_msgs/PoseWithCovariance pose`, `geometry_msgs/TwistWithCovariance twist`.
#[must_use]
pub fn odometry_description() -> TypeDescription {
    let main = IndividualType {
        type_name: "nav_msgs/msg/Odometry",
        fields: vec![
            nested("header", "std_msgs/msg/Header"),
            prim("child_frame_id", type_id::STRING),
            nested("pose", "geometry_msgs/msg/PoseWithCovariance"),
            nested("twist", "geometry_msgs/msg/TwistWithCovariance"),
        ],
    };
    let referenced = vec![
        IndividualType {
            type_name: "builtin_interfaces/msg/Time",
            fields: vec![
                prim("sec", type_id::INT32),
                prim("nanosec", type_id::UINT32),
            ],
        },
        xyz("geometry_msgs/msg/Point"),
        IndividualType {
            type_name: "geometry_msgs/msg/Pose",
            fields: vec![
                nested("position", "geometry_msgs/msg/Point"),
                nested("orientation", "geometry_msgs/msg/Quaternion"),
            ],
        },
        IndividualType {
            type_name: "geometry_msgs/msg/PoseWithCovariance",
            fields: vec![nested("pose", "geometry_msgs/msg/Pose"), covariance()],
        },
        IndividualType {
            type_name: "geometry_msgs/msg/Quaternion",
            fields: vec![
                prim("x", type_id::DOUBLE),
                prim("y", type_id::DOUBLE),
                prim("z", type_id::DOUBLE),
                prim("w", type_id::DOUBLE),
            ],
        },
        twist_type(),
        IndividualType {
            type_name: "geometry_msgs/msg/TwistWithCovariance",
            fields: vec![nested("twist", "geometry_msgs/msg/Twist"), covariance()],
        },
        xyz("geometry_msgs/msg/Vector3"),
        IndividualType {
            type_name: "std_msgs/msg/Header",
            fields: vec![
                nested("stamp", "builtin_interfaces/msg/Time"),
                prim("frame_id", type_id::STRING),
            ],
        },
    ];
    TypeDescription { main, referenced }
}

const fn seq(name: &'static str, type_id: u8, nested_type_name: &'static str) -> Field {
    Field {
        name,
        type_id: type_id + type_id::UNBOUNDED_SEQUENCE_OFFSET,
        capacity: 0,
        string_capacity: 0,
        nested_type_name,
    }
}

fn time_type() -> IndividualType {
    IndividualType {
        type_name: "builtin_interfaces/msg/Time",
        fields: vec![
            prim("sec", type_id::INT32),
            prim("nanosec", type_id::UINT32),
        ],
    }
}

fn header_type() -> IndividualType {
    IndividualType {
        type_name: "std_msgs/msg/Header",
        fields: vec![
            nested("stamp", "builtin_interfaces/msg/Time"),
            prim("frame_id", type_id::STRING),
        ],
    }
}

fn quaternion_type() -> IndividualType {
    IndividualType {
        type_name: "geometry_msgs/msg/Quaternion",
        fields: vec![
            prim("x", type_id::DOUBLE),
            prim("y", type_id::DOUBLE),
            prim("z", type_id::DOUBLE),
            prim("w", type_id::DOUBLE),
        ],
    }
}

fn pose_type() -> IndividualType {
    IndividualType {
        type_name: "geometry_msgs/msg/Pose",
        fields: vec![
            nested("position", "geometry_msgs/msg/Point"),
            nested("orientation", "geometry_msgs/msg/Quaternion"),
        ],
    }
}

/// `geometry_msgs/msg/TwistStamped`: `std_msgs/Header header`, `Twist twist`.
#[must_use]
pub fn twist_stamped_description() -> TypeDescription {
    TypeDescription {
        main: IndividualType {
            type_name: "geometry_msgs/msg/TwistStamped",
            fields: vec![
                nested("header", "std_msgs/msg/Header"),
                nested("twist", "geometry_msgs/msg/Twist"),
            ],
        },
        referenced: vec![
            time_type(),
            twist_type(),
            xyz("geometry_msgs/msg/Vector3"),
            header_type(),
        ],
    }
}

/// `geometry_msgs/msg/PoseStamped`: `std_msgs/Header header`, `Pose pose`.
#[must_use]
pub fn pose_stamped_description() -> TypeDescription {
    TypeDescription {
        main: IndividualType {
            type_name: "geometry_msgs/msg/PoseStamped",
            fields: vec![
                nested("header", "std_msgs/msg/Header"),
                nested("pose", "geometry_msgs/msg/Pose"),
            ],
        },
        referenced: vec![
            time_type(),
            xyz("geometry_msgs/msg/Point"),
            pose_type(),
            quaternion_type(),
            header_type(),
        ],
    }
}

/// `ackermann_msgs/msg/AckermannDriveStamped`: `std_msgs/Header header`,
/// `AckermannDrive drive` (five `float32`: steering angle and its velocity, speed,
/// acceleration, jerk).
#[must_use]
pub fn ackermann_drive_stamped_description() -> TypeDescription {
    TypeDescription {
        main: IndividualType {
            type_name: "ackermann_msgs/msg/AckermannDriveStamped",
            fields: vec![
                nested("header", "std_msgs/msg/Header"),
                nested("drive", "ackermann_msgs/msg/AckermannDrive"),
            ],
        },
        referenced: vec![
            IndividualType {
                type_name: "ackermann_msgs/msg/AckermannDrive",
                fields: vec![
                    prim("steering_angle", type_id::FLOAT),
                    prim("steering_angle_velocity", type_id::FLOAT),
                    prim("speed", type_id::FLOAT),
                    prim("acceleration", type_id::FLOAT),
                    prim("jerk", type_id::FLOAT),
                ],
            },
            time_type(),
            header_type(),
        ],
    }
}

/// `tf2_msgs/msg/TFMessage`: `geometry_msgs/TransformStamped[] transforms`.
#[must_use]
pub fn tf_message_description() -> TypeDescription {
    TypeDescription {
        main: IndividualType {
            type_name: "tf2_msgs/msg/TFMessage",
            fields: vec![seq(
                "transforms",
                type_id::NESTED,
                "geometry_msgs/msg/TransformStamped",
            )],
        },
        referenced: vec![
            time_type(),
            quaternion_type(),
            IndividualType {
                type_name: "geometry_msgs/msg/Transform",
                fields: vec![
                    nested("translation", "geometry_msgs/msg/Vector3"),
                    nested("rotation", "geometry_msgs/msg/Quaternion"),
                ],
            },
            IndividualType {
                type_name: "geometry_msgs/msg/TransformStamped",
                fields: vec![
                    nested("header", "std_msgs/msg/Header"),
                    prim("child_frame_id", type_id::STRING),
                    nested("transform", "geometry_msgs/msg/Transform"),
                ],
            },
            xyz("geometry_msgs/msg/Vector3"),
            header_type(),
        ],
    }
}

/// `sensor_msgs/msg/JointState`: `std_msgs/Header header`, `string[] name`,
/// `float64[] position`, `float64[] velocity`, `float64[] effort`.
#[must_use]
pub fn joint_state_description() -> TypeDescription {
    TypeDescription {
        main: IndividualType {
            type_name: "sensor_msgs/msg/JointState",
            fields: vec![
                nested("header", "std_msgs/msg/Header"),
                seq("name", type_id::STRING, ""),
                seq("position", type_id::DOUBLE, ""),
                seq("velocity", type_id::DOUBLE, ""),
                seq("effort", type_id::DOUBLE, ""),
            ],
        },
        referenced: vec![time_type(), header_type()],
    }
}

/// `std_msgs/msg/Float64MultiArray`: `MultiArrayLayout layout`, `float64[] data`;
/// `MultiArrayLayout`: `MultiArrayDimension[] dim`, `uint32 data_offset`;
/// `MultiArrayDimension`: `string label`, `uint32 size`, `uint32 stride`.
#[must_use]
pub fn float64_multi_array_description() -> TypeDescription {
    TypeDescription {
        main: IndividualType {
            type_name: "std_msgs/msg/Float64MultiArray",
            fields: vec![
                nested("layout", "std_msgs/msg/MultiArrayLayout"),
                seq("data", type_id::DOUBLE, ""),
            ],
        },
        referenced: vec![
            IndividualType {
                type_name: "std_msgs/msg/MultiArrayDimension",
                fields: vec![
                    prim("label", type_id::STRING),
                    prim("size", type_id::UINT32),
                    prim("stride", type_id::UINT32),
                ],
            },
            IndividualType {
                type_name: "std_msgs/msg/MultiArrayLayout",
                fields: vec![
                    seq("dim", type_id::NESTED, "std_msgs/msg/MultiArrayDimension"),
                    prim("data_offset", type_id::UINT32),
                ],
            },
        ],
    }
}
