//! Time series from ROS 2 bags, for identification.
//!
//! * [`schema`] — ROS 2 message definitions as MCAP stores them (schema encoding
//!   `ros2msg`), resolved for any type, and field paths into them (`velocity[1]`,
//!   `twist.twist.linear.x`);
//! * [`cdr`] — one numeric field read out of a CDR payload (OMG CDR / XCDR1, either byte
//!   order) by walking its schema;
//! * [`writer`] — a rosbag2 directory (MCAP and `metadata.yaml`) written from CDR
//!   payloads;
//! * [`bag`] — an MCAP file (<https://mcap.dev/spec>, the rosbag2 default) read as a stream
//!   within memory caps, chunks decompressed (zstd, lz4 or none), two topics turned into an
//!   input held (zero-order) onto the output's sample times.
//!
//! The crate is small and pure Rust (no Zenoh, no C library), so the core `tandem` binary
//! can read bags. It prints nothing; every failure is a [`BagError`] of one line.
//! Units: seconds for time; values as stored in the bag.
#![warn(missing_docs)]

pub mod bag;
pub mod cdr;
pub mod schema;
pub mod writer;

pub use bag::{
    bag_file, is_mcap, read_series, BagSeries, Limits, SeriesSpec, TimeSource, MAX_ABS_VALUE,
    MAX_BAG_BYTES, MAX_CHUNK_BYTES, MAX_MESSAGES,
};
pub use cdr::CdrError;
pub use schema::{FieldPath, Prim, Schema};
pub use writer::{BagSummary, BagWriter, TopicId, MAX_RECORD_BYTES};

use thiserror::Error;

/// Why a bag could not be turned into series. Every message is one line.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BagError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The system's error.
        source: std::io::Error,
    },
    /// A bag could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file or directory.
        path: String,
        /// The system's error.
        source: std::io::Error,
    },
    /// The file is larger than the cap.
    #[error("{path}: larger than {max} bytes (the cap on bags read)")]
    TooLarge {
        /// The file.
        path: String,
        /// The cap \[bytes\].
        max: u64,
    },
    /// Not a readable MCAP file: bad magic, truncated, a corrupt record.
    #[error("{path}: not a readable MCAP file ({why}){}", after_messages(*.messages))]
    Mcap {
        /// The file.
        path: String,
        /// The reader's diagnosis.
        why: String,
        /// Messages read before the failure.
        messages: u64,
    },
    /// A chunk that does not decompress or fails its CRC.
    #[error("{path}: chunk at message {messages}: {why}")]
    Chunk {
        /// The file.
        path: String,
        /// What is wrong.
        why: String,
        /// Messages read before the chunk.
        messages: u64,
    },
    /// A `--input` or `--output` argument that is not `/topic:field`.
    #[error("bad series '{0}': accepted /topic:field, e.g. /joint_states:velocity[1] or /odom:twist.twist.linear.x")]
    Spec(String),
    /// The topic is not in the bag.
    #[error("{path}: no topic {topic}; the bag has {}", list(known))]
    NoTopic {
        /// The file.
        path: String,
        /// The topic asked for.
        topic: String,
        /// Topics with their types, `/joint_states (sensor_msgs/msg/JointState)`.
        known: Vec<String>,
    },
    /// The field is not a numeric field of the topic's type.
    #[error(
        "{}no numeric field '{field}' in {type_name} ({why}); numeric fields: {}",
        at(topic),
        list(known)
    )]
    NoField {
        /// The topic (empty when the path was resolved outside a bag).
        topic: String,
        /// The field path asked for.
        field: String,
        /// The message type.
        type_name: String,
        /// What is wrong with the path.
        why: String,
        /// Numeric field paths of the type.
        known: Vec<String>,
    },
    /// A schema that is not a `ros2msg` definition this reader understands.
    #[error("{}schema {type_name}: {why}", at(topic))]
    Schema {
        /// The topic (empty when parsed outside a bag).
        topic: String,
        /// The type.
        type_name: String,
        /// What is wrong.
        why: String,
    },
    /// A channel that is not ROS 2 (`ros2msg` schemas, `cdr` messages).
    #[error("{topic}: schema encoding '{schema_encoding}', message encoding '{message_encoding}' (accepted: ros2msg, cdr)")]
    Encoding {
        /// The topic.
        topic: String,
        /// The schema's encoding.
        schema_encoding: String,
        /// The channel's message encoding.
        message_encoding: String,
    },
    /// A message that does not decode with its schema.
    #[error("{topic}: message {index} does not decode as {type_name}: {source}")]
    Decode {
        /// The topic.
        topic: String,
        /// Index of the message on that topic, from 0 in file order.
        index: u64,
        /// The type.
        type_name: String,
        /// The decoder's error.
        source: Box<CdrError>,
    },
    /// More messages on a topic than the cap.
    #[error("{topic}: more than {max} messages (the cap on samples read)")]
    TooMany {
        /// The topic.
        topic: String,
        /// The cap.
        max: usize,
    },
    /// The same topic field asked for as both the input and the output.
    #[error("{0} is given as both the input and the output: the two series must differ")]
    SameSeries(String),
    /// A sample value too large in magnitude to fit a model with.
    #[error(
        "{topic}: message {index} (time {time_s:.9} s): the value {value:e} is out of range \
         (accepted: |value| <= {max_abs:e})"
    )]
    BadValue {
        /// The topic.
        topic: String,
        /// Index of the message on that topic, from 0 in file order.
        index: u64,
        /// The message's time (log time or header.stamp) \[s\].
        time_s: f64,
        /// The value.
        value: f64,
        /// The largest magnitude accepted.
        max_abs: f64,
    },
    /// Too few usable samples once aligned.
    #[error("{0}")]
    TooFew(String),
}

fn list(v: &[String]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

fn at(topic: &str) -> String {
    if topic.is_empty() {
        String::new()
    } else {
        format!("{topic}: ")
    }
}

fn after_messages(n: u64) -> String {
    if n == 0 {
        String::new()
    } else {
        format!(" after {n} messages")
    }
}

impl BagError {
    /// The same error, naming `topic` (for errors raised by [`Schema`] outside a bag).
    #[must_use]
    pub fn on_topic(mut self, t: &str) -> Self {
        if let Self::NoField { topic, .. } | Self::Schema { topic, .. } = &mut self {
            *topic = t.to_string();
        }
        self
    }
}
