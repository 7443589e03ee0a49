//! A rosbag2 writer: a directory with one MCAP file (`NAME_0.mcap`, profile `ros2`, schemas
//! `ros2msg`, messages `cdr`, uncompressed chunks) and the `metadata.yaml` that `ros2 bag
//! info` reads (rosbag2 metadata version 9, as Jazzy writes it). The messages are CDR
//! payloads that the caller already has; each topic is declared once with its type name,
//! its `.msg` definition (with the definitions it depends on, as rosbag2 stores them) and
//! its RIHS01 type hash.
//!
//! Memory stays bounded (the MCAP writer holds one chunk); the file is capped at
//! `max_bytes`, past which messages are counted as skipped, not written.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::BagError;

/// Default cap on a recording's MCAP file \[bytes\] (1 GiB, the reader's cap).
pub const MAX_RECORD_BYTES: u64 = crate::MAX_BAG_BYTES;

/// A topic declared in a [`BagWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicId {
    channel: u16,
    index: usize,
}

#[derive(Debug, Clone)]
struct Topic {
    name: String,
    type_name: String,
    type_hash: String,
    count: u64,
    sequence: u32,
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagSummary {
    /// The bag directory.
    pub dir: PathBuf,
    /// The MCAP file in it.
    pub mcap: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// Messages not written because the file reached its cap.
    pub skipped: u64,
    /// Messages per topic, in declaration order.
    pub topics: Vec<(String, u64)>,
}

/// A rosbag2 directory being written (see the module documentation).
pub struct BagWriter {
    w: mcap::Writer<BufWriter<File>>,
    dir: PathBuf,
    file: String,
    topics: Vec<Topic>,
    written: u64,
    skipped: u64,
    bytes: u64,
    max_bytes: u64,
    first_ns: Option<u64>,
    last_ns: u64,
    distro: String,
}

fn mcap_err(path: &Path, e: impl std::fmt::Display) -> BagError {
    BagError::Write {
        path: path.display().to_string(),
        source: std::io::Error::other(e.to_string()),
    }
}

impl BagWriter {
    /// Create the bag directory `dir` (it must not exist, as rosbag2 requires) with
    /// `NAME_0.mcap` in it, `NAME` being the directory's name; `distro` is recorded as
    /// `ros_distro`.
    pub fn create(dir: &Path, distro: &str, max_bytes: u64) -> Result<Self, BagError> {
        let io = |source| BagError::Write {
            path: dir.display().to_string(),
            source,
        };
        std::fs::create_dir(dir).map_err(io)?;
        let stem = dir
            .file_name()
            .and_then(|s| s.to_str())
            .filter(|s| !s.is_empty())
            .unwrap_or("bag");
        let file = format!("{stem}_0.mcap");
        let path = dir.join(&file);
        let f = File::create(&path).map_err(|source| BagError::Write {
            path: path.display().to_string(),
            source,
        })?;
        let w = mcap::WriteOptions::new()
            .compression(None)
            .profile("ros2")
            .library("tandem-bag")
            .create(BufWriter::with_capacity(1 << 16, f))
            .map_err(|e| mcap_err(&path, e))?;
        Ok(Self {
            w,
            dir: dir.to_path_buf(),
            file,
            topics: Vec::new(),
            written: 0,
            skipped: 0,
            bytes: 0,
            max_bytes,
            first_ns: None,
            last_ns: 0,
            distro: distro.to_string(),
        })
    }

    /// Declare a topic: its fully qualified name, ROS 2 type name (`nav_msgs/msg/Odometry`),
    /// `ros2msg` definition and RIHS01 hash.
    pub fn add_topic(
        &mut self,
        name: &str,
        type_name: &str,
        definition: &str,
        type_hash: &str,
    ) -> Result<TopicId, BagError> {
        let path = self.dir.join(&self.file);
        let schema = self
            .w
            .add_schema(type_name, "ros2msg", definition.as_bytes())
            .map_err(|e| mcap_err(&path, e))?;
        let mut meta = BTreeMap::new();
        meta.insert("offered_qos_profiles".to_string(), String::new());
        meta.insert("topic_type_hash".to_string(), type_hash.to_string());
        let id = self
            .w
            .add_channel(schema, name, "cdr", &meta)
            .map_err(|e| mcap_err(&path, e))?;
        self.topics.push(Topic {
            name: name.to_string(),
            type_name: type_name.to_string(),
            type_hash: type_hash.to_string(),
            count: 0,
            sequence: 0,
        });
        Ok(TopicId {
            channel: id,
            index: self.topics.len() - 1,
        })
    }

    /// Write one CDR message on a declared topic, logged at `log_time_ns` (ns since the
    /// Unix epoch); past the file's cap it is counted as skipped.
    pub fn write(&mut self, topic: TopicId, log_time_ns: u64, cdr: &[u8]) -> Result<(), BagError> {
        let path = self.dir.join(&self.file);
        let Some(t) = self.topics.get_mut(topic.index) else {
            return Err(mcap_err(&path, "unknown topic"));
        };
        // A message record is its payload and 31 bytes of header.
        let size = cdr.len() as u64 + 31;
        if self.bytes + size > self.max_bytes {
            self.skipped += 1;
            return Ok(());
        }
        self.bytes += size;
        t.sequence = t.sequence.wrapping_add(1);
        t.count += 1;
        let header = mcap::records::MessageHeader {
            channel_id: topic.channel,
            sequence: t.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.w
            .write_to_known_channel(&header, cdr)
            .map_err(|e| mcap_err(&path, e))?;
        self.written += 1;
        self.first_ns = Some(self.first_ns.map_or(log_time_ns, |f| f.min(log_time_ns)));
        self.last_ns = self.last_ns.max(log_time_ns);
        Ok(())
    }

    /// Finish the MCAP file (summary, index) and write `metadata.yaml`.
    pub fn finish(mut self) -> Result<BagSummary, BagError> {
        let path = self.dir.join(&self.file);
        self.w.finish().map_err(|e| mcap_err(&path, e))?;
        let start = self.first_ns.unwrap_or(0);
        let duration = self.last_ns.saturating_sub(start);
        let mut y = String::new();
        let _ = writeln!(y, "rosbag2_bagfile_information:");
        let _ = writeln!(y, "  version: 9");
        let _ = writeln!(y, "  storage_identifier: mcap");
        let _ = writeln!(y, "  duration:\n    nanoseconds: {duration}");
        let _ = writeln!(y, "  starting_time:\n    nanoseconds_since_epoch: {start}");
        let _ = writeln!(y, "  message_count: {}", self.written);
        let _ = writeln!(y, "  topics_with_message_count:");
        for t in &self.topics {
            let _ = writeln!(y, "    - topic_metadata:");
            let _ = writeln!(y, "        name: {}", t.name);
            let _ = writeln!(y, "        type: {}", t.type_name);
            let _ = writeln!(y, "        serialization_format: cdr");
            let _ = writeln!(y, "        offered_qos_profiles: \"\"");
            let _ = writeln!(y, "        type_description_hash: {}", t.type_hash);
            let _ = writeln!(y, "      message_count: {}", t.count);
        }
        let _ = writeln!(y, "  compression_format: \"\"");
        let _ = writeln!(y, "  compression_mode: \"\"");
        let _ = writeln!(y, "  relative_file_paths:\n    - {}", self.file);
        let _ = writeln!(y, "  files:");
        let _ = writeln!(y, "    - path: {}", self.file);
        let _ = writeln!(
            y,
            "      starting_time:\n        nanoseconds_since_epoch: {start}"
        );
        let _ = writeln!(y, "      duration:\n        nanoseconds: {duration}");
        let _ = writeln!(y, "      message_count: {}", self.written);
        let _ = writeln!(y, "  custom_data: ~");
        let _ = writeln!(y, "  ros_distro: {}", self.distro);
        let meta = self.dir.join("metadata.yaml");
        std::fs::write(&meta, y).map_err(|source| BagError::Write {
            path: meta.display().to_string(),
            source,
        })?;
        Ok(BagSummary {
            mcap: path,
            dir: self.dir.clone(),
            messages: self.written,
            skipped: self.skipped,
            topics: self
                .topics
                .iter()
                .map(|t| (t.name.clone(), t.count))
                .collect(),
        })
    }
}
