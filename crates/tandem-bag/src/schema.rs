//! ROS 2 message definitions in the `ros2msg` schema encoding, and field paths into them.
//!
//! The MCAP ROS 2 profile (<https://mcap.dev/spec/registry#ros2msg>) stores, for each
//! channel, the `.msg` text of its type followed by the `.msg` text of every type it uses,
//! each dependency after a line of `=` characters and a `MSG: pkg/Name` line. The `.msg`
//! format (<https://docs.ros.org/en/rolling/Concepts/Basic/About-Interfaces.html>) has one
//! field per line, `type name [default]`, or a constant, `type NAME=value`; `#` starts a
//! comment. Types are the primitives, nested messages (`pkg/Name`, a bare `Name` from the
//! same package, `Header` for `std_msgs/Header`), and arrays of either: fixed `T[N]`,
//! bounded `T[<=N]` and unbounded `T[]` sequences. Constants and default values are not on
//! the wire and are skipped.

use std::collections::BTreeMap;
use std::fmt;

use crate::BagError;

/// Deepest nesting of message types accepted (a type that contains itself is refused).
pub const MAX_DEPTH: usize = 32;
/// Most field paths quoted in an error that lists the numeric fields of a type.
pub const MAX_LISTED: usize = 48;

/// A primitive type of the `.msg` format (IDL mapping of ROS 2 design article
/// "Interface definition": `byte` is an octet, `char` an uint8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prim {
    /// `bool`: one byte, 0 or 1.
    Bool,
    /// `byte` (octet) and `char` (uint8 in ROS 2), `uint8`.
    U8,
    /// `int8`.
    I8,
    /// `int16`.
    I16,
    /// `uint16`.
    U16,
    /// `int32`.
    I32,
    /// `uint32`.
    U32,
    /// `int64`.
    I64,
    /// `uint64`.
    U64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
    /// `string` and `string<=N`: CDR u32 length including the NUL, then the bytes.
    Str,
    /// `wstring` and `wstring<=N`: not decoded (its CDR character width differs between
    /// middleware versions); a path that has to step over one is refused.
    WStr,
}

impl Prim {
    fn parse(t: &str) -> Option<Self> {
        Some(match t {
            "bool" => Self::Bool,
            "byte" | "char" | "uint8" => Self::U8,
            "int8" => Self::I8,
            "int16" => Self::I16,
            "uint16" => Self::U16,
            "int32" => Self::I32,
            "uint32" => Self::U32,
            "int64" => Self::I64,
            "uint64" => Self::U64,
            "float32" => Self::F32,
            "float64" => Self::F64,
            _ if t == "string" || bounded(t, "string") => Self::Str,
            _ if t == "wstring" || bounded(t, "wstring") => Self::WStr,
            _ => return None,
        })
    }

    /// Size and CDR alignment in bytes, for the fixed-size primitives.
    #[must_use]
    pub fn size(self) -> Option<usize> {
        Some(match self {
            Self::Bool | Self::U8 | Self::I8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 => 8,
            Self::Str | Self::WStr => return None,
        })
    }

    /// Whether a value of this type reads as a number (`bool` as 0 or 1).
    #[must_use]
    pub fn is_numeric(self) -> bool {
        self.size().is_some()
    }
}

fn bounded(t: &str, base: &str) -> bool {
    t.strip_prefix(base)
        .and_then(|r| r.strip_prefix("<="))
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

/// The element type of a field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Base {
    /// A primitive.
    Prim(Prim),
    /// A nested message, by index into [`Schema::types`].
    Msg(usize),
}

/// How many elements a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Shape {
    /// One value.
    One,
    /// A fixed array `T[N]`: N elements, no length on the wire.
    Fixed(usize),
    /// A sequence `T[]` or `T[<=N]`: a CDR u32 element count, then the elements.
    Seq,
}

/// One field of a message type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Field {
    /// Field name.
    pub(crate) name: String,
    /// Element type.
    pub(crate) base: Base,
    /// Single value, fixed array or sequence.
    pub(crate) shape: Shape,
}

/// One message type: its full name and fields in wire order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct MsgType {
    /// `pkg/msg/Name`.
    pub(crate) name: String,
    /// Fields in declaration (= CDR) order. A type with no field has the one `uint8`
    /// placeholder that the ROS 2 IDL generator adds (`structure_needs_at_least_one_member`).
    pub(crate) fields: Vec<Field>,
    /// Fewest bytes a value of this type takes on the wire (at least 1): bounds the element
    /// count of a sequence by the bytes left before any loop.
    pub(crate) min_bytes: usize,
}

/// A parsed `ros2msg` schema: the top-level type and every type it uses, resolved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    /// All types; index 0 is the top-level type.
    pub(crate) types: Vec<MsgType>,
}

/// A field path resolved against a [`Schema`]: the steps from the top-level type to one
/// numeric primitive, ready to read from CDR with [`Schema::read`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldPath {
    /// The path as written, `velocity[1]`.
    text: String,
    /// One step per segment: (field index in its type, element index for arrays).
    pub(crate) steps: Vec<(usize, Option<usize>)>,
    /// The primitive read at the end.
    prim: Prim,
    /// The schema's top-level type, to refuse a path used with another schema.
    pub(crate) type_name: String,
}

impl FieldPath {
    /// The path as written, `velocity[1]`.
    #[must_use]
    pub fn text(&self) -> &str {
        &self.text
    }
    /// The numeric primitive it ends on.
    #[must_use]
    pub fn prim(&self) -> Prim {
        self.prim
    }
}

/// Normalise a type name to `pkg/msg/Name`; a bare `Name` is in `pkg`.
fn full_name(t: &str, pkg: &str) -> Result<String, String> {
    if t == "Header" {
        return Ok("std_msgs/msg/Header".into());
    }
    let ok = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_');
    let parts: Vec<&str> = t.split('/').collect();
    let (p, n) = match parts.as_slice() {
        [n] => (pkg, *n),
        [p, n] => (*p, *n),
        [p, "msg", n] => (*p, *n),
        _ => return Err(format!("cannot read the type name '{}'", clip(t))),
    };
    if !ok(p) || !ok(n) {
        return Err(format!("cannot read the type name '{}'", clip(t)));
    }
    Ok(format!("{p}/msg/{n}"))
}

/// User text quoted in errors, at most 64 characters.
pub(crate) fn clip(s: &str) -> String {
    const N: usize = 64;
    if s.chars().count() <= N {
        s.to_string()
    } else {
        format!("{}...", s.chars().take(N).collect::<String>())
    }
}

/// A field before type resolution.
struct RawField {
    name: String,
    ty: String,
    shape: Shape,
}

/// Parse the fields of one `.msg` block: skip comments, blank lines and constants; keep
/// `type name` (a default value after the name is skipped).
fn parse_block(text: &str) -> Result<Vec<RawField>, String> {
    let mut out = Vec::new();
    for raw in text.lines() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut it = line.split_whitespace();
        let (Some(ty), Some(name)) = (it.next(), it.next()) else {
            return Err(format!("cannot read the line '{}'", clip(line)));
        };
        // A constant: `int32 FOO=1`, `int32 FOO =1`, `int32 FOO = 1`.
        if name.contains('=') || it.next().is_some_and(|s| s.starts_with('=')) {
            continue;
        }
        if !name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_') {
            return Err(format!("cannot read the field name in '{}'", clip(line)));
        }
        let (base, shape) = match ty.split_once('[') {
            Some((base, rest)) => {
                let inner = rest
                    .strip_suffix(']')
                    .ok_or_else(|| format!("cannot read the array type '{}'", clip(ty)))?;
                let shape = if inner.is_empty() {
                    Shape::Seq
                } else if let Some(b) = inner.strip_prefix("<=") {
                    b.parse::<u64>()
                        .map_err(|_| format!("bad sequence bound in '{}'", clip(ty)))?;
                    Shape::Seq
                } else {
                    match inner.parse::<usize>() {
                        Ok(n) if n > 0 => Shape::Fixed(n),
                        _ => return Err(format!("bad array size in '{}'", clip(ty))),
                    }
                };
                (base, shape)
            }
            None => (ty, Shape::One),
        };
        out.push(RawField {
            name: name.to_string(),
            ty: base.to_string(),
            shape,
        });
    }
    Ok(out)
}

/// Whether a line separates two definitions: `=` characters only (80 in practice).
fn is_separator(line: &str) -> bool {
    let l = line.trim();
    l.len() >= 3 && l.bytes().all(|b| b == b'=')
}

impl Schema {
    /// Parse a `ros2msg` schema whose top-level type is `type_name` (`pkg/msg/Name` or
    /// `pkg/Name`), resolving every nested type it names against the definitions that follow
    /// it. Refused: a type used but not defined, nesting deeper than [`MAX_DEPTH`] (a type
    /// that contains itself), lines that are not fields, constants, comments or blank.
    pub fn parse(type_name: &str, text: &str) -> Result<Self, BagError> {
        Self::parse_inner(type_name, text).map_err(|why| BagError::Schema {
            topic: String::new(),
            type_name: clip(type_name),
            why,
        })
    }

    fn parse_inner(type_name: &str, text: &str) -> Result<Self, String> {
        let main = full_name(type_name, "")?;
        // Split into blocks: (full name, text).
        let mut blocks: Vec<(String, String)> = vec![(main.clone(), String::new())];
        let mut expect_header = false;
        for line in text.lines() {
            if is_separator(line) {
                expect_header = true;
                continue;
            }
            if expect_header {
                if line.trim().is_empty() {
                    continue;
                }
                let name = line
                    .trim()
                    .strip_prefix("MSG:")
                    .ok_or_else(|| {
                        format!(
                            "a definition after a '====' line does not start with 'MSG: pkg/Name': '{}'",
                            clip(line)
                        )
                    })?
                    .trim();
                blocks.push((full_name(name, "")?, String::new()));
                expect_header = false;
                continue;
            }
            if let Some(b) = blocks.last_mut() {
                b.1.push_str(line);
                b.1.push('\n');
            }
        }
        let mut raw: BTreeMap<String, Vec<RawField>> = BTreeMap::new();
        for (name, body) in &blocks {
            let fields = parse_block(body).map_err(|e| format!("{name}: {e}"))?;
            // The first definition of a name wins (writers do not repeat them).
            raw.entry(name.clone()).or_insert(fields);
        }
        // Resolve from the top-level type, depth-first, giving each type an index.
        let mut schema = Schema { types: Vec::new() };
        let mut index: BTreeMap<String, usize> = BTreeMap::new();
        schema.resolve(&main, &raw, &mut index, &mut Vec::new())?;
        Ok(schema)
    }

    fn resolve(
        &mut self,
        name: &str,
        raw: &BTreeMap<String, Vec<RawField>>,
        index: &mut BTreeMap<String, usize>,
        stack: &mut Vec<String>,
    ) -> Result<usize, String> {
        if let Some(&i) = index.get(name) {
            return Ok(i);
        }
        if stack.iter().any(|s| s == name) {
            return Err(format!("{name} contains itself"));
        }
        if stack.len() >= MAX_DEPTH {
            return Err(format!("types nested deeper than {MAX_DEPTH}"));
        }
        let fields = raw.get(name).ok_or_else(|| match stack.last() {
            Some(user) => format!("type {name} (used in {user}) is not defined in the schema"),
            None => format!("type {name} is not defined in the schema"),
        })?;
        let pkg = name.split('/').next().unwrap_or("");
        // Reserve this type's slot before its children's, so the top-level type is index 0.
        let i = self.types.len();
        self.types.push(MsgType {
            name: name.to_string(),
            fields: Vec::new(),
            min_bytes: 1,
        });
        index.insert(name.to_string(), i);
        stack.push(name.to_string());
        let mut out = Vec::with_capacity(fields.len().max(1));
        for f in fields {
            let base = match Prim::parse(&f.ty) {
                Some(p) => Base::Prim(p),
                None => {
                    let full = full_name(&f.ty, pkg)?;
                    if stack.contains(&full) {
                        return Err(format!("{full} contains itself"));
                    }
                    Base::Msg(self.resolve(&full, raw, index, stack)?)
                }
            };
            out.push(Field {
                name: f.name.clone(),
                base,
                shape: f.shape,
            });
        }
        stack.pop();
        if out.is_empty() {
            out.push(Field {
                name: "structure_needs_at_least_one_member".into(),
                base: Base::Prim(Prim::U8),
                shape: Shape::One,
            });
        }
        // Children are complete (a cycle was refused above), so their sizes are known.
        let min: usize = out
            .iter()
            .map(|f| {
                let one = match f.base {
                    Base::Prim(p) => p.size().unwrap_or(4),
                    Base::Msg(j) => self.types[j].min_bytes,
                };
                match f.shape {
                    Shape::One => one,
                    Shape::Fixed(n) => n.saturating_mul(one),
                    Shape::Seq => 4,
                }
            })
            .fold(0usize, usize::saturating_add);
        self.types[i].fields = out;
        self.types[i].min_bytes = min.max(1);
        Ok(i)
    }

    /// The top-level type's name, `pkg/msg/Name`.
    #[must_use]
    pub fn name(&self) -> &str {
        self.types.first().map_or("", |t| t.name.as_str())
    }

    /// Resolve a field path such as `data`, `velocity[1]`, `twist.twist.linear.x` or
    /// `header.stamp.sec`: dot-separated field names, an `[i]` index after each array field.
    /// The path must end on a numeric primitive (integers, floats, `bool`). A fixed array's
    /// index is checked here; a sequence's against each message.
    pub fn path(&self, text: &str) -> Result<FieldPath, BagError> {
        let mut ty = 0usize;
        let mut steps = Vec::new();
        let segs: Vec<&str> = text.split('.').collect();
        let no_field = |why: String| BagError::NoField {
            topic: String::new(),
            field: clip(text),
            type_name: self.name().to_string(),
            why,
            known: self.numeric_paths(),
        };
        for (k, seg) in segs.iter().enumerate() {
            let (name, idx) = match seg.split_once('[') {
                Some((n, rest)) => {
                    let i = rest
                        .strip_suffix(']')
                        .and_then(|s| s.parse::<usize>().ok())
                        .ok_or_else(|| no_field(format!("cannot read the index in '{seg}'")))?;
                    (n, Some(i))
                }
                None => (*seg, None),
            };
            let t = &self.types[ty];
            let Some(fi) = t.fields.iter().position(|f| f.name == name) else {
                return Err(no_field(format!(
                    "{} has no field '{}'",
                    t.name,
                    clip(name)
                )));
            };
            let f = &t.fields[fi];
            match (f.shape, idx) {
                (Shape::One, Some(_)) => {
                    return Err(no_field(format!("{name} is not an array")));
                }
                (Shape::Fixed(_) | Shape::Seq, None) => {
                    return Err(no_field(format!(
                        "{name} is an array: give an element, e.g. {name}[0]"
                    )));
                }
                (Shape::Fixed(n), Some(i)) if i >= n => {
                    return Err(no_field(format!("{name} has {n} elements")));
                }
                _ => {}
            }
            steps.push((fi, idx));
            let last = k + 1 == segs.len();
            match (&f.base, last) {
                (Base::Prim(p), true) if p.is_numeric() => {
                    return Ok(FieldPath {
                        text: text.to_string(),
                        steps,
                        prim: *p,
                        type_name: self.name().to_string(),
                    });
                }
                (Base::Prim(_), true) => {
                    return Err(no_field(format!("{name} is a string, not a number")));
                }
                (Base::Prim(_), false) => {
                    return Err(no_field(format!("{name} is a primitive with no fields")));
                }
                (Base::Msg(j), false) => ty = *j,
                (Base::Msg(j), true) => {
                    return Err(no_field(format!(
                        "{name} is a {}, not a number",
                        self.types[*j].name
                    )));
                }
            }
        }
        Err(no_field("empty field path".into()))
    }

    /// The numeric field paths of the top-level type, as accepted by [`Schema::path`], with
    /// `[i]` for a sequence and `[0..N-1]` for a fixed array; at most [`MAX_LISTED`].
    #[must_use]
    pub fn numeric_paths(&self) -> Vec<String> {
        let mut out = Vec::new();
        self.collect(0, "", &mut out, 0);
        if out.len() > MAX_LISTED {
            let more = out.len() - MAX_LISTED;
            out.truncate(MAX_LISTED);
            out.push(format!("... ({more} more)"));
        }
        out
    }

    fn collect(&self, ty: usize, prefix: &str, out: &mut Vec<String>, depth: usize) {
        if depth > MAX_DEPTH || out.len() > MAX_LISTED {
            return;
        }
        for f in &self.types[ty].fields {
            let idx = match f.shape {
                Shape::One => String::new(),
                Shape::Fixed(n) => format!("[0..{}]", n.saturating_sub(1)),
                Shape::Seq => "[i]".into(),
            };
            let path = format!("{prefix}{}{idx}", f.name);
            match f.base {
                Base::Prim(p) if p.is_numeric() => out.push(path),
                Base::Prim(_) => {}
                Base::Msg(j) => self.collect(j, &format!("{path}."), out, depth + 1),
            }
        }
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// sensor_msgs/msg/JointState as rosbag2 and mcap-ros2-support store it (the .msg texts
    /// of ROS 2 Jazzy, comments shortened).
    pub(crate) const JOINT_STATE: &str = "# This is a message that holds data to describe the state of a set of torque controlled joints.\n\
std_msgs/Header header\n\
\n\
string[] name\n\
float64[] position\n\
float64[] velocity\n\
float64[] effort\n\
\n\
================================================================================\n\
MSG: std_msgs/Header\n\
# Standard metadata for higher-level stamped data types.\n\
builtin_interfaces/Time stamp\n\
string frame_id\n\
\n\
================================================================================\n\
MSG: builtin_interfaces/Time\n\
# This message communicates ROS Time defined here:\n\
int32 sec\n\
uint32 nanosec\n";

    #[test]
    fn joint_state_resolves_with_header_and_time() {
        let s = Schema::parse("sensor_msgs/msg/JointState", JOINT_STATE).unwrap();
        assert_eq!(s.name(), "sensor_msgs/msg/JointState");
        assert_eq!(s.types.len(), 3);
        assert_eq!(s.types[0].fields.len(), 5);
        assert_eq!(s.types[0].fields[2].shape, Shape::Seq);
        let p = s.path("velocity[1]").unwrap();
        assert_eq!(p.steps, vec![(3, Some(1))]);
        assert_eq!(p.prim(), Prim::F64);
        let p = s.path("header.stamp.nanosec").unwrap();
        assert_eq!(p.steps, vec![(0, None), (0, None), (1, None)]);
        assert_eq!(p.prim(), Prim::U32);
        assert_eq!(
            s.numeric_paths(),
            [
                "header.stamp.sec",
                "header.stamp.nanosec",
                "position[i]",
                "velocity[i]",
                "effort[i]"
            ]
        );
    }

    #[test]
    fn constants_defaults_bounds_and_comments() {
        let s = Schema::parse(
            "a/msg/B",
            "# comment\nint32 FOO=3\nint32 BAR = 4\nstring S=\"x # y\"\nstring<=8 name \"dflt\"\n\
             float64[<=4] w\nuint8[3] rgb [1, 2, 3]\nbyte b\nchar c\nbool ok true\nwstring ws\n",
        )
        .unwrap();
        let f = &s.types[0].fields;
        assert_eq!(f.len(), 7, "{f:?}");
        assert_eq!(f[0].base, Base::Prim(Prim::Str));
        assert_eq!(f[1].shape, Shape::Seq);
        assert_eq!(f[2].shape, Shape::Fixed(3));
        assert_eq!(f[3].base, Base::Prim(Prim::U8));
        assert_eq!(f[4].base, Base::Prim(Prim::U8));
        assert_eq!(f[6].base, Base::Prim(Prim::WStr));
        assert!(s.path("rgb[2]").is_ok());
        for bad in [
            "rgb[3]", "rgb", "name", "w", "b[0]", "nope", "b.x", "rgb[x]", "",
        ] {
            assert!(
                matches!(s.path(bad), Err(BagError::NoField { .. })),
                "{bad}"
            );
        }
    }

    #[test]
    fn bare_names_header_and_empty_types() {
        let s = Schema::parse(
            "geometry_msgs/Twist",
            "Vector3 linear\nVector3 angular\nHeader h\nstd_msgs/Empty e\n\
             ===\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n\
             ===\nMSG: std_msgs/msg/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
             ===\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\
             ===\nMSG: std_msgs/Empty\n",
        )
        .unwrap();
        assert_eq!(s.name(), "geometry_msgs/msg/Twist");
        assert!(s.path("angular.z").is_ok());
        assert!(s.path("h.stamp.sec").is_ok());
        let e = s.path("e.structure_needs_at_least_one_member").unwrap();
        assert_eq!(e.prim(), Prim::U8);
    }

    #[test]
    fn undefined_recursive_and_malformed_schemas_are_refused() {
        for (name, text) in [
            ("a/msg/B", "Missing m\n"),
            ("a/msg/B", "B self\n"),
            ("a/msg/B", "C c\n===\nMSG: a/C\nB b\n"),
            ("a/msg/B", "float64\n"),
            ("a/msg/B", "float64[x] a\n"),
            ("a/msg/B", "float64[3 a\n"),
            ("a/msg/B", "float64[0] a\n"),
            ("a/msg/B", "int32 x\n====\nnot a header\n"),
            ("bad name", "int32 x\n"),
            ("a/msg/B", "a-b/C c\n"),
        ] {
            let e = Schema::parse(name, text).unwrap_err();
            assert!(matches!(e, BagError::Schema { .. }), "{text}: {e}");
            assert!(!e.to_string().contains('\n'));
        }
    }

    #[test]
    fn the_field_list_is_capped() {
        let s = Schema::parse("a/msg/B", "float64 x\n").unwrap();
        assert_eq!(s.numeric_paths(), ["x"]);
        let text: String = (0..100).map(|i| format!("float64 x{i}\n")).collect();
        let s = Schema::parse("a/msg/B", &text).unwrap();
        let l = s.numeric_paths();
        assert_eq!(l.len(), MAX_LISTED + 1);
        assert_eq!(l[MAX_LISTED], "... (52 more)");
    }
}
