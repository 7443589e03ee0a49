//! An MCAP bag read as a stream into an input and an output series.
//!
//! MCAP (<https://mcap.dev/spec>) is a sequence of records after an 8-byte magic
//! (`\x89MCAP0\r\n`). rosbag2 and other writers group the Schema, Channel and Message
//! records into Chunk records, compressed with zstd or lz4 or not at all. The file is read
//! through [`mcap::sans_io::LinearReader`] from a buffered file handle, never whole into
//! memory: the reader buffers one record at a time, and each chunk is decompressed into one
//! buffer, both within [`Limits::max_chunk_bytes`]. Only the samples of the two selected
//! series are kept (16 bytes each, at most [`Limits::max_messages`] per series), so memory is
//! bounded by about `2 × max_chunk_bytes + 32 × max_messages` bytes whatever the bag holds.
//! Chunks are decompressed with pure-Rust decoders (`ruzstd`, `lz4_flex`) and their CRC is
//! checked when the writer stored one.
//!
//! Each channel on a selected topic is decoded from its own `ros2msg` schema
//! ([`Schema`]), so any message type is read. Time is the MCAP log time (nanoseconds, when
//! the recorder received the message) or the message's `header.stamp`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use mcap::records::{op, Record};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::schema::{clip, FieldPath, Schema};
use crate::BagError;

/// Largest bag read \[bytes\] (1 GiB, as the CSV cap of `tandem-ident`).
pub const MAX_BAG_BYTES: u64 = 1 << 30;
/// Most messages kept per selected series (10^7, as the CSV row cap of `tandem-ident`).
pub const MAX_MESSAGES: usize = 10_000_000;
/// Largest record, compressed chunk or decompressed chunk \[bytes\] (256 MiB; rosbag2 and
/// the MCAP writers make chunks of about 1 MiB).
pub const MAX_CHUNK_BYTES: usize = 256 << 20;

/// Largest magnitude accepted for a sample value, the same as `tandem-ident`'s
/// `MAX_ABS_VALUE` (squares and sums of squares of 1e7 such values stay finite).
pub const MAX_ABS_VALUE: f64 = 1e100;

/// The MCAP magic, at the start and at the end of a file (MCAP spec, "Magic").
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Caps on what a bag may make this reader hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Largest file read \[bytes\].
    pub max_bytes: u64,
    /// Most samples kept per series.
    pub max_messages: usize,
    /// Largest record or chunk, compressed or not \[bytes\].
    pub max_chunk_bytes: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_bytes: MAX_BAG_BYTES,
            max_messages: MAX_MESSAGES,
            max_chunk_bytes: MAX_CHUNK_BYTES,
        }
    }
}

/// Where each sample's time comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeSource {
    /// The MCAP log time: when the recorder received the message.
    #[default]
    Log,
    /// The message's `header.stamp` (`std_msgs/Header`), for types that have one; the log
    /// time for the others (with a warning).
    Header,
}

impl TimeSource {
    /// Parse `log` or `header`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "log" => Some(Self::Log),
            "header" => Some(Self::Header),
            _ => None,
        }
    }
}

/// One series: a topic and a numeric field path in its messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeriesSpec {
    /// Topic, `/joint_states`.
    pub topic: String,
    /// Field path, `velocity[1]` or `twist.twist.linear.x` (see [`Schema::path`]).
    pub field: String,
}

impl SeriesSpec {
    /// Parse `/topic:field`; the topic starts with `/` (ROS 2 fully qualified name).
    pub fn parse(s: &str) -> Result<Self, BagError> {
        let bad = || BagError::Spec(clip(s));
        let (topic, field) = s.rsplit_once(':').ok_or_else(bad)?;
        if topic.len() < 2 || !topic.starts_with('/') || field.is_empty() {
            return Err(bad());
        }
        Ok(Self {
            topic: topic.into(),
            field: field.into(),
        })
    }
}

impl std::fmt::Display for SeriesSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.topic, self.field)
    }
}

/// Input and output on the output's sample times.
#[derive(Debug, Clone, PartialEq)]
pub struct BagSeries {
    /// Sample times \[s\] from the first kept output sample, strictly increasing.
    pub time: Vec<f64>,
    /// Time of that first kept output sample \[ns since the Unix epoch\], on the clock of
    /// the time source (log time or header stamp): `time[i]` is `(t_i − first_ns) / 1e9`.
    pub first_ns: i64,
    /// Input, held (zero-order) from its latest sample at or before each time.
    pub input: Vec<f64>,
    /// How late the hold shows the input's changes, on average \[s\]: each change (a sample
    /// whose value differs from the one before; repeats are not changes) is held from the
    /// first output time at or after it, and the lags are weighed by the size of the change
    /// (0 when the input never changes). A model fitted to the held series sees
    /// the input this much late, so its dead time comes out short by as much. Commands and
    /// measurements at the same rate on different instants (a controller's commands and a
    /// robot's joint states) make it the constant phase between them, up to one period.
    pub input_lag_s: f64,
    /// Output.
    pub output: Vec<f64>,
    /// Each output sample's `header.stamp` \[ns since the Unix epoch\] (none when the
    /// output's type has no header): the robot's time of the measurement, whatever the time
    /// source. A difference quotient of positions wants these intervals, not the log
    /// times', which carry the transport's jitter.
    pub output_stamps_ns: Option<Vec<i64>>,
    /// The input's message type.
    pub input_type: String,
    /// The output's message type.
    pub output_type: String,
    /// Input samples read.
    pub input_samples: usize,
    /// Output samples read.
    pub output_samples: usize,
    /// Output samples dropped because no input had arrived yet.
    pub dropped_before_input: usize,
    /// What the reader skipped or assumed, one line each.
    pub warnings: Vec<String>,
}

/// The MCAP file of `path`: the path itself, or for a rosbag2 directory (`metadata.yaml`
/// beside `NAME_0.mcap`), the one `.mcap` file in it.
pub fn bag_file(path: &Path) -> Result<std::path::PathBuf, BagError> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let io = |source| BagError::Io {
        path: path.display().to_string(),
        source,
    };
    let mut found = Vec::new();
    for e in std::fs::read_dir(path).map_err(io)? {
        let p = e.map_err(io)?.path();
        if p.is_file()
            && p.extension()
                .is_some_and(|x| x.eq_ignore_ascii_case("mcap"))
        {
            found.push(p);
        }
    }
    match found.len() {
        1 => Ok(found.remove(0)),
        n => Err(BagError::TooFew(format!(
            "{}: a directory with {n} .mcap files (a rosbag2 directory has one; give the file)",
            path.display()
        ))),
    }
}

/// Whether `path` is an MCAP file: it starts with the MCAP magic, or (for a file too short
/// or damaged to tell) its name ends in `.mcap`. A directory is taken for a rosbag2 bag
/// (see [`bag_file`]).
pub fn is_mcap(path: &Path) -> Result<bool, BagError> {
    if path.is_dir() {
        return Ok(true);
    }
    let ext = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    let mut head = [0u8; 8];
    let mut f = File::open(path).map_err(|source| BagError::Io {
        path: path.display().to_string(),
        source,
    })?;
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(source) => {
                return Err(BagError::Io {
                    path: path.display().to_string(),
                    source,
                })
            }
        }
    }
    Ok(ext || &head[..n] == MAGIC)
}

/// A selected series on one channel: its schema and the paths to read.
struct Sel {
    role: usize,
    topic: String,
    schema: Schema,
    value: FieldPath,
    stamp: Option<(FieldPath, FieldPath)>,
    /// The stamp is the sample's time (else the log time is, and the stamp rides along).
    use_stamp: bool,
    index: u64,
}

/// Samples of one series.
#[derive(Default)]
struct Samples {
    tv: Vec<(i64, f64)>,
    /// Each sample's `header.stamp` \[ns\], when its type has one (whatever the time source).
    stamps: Vec<Option<i64>>,
    type_name: String,
    channels: usize,
    missing: u64,
    non_finite: u64,
    log_time_fallback: bool,
}

struct State<'a> {
    path: String,
    specs: [&'a SeriesSpec; 2],
    time: TimeSource,
    limits: Limits,
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    channels: BTreeMap<u16, Vec<Sel>>,
    topics: BTreeMap<String, String>,
    samples: [Samples; 2],
    messages: u64,
    past_data_end: bool,
}

impl State<'_> {
    fn mcap_err(&self, e: &mcap::McapError) -> BagError {
        let why = match e {
            mcap::McapError::UnexpectedEof => "it ends inside a record: truncated, as a recording that was not closed is; `mcap recover` repairs such files".into(),
            e => e.to_string(),
        };
        BagError::Mcap {
            path: self.path.clone(),
            why,
            messages: self.messages,
        }
    }

    fn chunk_err(&self, why: String) -> BagError {
        BagError::Chunk {
            path: self.path.clone(),
            why,
            messages: self.messages,
        }
    }

    /// One record of the data section (or of a chunk).
    fn record(&mut self, opcode: u8, body: &[u8], in_chunk: bool) -> Result<(), BagError> {
        if self.past_data_end {
            return Ok(());
        }
        match opcode {
            op::SCHEMA | op::CHANNEL | op::MESSAGE => {}
            op::CHUNK if !in_chunk => {}
            op::DATA_END if !in_chunk => {
                // The summary section after it repeats schemas and channels.
                self.past_data_end = true;
                return Ok(());
            }
            _ => return Ok(()),
        }
        let rec = mcap::parse_record(opcode, body).map_err(|e| self.mcap_err(&e))?;
        match rec {
            Record::Schema { header, data } => {
                self.schemas
                    .entry(header.id)
                    .or_insert_with(|| (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(ch) => self.channel(ch)?,
            Record::Message { header, data } => {
                self.messages += 1;
                if let Some(sels) = self.channels.get_mut(&header.channel_id) {
                    for s in sels.iter_mut() {
                        message(s, &mut self.samples, self.limits, header.log_time, &data)?;
                    }
                }
            }
            Record::Chunk { header, data } => {
                let buf = decompress(
                    &header.compression,
                    &data,
                    header.uncompressed_size,
                    self.limits.max_chunk_bytes,
                )
                .map_err(|why| self.chunk_err(why))?;
                if header.uncompressed_crc != 0 {
                    let crc = crc32fast::hash(&buf);
                    if crc != header.uncompressed_crc {
                        return Err(self.chunk_err(format!(
                            "CRC {crc:08x} of the decompressed records, {:08x} stored",
                            header.uncompressed_crc
                        )));
                    }
                }
                let mut rest: &[u8] = &buf;
                while !rest.is_empty() {
                    let (op, body, tail) = split_record(rest).ok_or_else(|| {
                        self.chunk_err("a record runs past the end of its chunk".into())
                    })?;
                    self.record(op, body, true)?;
                    rest = tail;
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// A channel: list it, and if its topic is selected, resolve the schema and the paths.
    fn channel(&mut self, ch: mcap::records::Channel) -> Result<(), BagError> {
        if self.channels.contains_key(&ch.id) {
            return Ok(());
        }
        let schema = self.schemas.get(&ch.schema_id);
        let type_name = schema.map_or_else(|| "no schema".to_string(), |s| s.0.clone());
        self.topics
            .entry(ch.topic.clone())
            .or_insert_with(|| type_name.clone());
        let mut sels = Vec::new();
        for role in 0..2 {
            let spec = self.specs[role];
            if spec.topic != ch.topic {
                continue;
            }
            let Some((name, encoding, data)) = schema else {
                return Err(BagError::Encoding {
                    topic: ch.topic.clone(),
                    schema_encoding: "(no schema)".into(),
                    message_encoding: ch.message_encoding.clone(),
                });
            };
            if encoding != "ros2msg" || ch.message_encoding != "cdr" {
                return Err(BagError::Encoding {
                    topic: ch.topic.clone(),
                    schema_encoding: clip(encoding),
                    message_encoding: clip(&ch.message_encoding),
                });
            }
            let text = std::str::from_utf8(data).map_err(|_| BagError::Schema {
                topic: ch.topic.clone(),
                type_name: clip(name),
                why: "the definition is not UTF-8 text".into(),
            })?;
            let schema = Schema::parse(name, text).map_err(|e| e.on_topic(&ch.topic))?;
            let value = schema
                .path(&spec.field)
                .map_err(|e| e.on_topic(&ch.topic))?;
            let stamp = match (
                schema.path("header.stamp.sec"),
                schema.path("header.stamp.nanosec"),
            ) {
                (Ok(s), Ok(ns)) => Some((s, ns)),
                _ => None,
            };
            let smp = &mut self.samples[role];
            smp.channels += 1;
            if smp.type_name.is_empty() {
                smp.type_name = schema.name().to_string();
            }
            if self.time == TimeSource::Header && stamp.is_none() {
                smp.log_time_fallback = true;
            }
            sels.push(Sel {
                role,
                topic: ch.topic.clone(),
                schema,
                value,
                stamp,
                use_stamp: self.time == TimeSource::Header,
                index: 0,
            });
        }
        self.channels.insert(ch.id, sels);
        Ok(())
    }
}

/// One message on a selected channel.
fn message(
    s: &mut Sel,
    samples: &mut [Samples; 2],
    limits: Limits,
    log_time: u64,
    data: &[u8],
) -> Result<(), BagError> {
    let index = s.index;
    s.index += 1;
    let smp = &mut samples[s.role];
    let decode = |e| BagError::Decode {
        topic: s.topic.clone(),
        index,
        type_name: s.schema.name().to_string(),
        source: Box::new(e),
    };
    let Some(v) = s.schema.read(&s.value, data).map_err(decode)? else {
        smp.missing += 1;
        return Ok(());
    };
    let stamp = match &s.stamp {
        None => None,
        Some((sec, ns)) => {
            let sec = s.schema.read(sec, data).map_err(decode)?;
            let ns = s.schema.read(ns, data).map_err(decode)?;
            match (sec, ns) {
                // int32 and uint32: exact in f64, and the sum fits in i64.
                (Some(sec), Some(ns)) => Some(sec as i64 * 1_000_000_000 + ns as i64),
                _ => None,
            }
        }
    };
    let t = if s.use_stamp && s.stamp.is_some() {
        stamp
    } else {
        i64::try_from(log_time).ok()
    };
    let Some(t) = t else {
        smp.missing += 1;
        return Ok(());
    };
    if !v.is_finite() {
        smp.non_finite += 1;
        return Ok(());
    }
    if v.abs() > MAX_ABS_VALUE {
        return Err(BagError::BadValue {
            topic: s.topic.clone(),
            index,
            time_s: t as f64 * 1e-9,
            value: v,
            max_abs: MAX_ABS_VALUE,
        });
    }
    if smp.tv.len() >= limits.max_messages {
        return Err(BagError::TooMany {
            topic: s.topic.clone(),
            max: limits.max_messages,
        });
    }
    smp.tv.push((t, v));
    smp.stamps.push(stamp);
    Ok(())
}

/// Split `opcode (u8), length (u64 LE), body` off the front of `b` (MCAP spec, "Records").
fn split_record(b: &[u8]) -> Option<(u8, &[u8], &[u8])> {
    let (&op, rest) = b.split_first()?;
    let (len, rest) = rest.split_first_chunk::<8>()?;
    let len = usize::try_from(u64::from_le_bytes(*len)).ok()?;
    (len <= rest.len()).then(|| (op, &rest[..len], &rest[len..]))
}

/// Decompress a chunk's records (MCAP spec, "Chunk": compression `""`, `zstd` or `lz4`).
fn decompress<'a>(
    compression: &str,
    data: &'a [u8],
    size: u64,
    limit: usize,
) -> Result<std::borrow::Cow<'a, [u8]>, String> {
    let n = usize::try_from(size)
        .ok()
        .filter(|&n| n <= limit)
        .ok_or_else(|| format!("uncompressed size {size} exceeds the cap of {limit} bytes"))?;
    let out = match compression {
        "" => return check_len(std::borrow::Cow::Borrowed(data), n),
        "zstd" => {
            let mut out = Vec::with_capacity(n);
            ruzstd::decoding::FrameDecoder::new()
                .decode_all_to_vec(data, &mut out)
                .map_err(|e| format!("zstd: {e}"))?;
            out
        }
        "lz4" => {
            let mut out = Vec::with_capacity(n);
            lz4_flex::frame::FrameDecoder::new(data)
                .take(size.saturating_add(1))
                .read_to_end(&mut out)
                .map_err(|e| format!("lz4: {e}"))?;
            out
        }
        other => {
            return Err(format!(
                "compression '{}' is not supported (zstd, lz4 and none are)",
                clip(other)
            ))
        }
    };
    check_len(std::borrow::Cow::Owned(out), n)
}

fn check_len(
    d: std::borrow::Cow<'_, [u8]>,
    n: usize,
) -> Result<std::borrow::Cow<'_, [u8]>, String> {
    if d.len() == n {
        Ok(d)
    } else {
        Err(format!(
            "decompressed to {} bytes, {n} stored in its header",
            d.len()
        ))
    }
}

/// Read `input` and `output` from the MCAP bag at `path` (a file, or a rosbag2 directory
/// holding one) and hold the input onto the output's sample times.
///
/// Both series are sorted by time (MCAP does not require file order to be time order).
/// Output samples before the first input sample are dropped, as are output samples at the
/// time of the previous one; times are made relative to the first kept output sample.
/// Fails with one line on: a file that is not a complete MCAP file (bad magic, truncated,
/// corrupt record or chunk), a topic the bag does not have (listing the topics), a field
/// its type does not have (listing the numeric fields), a message that does not decode, a
/// cap of [`Limits`] exceeded, fewer than 3 aligned samples.
pub fn read_series(
    path: &Path,
    input: &SeriesSpec,
    output: &SeriesSpec,
    time: TimeSource,
    limits: &Limits,
) -> Result<BagSeries, BagError> {
    if input == output {
        return Err(BagError::SameSeries(clip(&input.to_string())));
    }
    let path = &bag_file(path)?;
    let p = path.display().to_string();
    let io = |source| BagError::Io {
        path: p.clone(),
        source,
    };
    let file = File::open(path).map_err(io)?;
    if file.metadata().map_err(io)?.len() > limits.max_bytes {
        return Err(BagError::TooLarge {
            path: p,
            max: limits.max_bytes,
        });
    }
    let mut file = BufReader::with_capacity(1 << 16, file);
    let mut st = State {
        path: p.clone(),
        specs: [input, output],
        time,
        limits: *limits,
        schemas: BTreeMap::new(),
        channels: BTreeMap::new(),
        topics: BTreeMap::new(),
        samples: Default::default(),
        messages: 0,
        past_data_end: false,
    };
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_record_length_limit(limits.max_chunk_bytes),
    );
    let mut total: u64 = 0;
    while let Some(ev) = reader.next_event() {
        let ev = ev.map_err(|e| st.mcap_err(&e))?;
        match ev {
            LinearReadEvent::ReadRequest(need) => {
                // A hint; read in pieces of at most 1 MiB.
                let buf = reader.insert(need.clamp(1, 1 << 20));
                let k = loop {
                    match file.read(buf) {
                        Ok(k) => break k,
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                        Err(e) => return Err(io(e)),
                    }
                };
                total += k as u64;
                if total > limits.max_bytes {
                    return Err(BagError::TooLarge {
                        path: p,
                        max: limits.max_bytes,
                    });
                }
                reader.notify_read(k);
            }
            LinearReadEvent::Record { opcode, data } => {
                st.record(opcode, data, false)?;
            }
        }
    }
    finish(st, input, output)
}

fn finish(st: State<'_>, input: &SeriesSpec, output: &SeriesSpec) -> Result<BagSeries, BagError> {
    for (spec, smp) in st.specs.iter().zip(&st.samples) {
        if smp.channels == 0 {
            return Err(BagError::NoTopic {
                path: st.path.clone(),
                topic: clip(&spec.topic),
                known: st
                    .topics
                    .iter()
                    .map(|(t, ty)| format!("{t} ({ty})"))
                    .collect(),
            });
        }
    }
    for (spec, smp) in st.specs.iter().zip(&st.samples) {
        if smp.tv.is_empty() {
            return Err(BagError::TooFew(if smp.missing > 0 {
                format!(
                    "{}: none of the {} messages on {} has {} (their sequences are shorter)",
                    st.path, smp.missing, spec.topic, spec.field
                )
            } else if smp.non_finite > 0 {
                format!(
                    "{}: {} on {} is NaN or infinite in every message",
                    st.path, spec.field, spec.topic
                )
            } else {
                format!("{}: no messages on {}", st.path, spec.topic)
            }));
        }
    }
    let mut warnings = Vec::new();
    for (spec, smp) in st.specs.iter().zip(&st.samples) {
        if smp.log_time_fallback {
            warnings.push(format!(
                "{} ({}) has no header.stamp: its log time is used",
                spec.topic, smp.type_name
            ));
        }
        if smp.missing > 0 {
            warnings.push(format!(
                "{} messages on {} have no {} (a shorter sequence) and were skipped",
                smp.missing, spec.topic, spec.field
            ));
        }
        if smp.non_finite > 0 {
            warnings.push(format!(
                "{} messages on {} have a NaN or infinite {} and were skipped",
                smp.non_finite, spec.topic, spec.field
            ));
        }
    }
    let [mut u, mut y] = st.samples;
    u.tv.sort_by_key(|s| s.0);
    // The output's stamps follow its samples through the sort.
    let mut ys: Vec<((i64, f64), Option<i64>)> = y.tv.drain(..).zip(y.stamps.drain(..)).collect();
    ys.sort_by_key(|s| s.0 .0);
    (y.tv, y.stamps) = ys.into_iter().unzip();
    let a = hold(&u.tv, &y.tv);
    let output_stamps_ns: Option<Vec<i64>> = a.kept.iter().map(|&i| y.stamps[i]).collect();
    if a.dropped_before > 0 {
        warnings.push(format!(
            "{} samples of {output} came before the first sample of {input} and were dropped",
            a.dropped_before
        ));
    }
    if a.dropped_same_time > 0 {
        warnings.push(format!(
            "{} samples of {output} had the time of the sample before and were dropped",
            a.dropped_same_time
        ));
    }
    if a.time.len() < 3 {
        return Err(BagError::TooFew(format!(
            "{}: {} aligned samples of {output} and {input} ({} and {} read; {} output samples before the first input)",
            st.path,
            a.time.len(),
            y.tv.len(),
            u.tv.len(),
            a.dropped_before
        )));
    }
    Ok(BagSeries {
        first_ns: a.first_ns,
        time: a.time,
        input: a.input,
        input_lag_s: a.input_lag_s,
        output: a.output,
        output_stamps_ns,
        input_type: u.type_name,
        output_type: y.type_name,
        input_samples: u.tv.len(),
        output_samples: y.tv.len(),
        dropped_before_input: a.dropped_before,
        warnings,
    })
}

/// The result of [`hold`].
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Held {
    pub(crate) time: Vec<f64>,
    pub(crate) input: Vec<f64>,
    pub(crate) output: Vec<f64>,
    pub(crate) first_ns: i64,
    pub(crate) input_lag_s: f64,
    /// Indices in `y` of the kept output samples.
    pub(crate) kept: Vec<usize>,
    pub(crate) dropped_before: usize,
    pub(crate) dropped_same_time: usize,
}

/// Zero-order hold of `u` onto the times of `y` (both sorted, times in ns): at each output
/// time, the latest input at or before it. Output samples before the first input, and at the
/// time of the previous kept sample, are dropped. Times in seconds from the first kept one.
/// Also the lag the hold gives the input ([`BagSeries::input_lag_s`]).
pub(crate) fn hold(u: &[(i64, f64)], y: &[(i64, f64)]) -> Held {
    let mut h = Held::default();
    let mut j = 0usize;
    let mut t0: Option<i64> = None;
    let mut last: Option<i64> = None;
    let (mut changed_at, mut lag_w, mut w_sum) = (0i64, 0.0, 0.0);
    for (i, &(t, yv)) in y.iter().enumerate() {
        while j < u.len() && u[j].0 <= t {
            // When the input took the value it holds: a repeat of a value is no change.
            if j == 0 || u[j].1 != u[j - 1].1 {
                changed_at = u[j].0;
            }
            j += 1;
        }
        if j == 0 {
            h.dropped_before += 1;
            continue;
        }
        if last == Some(t) {
            h.dropped_same_time += 1;
            continue;
        }
        last = Some(t);
        let origin = *t0.get_or_insert(t);
        h.first_ns = origin;
        // Differences of i64 nanoseconds: exact; one correctly rounded division to seconds.
        h.time.push((t as i128 - origin as i128) as f64 / 1e9);
        let uv = u[j - 1].1;
        // A new value, taken at changed_at, shows from t: weigh its lag by its change.
        if let Some(&prev) = h.input.last() {
            if uv != prev {
                let w = (uv - prev).abs();
                lag_w += w * (t as i128 - changed_at as i128) as f64 / 1e9;
                w_sum += w;
            }
        }
        h.input.push(uv);
        h.output.push(yv);
        h.kept.push(i);
    }
    if w_sum > 0.0 {
        h.input_lag_s = lag_w / w_sum;
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hold_takes_the_latest_input_at_or_before_each_output() {
        // Inputs at 10, 25, 40 ns; outputs every 10 ns from 0.
        let u = [(10, 1.0), (25, 2.0), (40, 3.0)];
        let y: Vec<(i64, f64)> = (0..6).map(|k| (10 * k, k as f64)).collect();
        let h = hold(&u, &y);
        // 0 is before any input: dropped. 10 sees 1 (at-or-before), 20 still 1, 30 sees 2,
        // 40 sees 3, 50 holds 3.
        assert_eq!(h.dropped_before, 1);
        assert_eq!(h.input, [1.0, 1.0, 2.0, 3.0, 3.0]);
        assert_eq!(h.output, [1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(h.time, [0.0, 1e-8, 2e-8, 3e-8, 4e-8]);
        // Repeated output times: the first is kept.
        let h = hold(&u, &[(10, 1.0), (10, 2.0), (20, 3.0)]);
        assert_eq!(h.output, [1.0, 3.0]);
        assert_eq!(h.dropped_same_time, 1);
        // No input at all: everything dropped.
        assert_eq!(hold(&[], &y).dropped_before, 6);
    }

    #[test]
    fn the_hold_lag_is_the_change_weighted_delay_of_each_shown_input() {
        // Outputs every 10 ns. Input 0 at 0; 2 at 14 (shown at 20: lag 6); 2 again at 24
        // (no change); 1 at 33 and 5 at 36 (only 5 is shown, at 40: lag 4, change 3).
        let u = [(0, 0.0), (14, 2.0), (24, 2.0), (33, 1.0), (36, 5.0)];
        let y: Vec<(i64, f64)> = (0..6).map(|k| (10 * k, 0.0)).collect();
        let h = hold(&u, &y);
        assert_eq!(h.input, [0.0, 0.0, 2.0, 2.0, 5.0, 5.0]);
        let want = (2.0 * 6e-9 + 3.0 * 4e-9) / 5.0;
        assert!((h.input_lag_s - want).abs() < 1e-21, "{}", h.input_lag_s);
        // A constant input: no lag.
        assert_eq!(hold(&[(0, 1.0), (15, 1.0)], &y).input_lag_s, 0.0);
        // A change repeated before it shows (commands sent every period, value unchanged):
        // the lag runs from the change, 14 to 20, not from the repeat at 18.
        let h = hold(&[(0, 0.0), (14, 2.0), (18, 2.0)], &y);
        assert!((h.input_lag_s - 6e-9).abs() < 1e-21, "{}", h.input_lag_s);
    }

    #[test]
    fn hold_keeps_nanosecond_precision_at_epoch_times() {
        // 2026 in ns since 1970: an f64 of seconds would resolve only ~0.2 us.
        let e = 1_797_000_000_000_000_000i64;
        let h = hold(
            &[(e, 1.0)],
            &[(e + 1, 0.0), (e + 2, 0.0), (e + 1_000_000_003, 0.0)],
        );
        assert_eq!(h.time, [0.0, 1e-9, 1.000000002]);
    }

    #[test]
    fn series_specs() {
        let s = SeriesSpec::parse("/joint_states:velocity[1]").unwrap();
        assert_eq!(
            (s.topic.as_str(), s.field.as_str()),
            ("/joint_states", "velocity[1]")
        );
        assert_eq!(s.to_string(), "/joint_states:velocity[1]");
        let s = SeriesSpec::parse("/r1/odom:twist.twist.linear.x").unwrap();
        assert_eq!(s.topic, "/r1/odom");
        for bad in ["joint_states:velocity", "/x", "/x:", ":y", "/:y", ""] {
            assert!(
                matches!(SeriesSpec::parse(bad), Err(BagError::Spec(_))),
                "{bad}"
            );
        }
        assert_eq!(TimeSource::parse("header"), Some(TimeSource::Header));
        assert_eq!(TimeSource::parse("Log"), None);
    }

    #[test]
    fn split_record_bounds_lengths() {
        let mut b = vec![5u8];
        b.extend_from_slice(&3u64.to_le_bytes());
        b.extend_from_slice(&[1, 2, 3, 9]);
        let (op, body, rest) = split_record(&b).unwrap();
        assert_eq!((op, body, rest), (5, &[1u8, 2, 3][..], &[9u8][..]));
        b[1..9].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(split_record(&b).is_none());
        assert!(split_record(&b[..5]).is_none());
    }

    #[test]
    fn decompression_checks_sizes_and_names() {
        assert!(decompress("", b"abc", 3, 10).is_ok());
        assert!(decompress("", b"abc", 4, 10).is_err());
        assert!(decompress("", b"abc", 11, 10).unwrap_err().contains("cap"));
        assert!(decompress("bz2", b"abc", 3, 10)
            .unwrap_err()
            .contains("bz2"));
        assert!(decompress("zstd", b"not zstd", 3, 10).is_err());
        assert!(decompress("lz4", b"not lz4", 3, 10).is_err());
    }
}
