//! What `rmw_zenoh_cpp` puts around a CDR payload: the data key expression, the attachment
//! of each sample, and the liveliness tokens of the graph (`ros2 node list`,
//! `ros2 topic list` read them).
//!
//! **Distribution.** tandem targets ROS 2 **Jazzy** (rmw_zenoh_cpp 0.2, on zenoh 1.x),
//! which is also what Kilted and Rolling put on the wire for topics. Two differences are
//! known across rmw_zenoh releases, and [`Distro`] selects them:
//!
//! * the attachment: rmw_zenoh_cpp 0.2.0 to 0.2.3 wrote (and required) each value after its
//!   name (`"sequence_number"`, `"source_timestamp"`, `"source_gid"`), later Jazzy, Kilted
//!   and Rolling write the three values alone ([`AttachmentFormat`]; both are read);
//! * the type hash: Humble has none, and rmw_zenoh's Humble branch puts
//!   `TypeHashNotSupported` where the RIHS01 hash goes, in data keys and liveliness tokens.

use thiserror::Error;

use super::msg::RosMessage;

/// Bytes of a GID (`RMW_GID_STORAGE_SIZE` in Jazzy and later).
pub const GID_SIZE: usize = 16;

/// A ROS 2 distribution's wire details.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Distro {
    /// Humble Hawksbill (2022), rmw_zenoh_cpp's Humble branch: no type hashes
    /// ([`TYPE_HASH_NOT_SUPPORTED`] in keys), the attachment of released Jazzy.
    Humble,
    /// Jazzy with rmw_zenoh_cpp 0.2.0 to 0.2.3: the keyed attachment.
    Jazzy023,
    /// Jazzy Jalisco (2024), rmw_zenoh_cpp 0.2.4 and later: the default.
    #[default]
    Jazzy,
    /// Kilted Kaiju (2025), where rmw_zenoh is tier 1: the same wire format as Jazzy.
    Kilted,
    /// Rolling: as Kilted at the time of writing.
    Rolling,
}

/// What rmw_zenoh's Humble branch puts where a type hash goes.
pub const TYPE_HASH_NOT_SUPPORTED: &str = "TypeHashNotSupported";

impl Distro {
    /// Every distribution, in the order of [`Distro::name`]'s list.
    pub const ALL: [Self; 5] = [
        Self::Humble,
        Self::Jazzy023,
        Self::Jazzy,
        Self::Kilted,
        Self::Rolling,
    ];

    /// Parse `humble`, `jazzy-0.2.3`, `jazzy`, `kilted` or `rolling`.
    pub fn parse(s: &str) -> Result<Self, RmwError> {
        let l = s.to_ascii_lowercase();
        Self::ALL
            .into_iter()
            .find(|d| d.name() == l)
            .ok_or_else(|| RmwError::Distro(s.to_string()))
    }

    /// The name `--distro` takes.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Humble => "humble",
            Self::Jazzy023 => "jazzy-0.2.3",
            Self::Jazzy => "jazzy",
            Self::Kilted => "kilted",
            Self::Rolling => "rolling",
        }
    }

    /// The attachment layout this distribution writes.
    #[must_use]
    pub fn attachment_format(self) -> AttachmentFormat {
        match self {
            Self::Jazzy023 => AttachmentFormat::Keyed,
            _ => AttachmentFormat::Values,
        }
    }

    /// Whether keys and tokens carry the RIHS01 type hash (all but Humble).
    #[must_use]
    pub fn has_type_hash(self) -> bool {
        self != Self::Humble
    }

    /// The type hash of `M` as this distribution writes it in keys and tokens.
    #[must_use]
    pub fn type_hash<M: RosMessage>(self) -> String {
        if self.has_type_hash() {
            M::type_hash()
        } else {
            TYPE_HASH_NOT_SUPPORTED.to_string()
        }
    }

    /// Whether a base controller of this distribution takes stamped twists by default
    /// (Jazzy's `diff_drive_controller` takes only `TwistStamped`; Humble's stacks
    /// publish `Twist`).
    #[must_use]
    pub fn stamped_commands(self) -> bool {
        self != Self::Humble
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
    #[error(
        "unknown ROS 2 distribution '{0}' (accepted: humble, jazzy-0.2.3, jazzy, kilted, rolling)"
    )]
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

/// The data key expression of a topic (Jazzy and later): `<domain>/<topic without the
/// leading '/'>/<DDS type name>/<RIHS01 type hash>`.
pub fn topic_keyexpr<M: RosMessage>(domain: u32, topic: &str) -> Result<String, RmwError> {
    topic_keyexpr_for::<M>(Distro::Jazzy, domain, topic)
}

/// [`topic_keyexpr`] as `distro` writes it (Humble: `TypeHashNotSupported` for the hash).
pub fn topic_keyexpr_for<M: RosMessage>(
    distro: Distro,
    domain: u32,
    topic: &str,
) -> Result<String, RmwError> {
    check_topic(topic)?;
    Ok(format!(
        "{domain}/{}/{}/{}",
        topic.trim_start_matches('/'),
        M::DDS_TYPE_NAME,
        distro.type_hash::<M>()
    ))
}

/// Resolve a topic name as rcl does for a node in namespace `/`: an absolute name
/// (`/a/b`) stays, a relative one (`cmd_vel`) goes under `namespace` (`/r1` gives
/// `/r1/cmd_vel`; `/` or empty gives `/cmd_vel`). `~` and substitutions are refused. The
/// result is checked ([`check_topic`]).
pub fn resolve_topic(namespace: &str, name: &str) -> Result<String, RmwError> {
    let full = if name.starts_with('/') {
        name.to_string()
    } else {
        let ns = namespace.trim_end_matches('/');
        if !ns.is_empty() && !ns.starts_with('/') {
            format!("/{ns}/{name}")
        } else {
            format!("{ns}/{name}")
        }
    };
    check_topic(&full)?;
    Ok(full)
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

    /// The liveliness token of a publisher or subscription `id` of this node on `topic`
    /// (Jazzy and later).
    pub fn topic_token<M: RosMessage>(
        &self,
        id: u32,
        kind: EntityKind,
        topic: &str,
        depth: u32,
    ) -> Result<String, RmwError> {
        self.topic_token_for::<M>(Distro::Jazzy, id, kind, topic, depth)
    }

    /// [`topic_token`](Self::topic_token) as `distro` writes it.
    pub fn topic_token_for<M: RosMessage>(
        &self,
        distro: Distro,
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
            distro.type_hash::<M>(),
            qos_keyexpr(depth)
        ))
    }
}

/// A publisher or subscription seen in the liveliness graph ([`parse_token`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GraphTopic {
    /// A publisher (else a subscription).
    pub publisher: bool,
    /// The node's name.
    pub node: String,
    /// Fully qualified topic name.
    pub topic: String,
    /// ROS 2 type name (`geometry_msgs/msg/Twist`), from the DDS name in the token.
    pub type_name: String,
    /// The type hash as written (RIHS01 or `TypeHashNotSupported`).
    pub type_hash: String,
}

/// The topic entity of a liveliness token, parsed as `Entity::make` in rmw_zenoh_cpp's
/// `src/detail/liveliness_utils.cpp` splits it (`/`-separated parts, none empty,
/// `@ros2_lv`, the entity code, then namespace, node, topic, type, hash and QoS, each
/// demangled `%` → `/`); `None` for a node's token or anything that is not a valid token.
#[must_use]
pub fn parse_token(token: &str) -> Option<GraphTopic> {
    let parts: Vec<&str> = token.split('/').collect();
    if parts.len() < 13 || parts.iter().any(|p| p.is_empty()) || parts[0] != "@ros2_lv" {
        return None;
    }
    let publisher = match parts[5] {
        "MP" => true,
        "MS" => false,
        _ => return None,
    };
    let demangle = |s: &str| s.replace('%', "/");
    let dds = demangle(parts[10]);
    // `pkg::msg::dds_::Name_` → `pkg/msg/Name`.
    let type_name = match dds.split("::").collect::<Vec<_>>().as_slice() {
        [pkg, kind, "dds_", name] => format!("{pkg}/{kind}/{}", name.trim_end_matches('_')),
        _ => dds.clone(),
    };
    Some(GraphTopic {
        publisher,
        node: demangle(parts[8]),
        topic: demangle(parts[9]),
        type_name,
        type_hash: parts[11].to_string(),
    })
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
