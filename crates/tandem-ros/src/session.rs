//! The zenoh session of a node, and a ROS 2 node on it: liveliness tokens for the node and
//! each of its publishers and subscriptions, publishers that attach what rmw_zenoh expects,
//! and subscriptions that decode CDR and drop (and count) what is not a valid message.
//!
//! **Like a ROS node.** By default the session is a *client* of the `rmw_zenohd` router at
//! `tcp/localhost:7447`, as a ROS 2 node on rmw_zenoh reaches the graph through its router.
//! `--peer` (or a `--listen`) gives a routerless peer that listens on loopback only
//! (`tcp/127.0.0.1:0`) unless told otherwise. A configuration file (`--zenoh-config`, else
//! `ZENOH_SESSION_CONFIG_URI` as in rmw_zenoh) is read under [`MAX_CONFIG_BYTES`] and
//! applied first; its TLS (`tls/` endpoints, `transport/link/tls`) and user/password
//! (`transport/auth/usrpwd`) settings are honoured, both transports being built in. A client
//! retries the connection every 100 ms as rmw_zenoh's `ZENOH_ROUTER_CHECK_ATTEMPTS` says
//! ([`RouterCheck`]).

use std::io::Read;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::{Session, Wait};

use crate::wire::cdr::CdrError;
use crate::wire::msg::RosMessage;
use crate::wire::rmw::{
    check_node_name, gid_of, parse_token, topic_keyexpr_for, Attachment, AttachmentFormat, Distro,
    EntityKind, GraphTopic, NodeIdentity, GID_SIZE,
};
use crate::RosError;

/// History depth announced for each publisher and subscription (ROS 2's default, 10).
pub const QOS_DEPTH: u32 = 10;

/// Largest zenoh configuration file read \[bytes\] (a real one is a few KiB).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Largest payload decoded \[bytes\]; larger samples are dropped unread (the largest message
/// here, a `JointState` of a few joints, is well under 1 KiB).
pub const MAX_PAYLOAD: usize = 64 * 1024;

/// The router rmw_zenoh nodes connect to by default.
pub const DEFAULT_ROUTER: &str = "tcp/localhost:7447";

/// Where a peer listens unless told otherwise: loopback, a port the system picks.
pub const DEFAULT_PEER_LISTEN: &str = "tcp/127.0.0.1:0";

/// How often a client tries to reach its router (rmw_zenoh's `ZENOH_ROUTER_CHECK_ATTEMPTS`,
/// read as `rmw_zenoh_cpp/src/detail/zenoh_config.cpp` reads it: unset, empty or 0 means
/// forever, a positive number that many attempts 100 ms apart, a negative one no check).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RouterCheck {
    /// Retry until the router answers (or the node is stopped).
    #[default]
    Forever,
    /// At most this many attempts.
    Attempts(u64),
    /// One attempt, no retry.
    Skip,
}

impl RouterCheck {
    /// From the value of `ZENOH_ROUTER_CHECK_ATTEMPTS` (`None`: unset). A value that is not
    /// an integer is an error naming the variable.
    pub fn from_env_value(v: Option<&str>) -> Result<Self, RosError> {
        let Some(v) = v.map(str::trim).filter(|v| !v.is_empty()) else {
            return Ok(Self::Forever);
        };
        let n: i64 = v.parse().map_err(|_| RosError::Arg {
            flag: "ZENOH_ROUTER_CHECK_ATTEMPTS",
            why: format!(
                "'{}': accepted an integer (0: retry forever, N > 0: N attempts, < 0: no check)",
                one_line(v)
            ),
        })?;
        Ok(match n {
            0 => Self::Forever,
            n if n > 0 => Self::Attempts(n.unsigned_abs()),
            _ => Self::Skip,
        })
    }
}

/// How to open the zenoh session: the flags every `tandem-ros` command takes.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SessionOptions {
    /// Endpoints to listen on (`tcp/127.0.0.1:7447`); one makes the session a peer.
    pub listen: Vec<String>,
    /// Endpoints to connect to (none: a client connects to [`DEFAULT_ROUTER`]).
    pub connect: Vec<String>,
    /// Multicast scouting (off by default: peers are found through `connect`).
    pub multicast: bool,
    /// A routerless peer (`--peer`) rather than a client of a router.
    pub peer: bool,
    /// ROS domain id, 0..=232 (as `ROS_DOMAIN_ID`).
    pub domain: u32,
    /// A zenoh configuration file (JSON5) applied first; the flags above override it.
    pub config_file: Option<PathBuf>,
    /// Distribution whose wire details to use.
    pub distro: Distro,
    /// How a client retries reaching its router.
    pub router_check: RouterCheck,
}

/// Largest ROS domain id (as DDS allows on one host; rmw_zenoh accepts the same range).
pub const MAX_DOMAIN: u32 = 232;

/// Check an endpoint `tcp/<host>:<port>` or `tls/<host>:<port>` (the transports this build
/// has).
pub fn check_endpoint(flag: &'static str, ep: &str) -> Result<(), RosError> {
    let bad = |why: &str| {
        RosError::Arg {
        flag,
        why: format!(
            "'{}': {why} (accepted: tcp/<host>:<port> or tls/<host>:<port>, e.g. tcp/127.0.0.1:7447)",
            one_line(ep)
        ),
    }
    };
    let (proto, addr) = ep.split_once('/').ok_or_else(|| bad("no protocol"))?;
    if proto != "tcp" && proto != "tls" {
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

/// Read a zenoh configuration file under [`MAX_CONFIG_BYTES`] (a device such as
/// `/dev/zero` stops at the cap) and parse it.
pub fn read_config_file(path: &std::path::Path) -> Result<zenoh::Config, RosError> {
    let bad = |why: String| RosError::Arg {
        flag: "--zenoh-config",
        why: format!("{}: {why}", path.display()),
    };
    let f = std::fs::File::open(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    let mut text = String::new();
    f.take(MAX_CONFIG_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| bad(format!("cannot read: {e}")))?;
    if text.len() as u64 > MAX_CONFIG_BYTES {
        return Err(bad(format!(
            "larger than {MAX_CONFIG_BYTES} bytes (a zenoh configuration is a few KiB)"
        )));
    }
    zenoh::Config::from_json5(&text).map_err(|e| bad(one_line(&e.to_string())))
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

    /// Whether the session is a peer: `--peer`, or a `--listen` (a client cannot listen).
    #[must_use]
    pub fn is_peer(&self) -> bool {
        self.peer || !self.listen.is_empty()
    }

    /// The zenoh configuration: the file if any, then the mode (client by default, peer
    /// with `--peer` or `--listen`; a file's own mode is kept when neither is given),
    /// multicast scouting as asked, and the endpoints: a client with none connects to
    /// [`DEFAULT_ROUTER`], a peer with none listens on [`DEFAULT_PEER_LISTEN`].
    pub fn to_config(&self) -> Result<zenoh::Config, RosError> {
        self.validate()?;
        let mut c = match &self.config_file {
            Some(p) => read_config_file(p)?,
            None => zenoh::Config::default(),
        };
        let set = |c: &mut zenoh::Config, k: &str, v: String| {
            c.insert_json5(k, &v).map_err(|e| {
                RosError::Zenoh(format!("config {k} = {v}: {}", one_line(&e.to_string())))
            })
        };
        let file_mode = self.config_file.is_some() && !self.is_peer();
        let mode = if file_mode {
            c.get_json("mode")
                .unwrap_or_default()
                .trim_matches('"')
                .to_string()
        } else if self.is_peer() {
            "peer".to_string()
        } else {
            "client".to_string()
        };
        if !file_mode {
            set(&mut c, "mode", format!("\"{mode}\""))?;
        }
        if self.config_file.is_none() || self.multicast {
            set(
                &mut c,
                "scouting/multicast/enabled",
                self.multicast.to_string(),
            )?;
        }
        let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        let default = zenoh::Config::default();
        let unchanged = |c: &zenoh::Config, k: &str| {
            c.get_json(k)
                .ok()
                .zip(default.get_json(k).ok())
                .is_some_and(|(a, b)| a == b)
        };
        if !self.listen.is_empty() {
            set(&mut c, "listen/endpoints", list(&self.listen))?;
        } else if mode == "peer" && unchanged(&c, "listen/endpoints") {
            // Zenoh's own default for a peer is every interface: loopback unless told.
            set(
                &mut c,
                "listen/endpoints",
                list(&[DEFAULT_PEER_LISTEN.to_string()]),
            )?;
        }
        if !self.connect.is_empty() {
            set(&mut c, "connect/endpoints", list(&self.connect))?;
        } else if mode == "client" && unchanged(&c, "connect/endpoints") {
            set(
                &mut c,
                "connect/endpoints",
                list(&[DEFAULT_ROUTER.to_string()]),
            )?;
        }
        Ok(c)
    }

    /// The mode and the endpoints the session will connect to and listen on, for a log
    /// line (the configuration is built, so a bad one is an error here already).
    pub fn describe(&self) -> Result<String, RosError> {
        let c = self.to_config()?;
        let mode = c
            .get_json("mode")
            .unwrap_or_default()
            .trim_matches('"')
            .to_string();
        // Endpoints are a list, or a map from mode to list (zenoh's defaults): the mode's.
        let of_mode = |k: &str| {
            let v: serde_json::Value =
                serde_json::from_str(&c.get_json(k).unwrap_or_default()).unwrap_or_default();
            let v = match v {
                serde_json::Value::Object(m) => m
                    .get(&mode)
                    .cloned()
                    .unwrap_or(serde_json::Value::Array(Vec::new())),
                v => v,
            };
            v.to_string()
        };
        Ok(format!(
            "{mode} session, connect {}, listen {}",
            of_mode("connect/endpoints"),
            of_mode("listen/endpoints")
        ))
    }

    /// Open the session (a client retries as [`SessionOptions::router_check`] says).
    pub fn open(&self) -> Result<Session, RosError> {
        self.open_until(&AtomicBool::new(false), |_, _| {})
    }

    /// Open the session; a client that cannot reach its router retries every 100 ms as
    /// [`RouterCheck`] says, telling `waiting` the attempt count and the reason every 5 s,
    /// until `stop` is set.
    pub fn open_until(
        &self,
        stop: &AtomicBool,
        mut waiting: impl FnMut(u64, &str),
    ) -> Result<Session, RosError> {
        let c = self.to_config()?;
        let client = c.get_json("mode").is_ok_and(|m| m.contains("client"));
        let mut attempts = 0u64;
        let mut last_said = Instant::now();
        loop {
            match zenoh::open(c.clone()).wait() {
                Ok(s) => return Ok(s),
                Err(e) => {
                    attempts += 1;
                    let why = one_line(&e.to_string());
                    let more = match self.router_check {
                        RouterCheck::Forever => true,
                        RouterCheck::Attempts(n) => attempts < n,
                        RouterCheck::Skip => false,
                    };
                    if !client || !more || stop.load(Ordering::Relaxed) {
                        let hint = if client {
                            format!(
                                " after {attempts} attempt(s) (is a router running, e.g. `ros2 run rmw_zenoh_cpp rmw_zenohd`? --peer runs without one)"
                            )
                        } else {
                            String::new()
                        };
                        return Err(RosError::Zenoh(format!(
                            "cannot open the session: {why}{hint}"
                        )));
                    }
                    if attempts == 1 || last_said.elapsed() >= Duration::from_secs(5) {
                        waiting(attempts, &why);
                        last_said = Instant::now();
                    }
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        }
    }
}

fn one_line(s: &str) -> String {
    let s = s.split_whitespace().collect::<Vec<_>>().join(" ");
    if s.chars().count() > 300 {
        format!("{}...", s.chars().take(300).collect::<String>())
    } else {
        s
    }
}

fn now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// What a subscription received: the accepted and dropped samples, and the warnings due
/// (at most one per second per topic; the node that owns it says them).
#[derive(Debug)]
pub struct TopicHealth {
    topic: String,
    inner: Mutex<HealthInner>,
}

#[derive(Debug, Default)]
struct HealthInner {
    accepted: u64,
    dropped: u64,
    unwarned: u64,
    reason: Option<String>,
    last_warning: Option<Instant>,
}

/// A warning about dropped samples on one topic ([`TopicHealth::warning`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DropWarning {
    /// The topic.
    pub topic: String,
    /// Samples dropped since the last warning.
    pub dropped: u64,
    /// Samples dropped so far.
    pub total: u64,
    /// Why the last one was dropped.
    pub reason: String,
}

impl TopicHealth {
    /// A new record for `topic`.
    #[must_use]
    pub fn new(topic: &str) -> Arc<Self> {
        Arc::new(Self {
            topic: topic.to_string(),
            inner: Mutex::new(HealthInner::default()),
        })
    }

    /// The topic.
    #[must_use]
    pub fn topic(&self) -> &str {
        &self.topic
    }

    fn with<T>(&self, f: impl FnOnce(&mut HealthInner) -> T) -> T {
        // A poisoned lock only means another thread panicked mid-count: keep counting.
        let mut g = self
            .inner
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        f(&mut g)
    }

    /// Count an accepted sample.
    pub fn accept(&self) {
        self.with(|h| h.accepted += 1);
    }

    /// Count a dropped sample and why.
    pub fn drop_sample(&self, reason: String) {
        self.with(|h| {
            h.dropped += 1;
            h.unwarned += 1;
            h.reason = Some(reason);
        });
    }

    /// Samples accepted so far.
    #[must_use]
    pub fn accepted(&self) -> u64 {
        self.with(|h| h.accepted)
    }

    /// Samples dropped so far.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.with(|h| h.dropped)
    }

    /// The warning due at `now`: drops not yet warned about, at most one warning a second.
    #[must_use]
    pub fn warning(&self, now: Instant) -> Option<DropWarning> {
        self.with(|h| {
            let due = h.unwarned > 0
                && h.last_warning
                    .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1));
            if !due {
                return None;
            }
            h.last_warning = Some(now);
            let dropped = std::mem::take(&mut h.unwarned);
            Some(DropWarning {
                topic: self.topic.clone(),
                dropped,
                total: h.dropped,
                reason: h.reason.clone().unwrap_or_default(),
            })
        })
    }
}

/// A ROS 2 node on a zenoh session, announced by its liveliness token.
pub struct RosNode {
    session: Session,
    identity: NodeIdentity,
    distro: Distro,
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
    key: String,
    _token: LivelinessToken,
    _m: std::marker::PhantomData<fn(&M)>,
}

/// A sample received on a subscription.
#[derive(Debug, Clone, PartialEq)]
pub struct Received<M> {
    /// The decoded message.
    pub message: M,
    /// The payload as received (CDR), for a recording.
    pub raw: Vec<u8>,
    /// Its attachment, when it carried a valid one (commands without one are accepted).
    pub attachment: Option<Attachment>,
}

/// A subscription (stops when dropped).
pub struct RosSubscription {
    _subscriber: Subscriber<()>,
    _token: LivelinessToken,
    key: String,
}

impl RosSubscription {
    /// The data key expression it listens on.
    #[must_use]
    pub fn key(&self) -> &str {
        &self.key
    }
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
            distro: opts.distro,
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
        let text = self
            .identity
            .topic_token_for::<M>(self.distro, id, kind, topic, QOS_DEPTH)?;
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
        let key = topic_keyexpr_for::<M>(self.distro, self.identity.domain, topic)?;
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
            format: self.distro.attachment_format(),
            topic: topic.to_string(),
            key,
            _token: token,
            _m: std::marker::PhantomData,
        })
    }

    /// A subscription on `topic`; `callback` gets each sample decoded, or the decoding error
    /// (it runs on a zenoh thread: keep it short). Payloads over [`MAX_PAYLOAD`] come as a
    /// truncation error, unread.
    pub fn subscribe<M, F>(&mut self, topic: &str, callback: F) -> Result<RosSubscription, RosError>
    where
        M: RosMessage + Send + 'static,
        F: Fn(Result<Received<M>, CdrError>) + Send + Sync + 'static,
    {
        let key = topic_keyexpr_for::<M>(self.distro, self.identity.domain, topic)?;
        let (_, token) = self.token::<M>(EntityKind::Subscription, topic)?;
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let n = sample.payload().len();
                if n > MAX_PAYLOAD {
                    callback(Err(CdrError::Truncated {
                        field: "payload (over the size cap)",
                        needed: n,
                        offset: 0,
                        len: MAX_PAYLOAD,
                    }));
                    return;
                }
                let payload = sample.payload().to_bytes();
                let r = M::from_cdr(&payload).map(|message| Received {
                    message,
                    raw: payload.to_vec(),
                    attachment: sample
                        .attachment()
                        .filter(|a| a.len() <= 256)
                        .and_then(|a| Attachment::decode(&a.to_bytes()).ok()),
                });
                callback(r);
            })
            .wait()
            .map_err(|e| RosError::Zenoh(format!("subscriber {key}: {e}")))?;
        Ok(RosSubscription {
            _subscriber: subscriber,
            _token: token,
            key,
        })
    }

    /// A subscription that never fails on input: each sample that does not decode, is over
    /// [`MAX_PAYLOAD`], or that `accept` refuses (returning why) is dropped and counted in
    /// `health`; the others are counted as accepted.
    pub fn subscribe_checked<M, F>(
        &mut self,
        topic: &str,
        health: Arc<TopicHealth>,
        accept: F,
    ) -> Result<RosSubscription, RosError>
    where
        M: RosMessage + Send + 'static,
        F: Fn(Received<M>) -> Result<(), String> + Send + Sync + 'static,
    {
        self.subscribe::<M, _>(topic, move |r| match r {
            Ok(m) => match accept(m) {
                Ok(()) => health.accept(),
                Err(why) => health.drop_sample(why),
            },
            Err(e) => health.drop_sample(e.to_string()),
        })
    }

    /// The publishers and subscriptions the liveliness graph shows in this domain, asked
    /// for at most `timeout`.
    #[must_use]
    pub fn graph_topics(&self, timeout: Duration) -> Vec<GraphTopic> {
        let Ok(rx) = self
            .session
            .liveliness()
            .get(format!("@ros2_lv/{}/**", self.identity.domain))
            .timeout(timeout)
            .wait()
        else {
            return Vec::new();
        };
        let deadline = Instant::now() + timeout + Duration::from_millis(200);
        let mut out = Vec::new();
        while let Ok(Some(reply)) = rx.recv_deadline(deadline) {
            if let Ok(s) = reply.result() {
                if let Some(t) = parse_token(s.key_expr().as_str()) {
                    out.push(t);
                }
            }
            if out.len() > 10_000 {
                break;
            }
        }
        out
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

    /// The topic.
    #[must_use]
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The data key expression it publishes on.
    #[must_use]
    pub fn key(&self) -> &str {
        &self.key
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked() {
        for ok in [
            "tcp/127.0.0.1:7447",
            "tcp/localhost:0",
            "tcp/[::1]:7447",
            "tls/localhost:7447",
        ] {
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

    fn json(o: &SessionOptions) -> serde_json::Value {
        serde_json::from_str(&format!("{}", o.to_config().unwrap())).unwrap()
    }

    #[test]
    fn default_is_a_client_of_the_local_router_and_peers_listen_on_loopback() {
        let v = json(&SessionOptions::default());
        assert_eq!(v["mode"], "client");
        assert_eq!(
            v["connect"]["endpoints"],
            serde_json::json!([DEFAULT_ROUTER])
        );
        assert_eq!(v["scouting"]["multicast"]["enabled"], false);
        let v = json(&SessionOptions {
            peer: true,
            ..Default::default()
        });
        assert_eq!(v["mode"], "peer");
        assert_eq!(
            v["listen"]["endpoints"],
            serde_json::json!([DEFAULT_PEER_LISTEN])
        );
        // A --listen makes a peer on exactly that endpoint.
        let v = json(&SessionOptions {
            listen: vec!["tcp/127.0.0.1:0".into()],
            ..Default::default()
        });
        assert_eq!(v["mode"], "peer");
        assert_eq!(
            v["listen"]["endpoints"],
            serde_json::json!(["tcp/127.0.0.1:0"])
        );
        // A client with --connect connects there only.
        let v = json(&SessionOptions {
            connect: vec!["tcp/127.0.0.1:9".into()],
            ..Default::default()
        });
        assert_eq!(v["mode"], "client");
        assert_eq!(
            v["connect"]["endpoints"],
            serde_json::json!(["tcp/127.0.0.1:9"])
        );
    }

    #[test]
    fn the_log_line_names_the_endpoints_of_the_mode() {
        assert_eq!(
            SessionOptions::default().describe().unwrap(),
            format!("client session, connect [\"{DEFAULT_ROUTER}\"], listen []")
        );
        let peer = SessionOptions {
            peer: true,
            ..Default::default()
        };
        assert_eq!(
            peer.describe().unwrap(),
            format!("peer session, connect [], listen [\"{DEFAULT_PEER_LISTEN}\"]")
        );
    }

    #[test]
    fn config_files_are_read_under_a_cap_and_keep_their_mode_and_tls() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("z.json5");
        std::fs::write(
            &p,
            r#"{ mode: "peer", listen: { endpoints: ["tls/localhost:0"] },
                 transport: { link: { tls: { root_ca_certificate: "/x/ca.pem" } },
                              auth: { usrpwd: { user: "u", password: "p" } } } }"#,
        )
        .unwrap();
        let v = json(&SessionOptions {
            config_file: Some(p.clone()),
            ..Default::default()
        });
        assert_eq!(v["mode"], "peer");
        assert_eq!(
            v["listen"]["endpoints"],
            serde_json::json!(["tls/localhost:0"])
        );
        assert_eq!(
            v["transport"]["link"]["tls"]["root_ca_certificate"],
            "/x/ca.pem"
        );
        assert_eq!(v["transport"]["auth"]["usrpwd"]["user"], "u");
        // Too large (as /dev/zero would be): refused at the cap, not read to the end.
        let big = dir.path().join("big.json5");
        std::fs::write(&big, vec![b' '; (MAX_CONFIG_BYTES + 10) as usize]).unwrap();
        let e = read_config_file(&big).unwrap_err().to_string();
        assert!(
            e.starts_with("--zenoh-config: ") && e.contains("larger than"),
            "{e}"
        );
        let e = read_config_file(std::path::Path::new("/nonexistent.json5"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("cannot read"), "{e}");
        std::fs::write(&p, "{ mode: ").unwrap();
        assert!(read_config_file(&p).is_err());
    }

    #[test]
    fn router_check_reads_the_variable_as_rmw_zenoh() {
        assert_eq!(
            RouterCheck::from_env_value(None).unwrap(),
            RouterCheck::Forever
        );
        assert_eq!(
            RouterCheck::from_env_value(Some("")).unwrap(),
            RouterCheck::Forever
        );
        assert_eq!(
            RouterCheck::from_env_value(Some("0")).unwrap(),
            RouterCheck::Forever
        );
        assert_eq!(
            RouterCheck::from_env_value(Some("3")).unwrap(),
            RouterCheck::Attempts(3)
        );
        assert_eq!(
            RouterCheck::from_env_value(Some("-1")).unwrap(),
            RouterCheck::Skip
        );
        let e = RouterCheck::from_env_value(Some("x"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("ZENOH_ROUTER_CHECK_ATTEMPTS: 'x'"), "{e}");
    }

    #[test]
    fn a_client_without_a_router_gives_up_after_its_attempts() {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .unwrap()
            .port();
        let o = SessionOptions {
            connect: vec![format!("tcp/127.0.0.1:{port}")],
            router_check: RouterCheck::Attempts(3),
            ..Default::default()
        };
        let t0 = Instant::now();
        let mut said = 0;
        let e = o
            .open_until(&AtomicBool::new(false), |_, _| said += 1)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("after 3 attempt(s)") && e.contains("rmw_zenohd"),
            "{e}"
        );
        assert_eq!(said, 1);
        assert!(t0.elapsed() >= Duration::from_millis(200));
    }

    #[test]
    fn health_counts_and_warns_at_most_once_a_second() {
        let h = TopicHealth::new("/r1/odom");
        let t0 = Instant::now();
        assert!(h.warning(t0).is_none());
        h.accept();
        h.drop_sample("bad".into());
        h.drop_sample("worse".into());
        let w = h.warning(t0).unwrap();
        assert_eq!((w.dropped, w.total, w.reason.as_str()), (2, 2, "worse"));
        h.drop_sample("again".into());
        assert!(h.warning(t0 + Duration::from_millis(500)).is_none());
        let w = h.warning(t0 + Duration::from_millis(1000)).unwrap();
        assert_eq!((w.dropped, w.total), (1, 3));
        assert_eq!((h.accepted(), h.dropped()), (1, 3));
    }
}
