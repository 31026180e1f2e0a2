//! Writing a rosbag2 bag directory: `.mcap` files split by size or duration, like
//! `ros2 bag record -b` and `-d`, and `metadata.yaml` written when the bag is finished.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use wgail_msgs::{cdr, definitions, RosMessage};

use crate::mcap_writer::{ChannelId, Ros2McapWriter, Stamps};
use crate::metadata::{
    BagInfo, Duration, FileInfo, MetadataFile, StartingTime, TopicMetadata, TopicWithCount, METADATA_VERSION,
};
use crate::qos::{offered_qos_yaml, QosProfile};
use crate::BagError;

/// When to start a new `.mcap` file; `None` means never.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SplitPolicy {
    pub max_file_bytes: Option<u64>,
    pub max_file_duration_ns: Option<u64>,
}

/// A topic of the bag being written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicId(usize);

struct Topic {
    name: String,
    type_name: String,
    schema_text: String,
    qos: Vec<QosProfile>,
    message_count: u64,
    /// Its channel in the open file, added on first use.
    channel: Option<ChannelId>,
    /// Written again at the start of every new file, so each file stands on its own.
    carried: Vec<(Stamps, Vec<u8>)>,
}

/// A `Write + Seek` that tells, through `len`, how far the file has grown.
struct Counted {
    inner: BufWriter<File>,
    len: Arc<AtomicU64>,
    position: u64,
}

impl Write for Counted {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.position += n as u64;
        self.len.fetch_max(self.position, Ordering::Relaxed);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl Seek for Counted {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.position = self.inner.seek(to)?;
        Ok(self.position)
    }
}

struct OpenFile {
    writer: Ros2McapWriter<Counted>,
    len: Arc<AtomicU64>,
    info: FileInfo,
    first_log_time: Option<u64>,
    last_log_time: u64,
}

/// Writes one bag directory.
pub struct BagWriter {
    dir: PathBuf,
    split: SplitPolicy,
    topics: Vec<Topic>,
    open: Option<OpenFile>,
    closed: Vec<FileInfo>,
}

impl BagWriter {
    /// Creates the bag directory `dir`, which must not exist or be empty.
    pub fn create(dir: impl Into<PathBuf>, split: SplitPolicy) -> Result<Self, BagError> {
        let dir = dir.into();
        if dir.exists() && std::fs::read_dir(&dir).map_err(BagError::io(&dir))?.next().is_some() {
            return Err(BagError::OutputExists(dir));
        }
        std::fs::create_dir_all(&dir).map_err(BagError::io(&dir))?;
        Ok(BagWriter { dir, split, topics: Vec::new(), open: None, closed: Vec::new() })
    }

    /// Adds a topic of message type `T`, with the QoS its publishers offered.
    pub fn add_topic<T: RosMessage>(&mut self, name: &str, qos: &[QosProfile]) -> Result<TopicId, BagError> {
        self.add_topic_named(name, &T::type_name(), qos)
    }

    /// Adds a topic by type name (`pkg/msg/Name`), which wgail-msgs must define.
    pub fn add_topic_named(&mut self, name: &str, type_name: &str, qos: &[QosProfile]) -> Result<TopicId, BagError> {
        let schema_text = definitions::schema_text(type_name)?;
        let type_name = definitions::message_file(type_name).map(|f| format!("{}/msg/{}", f.package, f.name))?;
        self.topics.push(Topic {
            name: name.to_owned(),
            type_name,
            schema_text,
            qos: qos.to_vec(),
            message_count: 0,
            channel: None,
            carried: Vec::new(),
        });
        Ok(TopicId(self.topics.len() - 1))
    }

    /// Messages of `topic` to repeat at the start of every later file (e.g. the env spec, or
    /// the start event of the open demonstration). Replaces what was carried before.
    pub fn carry(&mut self, topic: TopicId, messages: Vec<(Stamps, Vec<u8>)>) {
        self.topics[topic.0].carried = messages;
    }

    /// Writes a serialized CDR payload as it came off the wire.
    pub fn write_serialized(&mut self, topic: TopicId, stamps: Stamps, payload: &[u8]) -> Result<(), BagError> {
        self.split_if_due(stamps.log_time)?;
        if self.open.is_none() {
            self.open_next_file(stamps.log_time)?;
        }
        self.write_into_open(topic, stamps, payload)
    }

    /// Serializes `message` as CDR and writes it.
    pub fn write<T: RosMessage>(&mut self, topic: TopicId, stamps: Stamps, message: &T) -> Result<(), BagError> {
        self.write_serialized(topic, stamps, &cdr::encode(message)?)
    }

    /// Ends the open chunk and writes it to disk (the recorder calls this on a bounded interval).
    pub fn flush(&mut self) -> Result<(), BagError> {
        match &mut self.open {
            Some(open) => open.writer.flush(),
            None => Ok(()),
        }
    }

    fn write_into_open(&mut self, topic: TopicId, stamps: Stamps, payload: &[u8]) -> Result<(), BagError> {
        let open = self.open.as_mut().expect("a file is open");
        let entry = &mut self.topics[topic.0];
        let channel = match entry.channel {
            Some(channel) => channel,
            None => {
                let metadata = BTreeMap::from([("offered_qos_profiles".to_owned(), offered_qos_yaml(&entry.qos))]);
                let channel =
                    open.writer.add_channel_raw(&entry.name, &entry.type_name, &entry.schema_text, &metadata)?;
                entry.channel = Some(channel);
                channel
            }
        };
        open.writer.write_serialized(channel, stamps, payload)?;
        entry.message_count += 1;
        open.info.message_count += 1;
        open.first_log_time.get_or_insert(stamps.log_time);
        open.last_log_time = open.last_log_time.max(stamps.log_time);
        Ok(())
    }

    fn split_if_due(&mut self, log_time: u64) -> Result<(), BagError> {
        let Some(open) = &self.open else { return Ok(()) };
        let too_big = self.split.max_file_bytes.is_some_and(|max| open.len.load(Ordering::Relaxed) >= max);
        let too_long = self
            .split
            .max_file_duration_ns
            .is_some_and(|max| open.first_log_time.is_some_and(|first| log_time.saturating_sub(first) >= max));
        if too_big || too_long {
            self.close_open_file()?;
            self.open_next_file(log_time)?;
        }
        Ok(())
    }

    fn open_next_file(&mut self, log_time: u64) -> Result<(), BagError> {
        let stem = self.dir.file_name().map_or_else(|| "bag".to_owned(), |n| n.to_string_lossy().into_owned());
        let name = format!("{stem}_{}.mcap", self.closed.len());
        let path = self.dir.join(&name);
        let file = File::create(&path).map_err(BagError::io(&path))?;
        let len = Arc::new(AtomicU64::new(0));
        let counted = Counted { inner: BufWriter::new(file), len: Arc::clone(&len), position: 0 };
        let info = FileInfo {
            path: name,
            starting_time: StartingTime::default(),
            duration: Duration::default(),
            message_count: 0,
        };
        // The file grows a chunk at a time, so chunks must be well under the split size.
        let chunk_size = self.split.max_file_bytes.map_or(Ros2McapWriter::<Counted>::CHUNK_SIZE, |max| {
            (max / 4).clamp(4 * 1024, Ros2McapWriter::<Counted>::CHUNK_SIZE)
        });
        let writer = Ros2McapWriter::with_chunk_size(counted, chunk_size)?;
        self.open = Some(OpenFile { writer, len, info, first_log_time: None, last_log_time: 0 });
        for topic in &mut self.topics {
            topic.channel = None;
        }
        // Carried messages open the new file: logged at its start, published when they were.
        for index in 0..self.topics.len() {
            for (stamps, payload) in self.topics[index].carried.clone() {
                self.write_into_open(TopicId(index), Stamps { log_time, publish_time: stamps.publish_time }, &payload)?;
            }
        }
        Ok(())
    }

    fn close_open_file(&mut self) -> Result<(), BagError> {
        if let Some(mut open) = self.open.take() {
            let path = self.dir.join(&open.info.path);
            let mut counted = open.writer.finish()?;
            counted.flush().map_err(BagError::io(&path))?;
            let first = open.first_log_time.unwrap_or(0);
            open.info.starting_time = StartingTime { nanoseconds_since_epoch: first };
            open.info.duration = Duration { nanoseconds: open.last_log_time.saturating_sub(first) };
            self.closed.push(open.info);
        }
        Ok(())
    }

    /// Closes the open file and writes `metadata.yaml`. Returns the bag's index.
    pub fn finish(mut self) -> Result<BagInfo, BagError> {
        self.close_open_file()?;
        let start = self
            .closed
            .iter()
            .filter(|f| f.message_count > 0)
            .map(|f| f.starting_time.nanoseconds_since_epoch)
            .min()
            .unwrap_or(0);
        let end = self
            .closed
            .iter()
            .filter(|f| f.message_count > 0)
            .map(|f| f.starting_time.nanoseconds_since_epoch + f.duration.nanoseconds)
            .max()
            .unwrap_or(0);
        let info = BagInfo {
            version: METADATA_VERSION,
            storage_identifier: "mcap".into(),
            duration: Duration { nanoseconds: end.saturating_sub(start) },
            starting_time: StartingTime { nanoseconds_since_epoch: start },
            message_count: self.closed.iter().map(|f| f.message_count).sum(),
            topics_with_message_count: self
                .topics
                .iter()
                .map(|t| TopicWithCount {
                    topic_metadata: TopicMetadata {
                        name: t.name.clone(),
                        type_name: t.type_name.clone(),
                        serialization_format: "cdr".into(),
                        offered_qos_profiles: t.qos.clone(),
                        type_description_hash: String::new(),
                    },
                    message_count: t.message_count,
                })
                .collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: self.closed.iter().map(|f| f.path.clone()).collect(),
            files: self.closed.clone(),
            ros_distro: "wgail-ros".into(),
        };
        let text = serde_saphyr::to_string(&MetadataFile { rosbag2_bagfile_information: info.clone() })
            .map_err(|e| BagError::BadMetadata { path: self.dir.join("metadata.yaml"), message: e.to_string() })?;
        let tmp = self.dir.join("metadata.yaml.tmp");
        std::fs::write(&tmp, text).map_err(BagError::io(&tmp))?;
        std::fs::rename(&tmp, self.dir.join("metadata.yaml")).map_err(BagError::io(self.dir.join("metadata.yaml")))?;
        Ok(info)
    }
}
