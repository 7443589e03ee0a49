//! The zenoh session of a node, and a ROS 2 node on it: liveliness tokens for the node and
//! each of its publishers and subscriptions, publishers that attach what rmw_zenoh expects,
//! and subscriptions that decode CDR.

use std::path::PathBuf;
use std::sync::atomic::{AtomicI64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::{Session, Wait};

use crate::wire::cdr::CdrError;
use crate::wire::msg::RosMessage;
use crate::wire::rmw::{
    check_node_name, gid_of, topic_keyexpr, Attachment, AttachmentFormat, Distro, EntityKind,
    NodeIdentity, GID_SIZE,
};
use crate::RosError;

/// History depth announced for each publisher and subscription (ROS 2's default, 10).
pub const QOS_DEPTH: u32 = 10;

/// How to open the zenoh session: the flags every `tandem-ros` command takes.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SessionOptions {
    /// Endpoints to listen on (`tcp/127.0.0.1:7447`); none: zenoh's default for a peer.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting (off by default: peers are found through `connect`).
    pub multicast: bool,
    /// ROS domain id, 0..=232 (as `ROS_DOMAIN_ID`).
    pub domain: u32,
    /// A zenoh configuration file (JSON5) applied first; the flags above override it.
    pub config_file: Option<PathBuf>,
    /// Distribution whose wire details to use.
    pub distro: Distro,
}

/// Largest ROS domain id (as DDS allows on one host; rmw_zenoh accepts the same range).
pub const MAX_DOMAIN: u32 = 232;

/// Check an endpoint `tcp/<host>:<port>`: the only transport this build has is TCP.
pub fn check_endpoint(flag: &'static str, ep: &str) -> Result<(), RosError> {
    let bad = |why: &str| RosError::Arg {
        flag,
        why: format!("'{ep}': {why} (accepted: tcp/<host>:<port>, e.g. tcp/127.0.0.1:7447)"),
    };
    let (proto, addr) = ep.split_once('/').ok_or_else(|| bad("no protocol"))?;
    if proto != "tcp" {
        return Err(bad("unsupported protocol"));
    }
    let addr = addr.split('#').next().unwrap_or("");
    let (host, port) = addr.rsplit_once(':').ok_or_else(|| bad("no port"))?;
    if host.is_empty() {
        return Err(bad("no host"));
    }
    if let Some(v6) = host.strip_prefix('[') {
        let inner = v6.strip_suffix(']').ok_or_else(|| bad("unclosed '['"))?;
        inner
            .parse::<std::net::Ipv6Addr>()
            .map_err(|_| bad("bad IPv6 address"))?;
    } else if !host
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '.' || c == '-')
    {
        return Err(bad("bad host"));
    }
    port.parse::<u16>()
        .map_err(|_| bad("port must be 0..=65535"))?;
    Ok(())
}

impl SessionOptions {
    /// Check every field.
    pub fn validate(&self) -> Result<(), RosError> {
        for ep in &self.listen {
            check_endpoint("--listen", ep)?;
        }
        for ep in &self.connect {
            check_endpoint("--connect", ep)?;
        }
        if self.domain > MAX_DOMAIN {
            return Err(RosError::Arg {
                flag: "--domain",
                why: format!("{}: accepted 0..={MAX_DOMAIN}", self.domain),
            });
        }
        Ok(())
    }

    /// The zenoh configuration: the file if any, then peer mode, multicast scouting as
    /// asked, and the endpoints.
    pub fn to_config(&self) -> Result<zenoh::Config, RosError> {
        self.validate()?;
        let mut c = match &self.config_file {
            Some(p) => zenoh::Config::from_file(p).map_err(|e| RosError::Arg {
                flag: "--zenoh-config",
                why: format!("{}: {}", p.display(), one_line(&e.to_string())),
            })?,
            None => zenoh::Config::default(),
        };
        let set = |c: &mut zenoh::Config, k: &str, v: String| {
            c.insert_json5(k, &v)
                .map_err(|e| RosError::Zenoh(format!("config {k} = {v}: {e}")))
        };
        set(&mut c, "mode", "\"peer\"".into())?;
        if self.config_file.is_none() || self.multicast {
            set(
                &mut c,
                "scouting/multicast/enabled",
                self.multicast.to_string(),
            )?;
        }
        let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        if !self.listen.is_empty() {
            set(&mut c, "listen/endpoints", list(&self.listen))?;
        }
        if !self.connect.is_empty() {
            set(&mut c, "connect/endpoints", list(&self.connect))?;
        }
        Ok(c)
    }

    /// Open the session.
    pub fn open(&self) -> Result<Session, RosError> {
        let c = self.to_config()?;
        zenoh::open(c).wait().map_err(|e| {
            RosError::Zenoh(format!(
                "cannot open the session: {}",
                one_line(&e.to_string())
            ))
        })
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// A ROS 2 node on a zenoh session, announced by its liveliness token.
pub struct RosNode {
    session: Session,
    identity: NodeIdentity,
    format: AttachmentFormat,
    next_id: u32,
    tokens: Vec<LivelinessToken>,
}

/// A publisher of messages `M` on one topic.
pub struct RosPublisher<M: RosMessage> {
    publisher: Publisher<'static>,
    gid: [u8; GID_SIZE],
    seq: AtomicI64,
    format: AttachmentFormat,
    topic: String,
    _token: LivelinessToken,
    _m: std::marker::PhantomData<fn(&M)>,
}

/// A sample received on a subscription.
#[derive(Debug, Clone, PartialEq)]
pub struct Received<M> {
    /// The decoded message.
    pub message: M,
    /// Its attachment, when it carried a valid one (commands without one are accepted).
    pub attachment: Option<Attachment>,
}

/// A subscription (stops when dropped).
pub struct RosSubscription {
    _subscriber: Subscriber<()>,
    _token: LivelinessToken,
}

impl RosNode {
    /// Declare node `name` (namespace `/`) on `session`.
    pub fn new(session: Session, opts: &SessionOptions, name: &str) -> Result<Self, RosError> {
        check_node_name(name)?;
        let identity = NodeIdentity {
            domain: opts.domain,
            zid: session.zid().to_string(),
            node_id: 0,
            namespace: "/".into(),
            name: name.to_string(),
        };
        let token = session
            .liveliness()
            .declare_token(identity.node_token())
            .wait()
            .map_err(|e| RosError::Zenoh(format!("node token: {e}")))?;
        Ok(Self {
            session,
            identity,
            format: opts.distro.attachment_format(),
            next_id: 1,
            tokens: vec![token],
        })
    }

    /// The node's identity (domain, session id, name).
    #[must_use]
    pub fn identity(&self) -> &NodeIdentity {
        &self.identity
    }

    /// The session.
    #[must_use]
    pub fn session(&self) -> &Session {
        &self.session
    }

    fn token<M: RosMessage>(
        &mut self,
        kind: EntityKind,
        topic: &str,
    ) -> Result<(String, LivelinessToken), RosError> {
        let id = self.next_id;
        self.next_id += 1;
        let text = self.identity.topic_token::<M>(id, kind, topic, QOS_DEPTH)?;
        let token = self
            .session
            .liveliness()
            .declare_token(text.clone())
            .wait()
            .map_err(|e| RosError::Zenoh(format!("liveliness token {text}: {e}")))?;
        Ok((text, token))
    }

    /// A publisher on `topic` (fully qualified, `/r1/odom`).
    pub fn publisher<M: RosMessage>(&mut self, topic: &str) -> Result<RosPublisher<M>, RosError> {
        let key = topic_keyexpr::<M>(self.identity.domain, topic)?;
        let (text, token) = self.token::<M>(EntityKind::Publisher, topic)?;
        let publisher = self
            .session
            .declare_publisher(key.clone())
            .wait()
            .map_err(|e| RosError::Zenoh(format!("publisher {key}: {e}")))?;
        Ok(RosPublisher {
            publisher,
            gid: gid_of(&text),
            seq: AtomicI64::new(0),
            format: self.format,
            topic: topic.to_string(),
            _token: token,
            _m: std::marker::PhantomData,
        })
    }

    /// A subscription on `topic`; `callback` gets each sample decoded, or the decoding error
    /// (it runs on a zenoh thread: keep it short).
    pub fn subscribe<M, F>(&mut self, topic: &str, callback: F) -> Result<RosSubscription, RosError>
    where
        M: RosMessage + Send + 'static,
        F: Fn(Result<Received<M>, CdrError>) + Send + Sync + 'static,
    {
        let key = topic_keyexpr::<M>(self.identity.domain, topic)?;
        let (_, token) = self.token::<M>(EntityKind::Subscription, topic)?;
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let payload = sample.payload().to_bytes();
                let r = M::from_cdr(&payload).map(|message| Received {
                    message,
                    attachment: sample
                        .attachment()
                        .and_then(|a| Attachment::decode(&a.to_bytes()).ok()),
                });
                callback(r);
            })
            .wait()
            .map_err(|e| RosError::Zenoh(format!("subscriber {key}: {e}")))?;
        Ok(RosSubscription {
            _subscriber: subscriber,
            _token: token,
        })
    }
}

impl Drop for RosNode {
    fn drop(&mut self) {
        self.tokens.clear();
    }
}

impl<M: RosMessage> RosPublisher<M> {
    /// Publish `msg` with the attachment (next sequence number, now, this publisher's GID).
    pub fn publish(&self, msg: &M) -> Result<(), RosError> {
        let seq = self.seq.fetch_add(1, Ordering::Relaxed) + 1;
        let att = Attachment {
            sequence_number: seq,
            source_timestamp: now_ns(),
            source_gid: self.gid,
        };
        self.publisher
            .put(msg.to_cdr())
            .attachment(att.encode(self.format))
            .wait()
            .map_err(|e| RosError::Zenoh(format!("publish on {}: {e}", self.topic)))
    }

    /// Samples published so far.
    #[must_use]
    pub fn published(&self) -> i64 {
        self.seq.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked() {
        for ok in ["tcp/127.0.0.1:7447", "tcp/localhost:0", "tcp/[::1]:7447"] {
            check_endpoint("--listen", ok).unwrap();
        }
        for bad in [
            "127.0.0.1:7447",
            "udp/127.0.0.1:7447",
            "tcp/127.0.0.1",
            "tcp/127.0.0.1:99999",
            "tcp/:7447",
            "tcp/a b:1",
            "tcp/[::1:7447",
        ] {
            let e = check_endpoint("--connect", bad).unwrap_err().to_string();
            assert!(
                e.starts_with("--connect: ") && e.contains("tcp/<host>:<port>"),
                "{e}"
            );
        }
        let o = SessionOptions {
            domain: 233,
            ..Default::default()
        };
        assert!(o.validate().unwrap_err().to_string().contains("0..=232"));
    }

    #[test]
    fn config_is_peer_without_multicast_by_default() {
        let o = SessionOptions {
            listen: vec!["tcp/127.0.0.1:0".into()],
            ..Default::default()
        };
        let c = o.to_config().unwrap();
        let j = format!("{c}");
        assert!(j.contains("\"peer\""), "{j}");
        let v: serde_json::Value = serde_json::from_str(&j).unwrap();
        assert_eq!(v["scouting"]["multicast"]["enabled"], false);
        assert_eq!(
            v["listen"]["endpoints"],
            serde_json::json!(["tcp/127.0.0.1:0"])
        );
    }
}
