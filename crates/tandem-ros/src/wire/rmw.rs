//! What `rmw_zenoh_cpp` puts around a CDR payload: the data key expression, the attachment
//! of each sample, and the liveliness tokens of the graph (`ros2 node list`,
//! `ros2 topic list` read them).
//!
//! **Distribution.** tandem targets ROS 2 **Jazzy** (rmw_zenoh_cpp 0.2, on zenoh 1.x),
//! which is also what Kilted and Rolling put on the wire for topics. The one difference
//! known across rmw_zenoh releases is the attachment: early zenoh-1.0 builds wrote each value
//! after its name (`"sequence_number"`, `"source_timestamp"`, `"source_gid"`); released
//! Jazzy, Kilted and Rolling write the three values alone. [`AttachmentFormat`] selects
//! which one is written; both are read.

use thiserror::Error;

use super::msg::RosMessage;

/// Bytes of a GID (`RMW_GID_STORAGE_SIZE` in Jazzy and later).
pub const GID_SIZE: usize = 16;

/// A ROS 2 distribution's wire details.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Distro {
    /// Jazzy Jalisco (2024), rmw_zenoh_cpp 0.2.x: the default.
    #[default]
    Jazzy,
    /// Kilted Kaiju (2025), where rmw_zenoh is tier 1: the same wire format as Jazzy.
    Kilted,
    /// Rolling: as Kilted at the time of writing.
    Rolling,
}

impl Distro {
    /// Parse `jazzy`, `kilted` or `rolling`.
    pub fn parse(s: &str) -> Result<Self, RmwError> {
        match s.to_ascii_lowercase().as_str() {
            "jazzy" => Ok(Self::Jazzy),
            "kilted" => Ok(Self::Kilted),
            "rolling" => Ok(Self::Rolling),
            _ => Err(RmwError::Distro(s.to_string())),
        }
    }

    /// The attachment layout this distribution writes.
    #[must_use]
    pub fn attachment_format(self) -> AttachmentFormat {
        AttachmentFormat::Values
    }
}

/// Layout of the attachment, in the zenoh-ext serialization format (little-endian
/// integers, LEB128 lengths before strings and byte sequences).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AttachmentFormat {
    /// `i64 sequence_number`, `i64 source_timestamp`, `[u8; 16] source_gid` (written as a
    /// sequence: a length byte 0x10 then the 16 bytes), 33 bytes in all (released Jazzy and
    /// later).
    #[default]
    Values,
    /// The same values, each after its name as a zenoh-ext string (early zenoh-1.0 builds).
    Keyed,
}

/// Why a name, token or attachment is not valid.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum RmwError {
    /// An unknown distribution.
    #[error("unknown ROS 2 distribution '{0}' (accepted: jazzy, kilted, rolling)")]
    Distro(String),
    /// A topic or node name that ROS 2 does not accept.
    #[error("bad {what} '{name}': {why}")]
    Name {
        /// Topic, node or namespace.
        what: &'static str,
        /// The name.
        name: String,
        /// The rule broken.
        why: &'static str,
    },
    /// An attachment that does not decode.
    #[error("bad rmw_zenoh attachment ({len} bytes): {why}")]
    Attachment {
        /// Its size.
        len: usize,
        /// What is wrong.
        why: &'static str,
    },
}

/// Check a ROS 2 name component (node name, or a topic's component): `[A-Za-z_][A-Za-z0-9_]*`.
fn check_token(what: &'static str, name: &str, token: &str) -> Result<(), RmwError> {
    let bad = |why| RmwError::Name {
        what,
        name: name.to_string(),
        why,
    };
    let mut chars = token.chars();
    match chars.next() {
        None => return Err(bad("empty component (accepted: [A-Za-z_][A-Za-z0-9_]*)")),
        Some(c) if !(c.is_ascii_alphabetic() || c == '_') => {
            return Err(bad(
                "a component must start with a letter or '_' (accepted: [A-Za-z_][A-Za-z0-9_]*)",
            ))
        }
        _ => {}
    }
    if chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
        Ok(())
    } else {
        Err(bad(
            "only letters, digits and '_' are accepted in a component",
        ))
    }
}

/// Check a node name: one component, `[A-Za-z_][A-Za-z0-9_]*`.
pub fn check_node_name(name: &str) -> Result<(), RmwError> {
    check_token("node name", name, name)
}

/// A fully qualified topic name (`/r1/cmd_vel`): a leading `/`, then components separated
/// by single `/`.
pub fn check_topic(name: &str) -> Result<(), RmwError> {
    let rest = name.strip_prefix('/').ok_or(RmwError::Name {
        what: "topic",
        name: name.to_string(),
        why: "must be fully qualified, starting with '/'",
    })?;
    for part in rest.split('/') {
        check_token("topic", name, part)?;
    }
    Ok(())
}

/// The data key expression of a topic: `<domain>/<topic without the leading '/'>/<DDS type
/// name>/<RIHS01 type hash>`.
pub fn topic_keyexpr<M: RosMessage>(domain: u32, topic: &str) -> Result<String, RmwError> {
    check_topic(topic)?;
    Ok(format!(
        "{domain}/{}/{}/{}",
        topic.trim_start_matches('/'),
        M::DDS_TYPE_NAME,
        M::type_hash()
    ))
}

/// `/` replaced by `%`, as rmw_zenoh mangles names inside liveliness tokens.
#[must_use]
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The QoS part of a liveliness token for a reliable, volatile, keep-last publisher or
/// subscription of `depth` samples: every field equal to rmw_zenoh's default (reliable,
/// volatile, keep-last 42, infinite deadline, lifespan and lease, automatic liveliness) is
/// left empty, so only the depth shows: `::,10:,:,:,,`.
#[must_use]
pub fn qos_keyexpr(depth: u32) -> String {
    let d = if depth == 42 {
        String::new()
    } else {
        depth.to_string()
    };
    format!("::,{d}:,:,:,,")
}

/// Kind of graph entity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// A node (`NN`).
    Node,
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
}

impl EntityKind {
    fn code(self) -> &'static str {
        match self {
            Self::Node => "NN",
            Self::Publisher => "MP",
            Self::Subscription => "MS",
        }
    }
}

/// A node of the ROS 2 graph as rmw_zenoh announces it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    /// Domain id.
    pub domain: u32,
    /// The zenoh session id, lowercase hex (as `ZenohId`'s `Display`).
    pub zid: String,
    /// The node's id within its session.
    pub node_id: u32,
    /// Namespace, `/` for none.
    pub namespace: String,
    /// Node name.
    pub name: String,
}

impl NodeIdentity {
    /// `@ros2_lv/<domain>/<zid>/<nid>/<id>/<kind>/<enclave>/<namespace>/<node>`, then for a
    /// topic entity `/<topic>/<type>/<hash>/<qos>`; names mangled (`/` → `%`), the enclave is
    /// `/` (mangled `%`).
    fn prefix(&self, id: u32, kind: EntityKind) -> String {
        format!(
            "@ros2_lv/{}/{}/{}/{}/{}/%/{}/{}",
            self.domain,
            self.zid,
            self.node_id,
            id,
            kind.code(),
            mangle(&self.namespace),
            mangle(&self.name)
        )
    }

    /// The node's own liveliness token (its entity id is its node id).
    #[must_use]
    pub fn node_token(&self) -> String {
        self.prefix(self.node_id, EntityKind::Node)
    }

    /// The liveliness token of a publisher or subscription `id` of this node on `topic`.
    pub fn topic_token<M: RosMessage>(
        &self,
        id: u32,
        kind: EntityKind,
        topic: &str,
        depth: u32,
    ) -> Result<String, RmwError> {
        check_topic(topic)?;
        Ok(format!(
            "{}/{}/{}/{}/{}",
            self.prefix(id, kind),
            mangle(topic),
            mangle(M::DDS_TYPE_NAME),
            M::type_hash(),
            qos_keyexpr(depth)
        ))
    }
}

/// A publisher's GID, as rmw_zenoh_cpp makes it (`Entity::Entity` in
/// `rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`): the XXH3-128 hash (seed 0) of the
/// entity's liveliness key expression, its low 64 bits then its high 64 bits, each in the
/// host's (little-endian) byte order.
#[must_use]
pub fn gid_of(token: &str) -> [u8; GID_SIZE] {
    twox_hash::XxHash3_128::oneshot(token.as_bytes()).to_le_bytes()
}

/// The attachment of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// Per-publisher sequence number, from 1.
    pub sequence_number: i64,
    /// Source timestamp \[ns since the Unix epoch\].
    pub source_timestamp: i64,
    /// The publisher's GID.
    pub source_gid: [u8; GID_SIZE],
}

fn zstring(out: &mut Vec<u8>, s: &str) {
    // LEB128 of lengths below 128 is the length itself.
    out.push(s.len() as u8);
    out.extend_from_slice(s.as_bytes());
}

struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
}

impl Cursor<'_> {
    fn err(&self, why: &'static str) -> RmwError {
        RmwError::Attachment {
            len: self.b.len(),
            why,
        }
    }
    fn leb128(&mut self) -> Result<usize, RmwError> {
        let mut v: usize = 0;
        for shift in (0..35).step_by(7) {
            let byte = *self
                .b
                .get(self.pos)
                .ok_or_else(|| self.err("truncated length"))?;
            self.pos += 1;
            v |= usize::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(self.err("length too long"))
    }
    fn bytes(&mut self, n: usize) -> Result<&[u8], RmwError> {
        let s = self
            .b
            .get(self.pos..self.pos + n)
            .ok_or_else(|| self.err("truncated"))?;
        self.pos += n;
        Ok(s)
    }
    fn i64(&mut self) -> Result<i64, RmwError> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.bytes(8)?);
        Ok(i64::from_le_bytes(a))
    }
    fn key(&mut self, name: &'static str) -> Result<(), RmwError> {
        let n = self.leb128()?;
        if self.bytes(n)? == name.as_bytes() {
            Ok(())
        } else {
            Err(self.err("unexpected key in a keyed attachment"))
        }
    }
    fn gid(&mut self) -> Result<[u8; GID_SIZE], RmwError> {
        if self.leb128()? != GID_SIZE {
            return Err(self.err("source_gid is not 16 bytes"));
        }
        let mut g = [0u8; GID_SIZE];
        g.copy_from_slice(self.bytes(GID_SIZE)?);
        Ok(g)
    }
}

impl Attachment {
    /// Encode in the given layout.
    #[must_use]
    pub fn encode(&self, format: AttachmentFormat) -> Vec<u8> {
        let mut out = Vec::with_capacity(80);
        let keyed = format == AttachmentFormat::Keyed;
        if keyed {
            zstring(&mut out, "sequence_number");
        }
        out.extend_from_slice(&self.sequence_number.to_le_bytes());
        if keyed {
            zstring(&mut out, "source_timestamp");
        }
        out.extend_from_slice(&self.source_timestamp.to_le_bytes());
        if keyed {
            zstring(&mut out, "source_gid");
        }
        out.push(GID_SIZE as u8);
        out.extend_from_slice(&self.source_gid);
        out
    }

    /// Decode either layout (a keyed one starts with the length 15 of `"sequence_number"`
    /// followed by `'s'`).
    pub fn decode(b: &[u8]) -> Result<Self, RmwError> {
        let mut c = Cursor { b, pos: 0 };
        let keyed = b.len() > 2 && b[0] == 15 && b[1] == b's';
        if keyed {
            c.key("sequence_number")?;
        }
        let sequence_number = c.i64()?;
        if keyed {
            c.key("source_timestamp")?;
        }
        let source_timestamp = c.i64()?;
        if keyed {
            c.key("source_gid")?;
        }
        let source_gid = c.gid()?;
        if c.pos != b.len() {
            return Err(c.err("trailing bytes"));
        }
        Ok(Self {
            sequence_number,
            source_timestamp,
            source_gid,
        })
    }
}
