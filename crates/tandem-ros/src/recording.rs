//! A rosbag2 recording written by a thread of its own from a bounded queue: a full queue
//! drops and counts, it never blocks the node's control loop. The formation node and the
//! identification experiment record through it.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::{Arc, Mutex, PoisonError};

use crate::wire::msg::RosMessage;
use crate::RosError;

/// One recorded message: the recording's topic index, its log time \[ns\], its CDR bytes.
type Recorded = (usize, u64, Vec<u8>);

type RecordThread = std::thread::JoinHandle<Result<tandem_bag::BagSummary, tandem_bag::BagError>>;

/// Messages the recording queue holds before it drops (a few seconds of a large fleet).
pub const RECORD_QUEUE: usize = 8192;

/// A topic to declare in a recording: its name, type, `ros2msg` definition and type hash.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordTopic {
    /// Fully qualified topic name.
    pub topic: String,
    /// ROS 2 type name (`sensor_msgs/msg/JointState`).
    pub type_name: &'static str,
    /// Its `ros2msg` definition.
    pub definition: String,
    /// Its RIHS01 type hash.
    pub hash: String,
}

impl RecordTopic {
    /// The topic `topic` of message type `M`.
    #[must_use]
    pub fn of<M: RosMessage>(topic: &str) -> Self {
        Self {
            topic: topic.to_string(),
            type_name: M::TYPE_NAME,
            definition: M::msg_definition(),
            hash: M::type_hash(),
        }
    }
}

/// A recording in progress (see the module documentation).
pub struct Recording {
    tx: Mutex<Option<SyncSender<Recorded>>>,
    lost: AtomicU64,
    thread: Mutex<Option<RecordThread>>,
}

/// Wall-clock time \[ns\] since the Unix epoch (0 before it).
#[must_use]
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

impl Recording {
    /// Create the bag directory `dir` (which must not exist) and declare `topics`; index `i`
    /// of `topics` is the index [`Recording::record`] takes (`None`: a slot not recorded).
    pub fn start(
        dir: &Path,
        distro: &str,
        topics: Vec<Option<RecordTopic>>,
    ) -> Result<Arc<Self>, RosError> {
        let bag_err = |e: tandem_bag::BagError| RosError::Record(e.to_string());
        let mut w = tandem_bag::BagWriter::create(dir, distro, tandem_bag::MAX_RECORD_BYTES)
            .map_err(bag_err)?;
        let ids = topics
            .iter()
            .map(|t| {
                t.as_ref()
                    .map(|t| w.add_topic(&t.topic, t.type_name, &t.definition, &t.hash))
                    .transpose()
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(bag_err)?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<Recorded>(RECORD_QUEUE);
        let thread = std::thread::spawn(move || {
            while let Ok((topic, t, bytes)) = rx.recv() {
                if let Some(Some(id)) = ids.get(topic) {
                    w.write(*id, t, &bytes)?;
                }
            }
            w.finish()
        });
        Ok(Arc::new(Self {
            tx: Mutex::new(Some(tx)),
            lost: AtomicU64::new(0),
            thread: Mutex::new(Some(thread)),
        }))
    }

    /// Queue a message of topic index `topic`, logged now (dropped and counted when the
    /// queue is full or the recording finished).
    pub fn record(&self, topic: usize, bytes: Vec<u8>) {
        let tx = self.tx.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(tx) = tx.as_ref() {
            if tx.try_send((topic, now_ns(), bytes)).is_err() {
                self.lost.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Close the recording: the queue drained, the MCAP file and `metadata.yaml` written
    /// (later messages are not recorded); the summary and the messages lost.
    pub fn finish(&self) -> Result<(tandem_bag::BagSummary, u64), RosError> {
        drop(
            self.tx
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .take(),
        );
        let thread = self
            .thread
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
            .ok_or_else(|| RosError::Record("the recording is already finished".into()))?;
        let summary = thread
            .join()
            .map_err(|_| RosError::Record("the recording thread failed".into()))?
            .map_err(|e| RosError::Record(e.to_string()))?;
        Ok((summary, self.lost.load(Ordering::Relaxed)))
    }
}
