//! Reading bags: a rosbag2 directory through its `metadata.yaml`, or a single `.mcap` file.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use std::io::Read;

use mcap::sans_io::{LinearReaderOptions, MessageReadEvent, MessageReader};

use crate::metadata::{BagInfo, MetadataFile};
use crate::BagError;

/// How to treat damage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ReadMode {
    /// Any damage is an error that names the file.
    #[default]
    Strict,
    /// Read what can be read: a file cut short (e.g. by a crash) yields the messages of its
    /// complete chunks, and bad demonstrations are left out. Every loss is reported as a warning.
    Salvage,
}

/// One message as stored: its topic, type, stamps and CDR payload.
#[derive(Debug, Clone, PartialEq)]
pub struct BagMessage {
    /// The channel's fields are shared by all its messages: a bag of a million pairs would
    /// otherwise hold a million copies of each schema.
    pub topic: Arc<str>,
    pub type_name: Arc<str>,
    pub schema_text: Arc<str>,
    /// The channel's `offered_qos_profiles` (YAML), empty when it has none.
    pub offered_qos: Arc<str>,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// An opened bag.
#[derive(Debug, Clone)]
pub struct Bag {
    pub path: PathBuf,
    /// The directory's `metadata.yaml`; `None` for a single `.mcap` file.
    pub info: Option<BagInfo>,
    pub files: Vec<PathBuf>,
}

impl Bag {
    pub fn open(path: impl AsRef<Path>) -> Result<Bag, BagError> {
        let path = path.as_ref().to_path_buf();
        if path.is_dir() {
            let metadata_path = path.join("metadata.yaml");
            if !metadata_path.is_file() {
                return Err(match mcap_files(&path)?.len() {
                    0 => BagError::MissingMetadata(path),
                    mcap_files => BagError::UnfinishedRecording { path, mcap_files },
                });
            }
            let text = std::fs::read_to_string(&metadata_path).map_err(BagError::io(&metadata_path))?;
            let file: MetadataFile = serde_saphyr::from_str(&text)
                .map_err(|e| BagError::BadMetadata { path: metadata_path.clone(), message: e.to_string() })?;
            let info = file.rosbag2_bagfile_information;
            if info.storage_identifier != "mcap" {
                let message = format!("storage_identifier is '{}'; only mcap bags are read", info.storage_identifier);
                return Err(BagError::BadMetadata { path: metadata_path, message });
            }
            let files: Vec<PathBuf> = info.relative_file_paths.iter().map(|f| path.join(f)).collect();
            if let Some(missing) = files.iter().find(|f| !f.is_file()) {
                let message = format!("lists {}, which is missing", missing.display());
                return Err(BagError::BadMetadata { path: metadata_path, message });
            }
            Ok(Bag { path, info: Some(info), files })
        } else if path.is_file() {
            Ok(Bag { files: vec![path.clone()], path, info: None })
        } else {
            Err(BagError::NotFound(path))
        }
    }

    /// Every message, in log-time order. In salvage mode, losses go to `warnings`.
    pub fn read_messages(&self, mode: ReadMode, warnings: &mut Vec<String>) -> Result<Vec<BagMessage>, BagError> {
        let mut messages = Vec::new();
        self.for_each_message(mode, warnings, |message| {
            messages.push(message);
            Ok(())
        })?;
        messages.sort_by_key(|m| m.log_time);
        Ok(messages)
    }

    /// Hands every message to `visit` as it is read, file by file in the order they are stored,
    /// holding no more of the bag than one chunk: for bags too large to hold whole.
    pub fn for_each_message(
        &self,
        mode: ReadMode,
        warnings: &mut Vec<String>,
        mut visit: impl FnMut(BagMessage) -> Result<(), BagError>,
    ) -> Result<(), BagError> {
        for file in &self.files {
            stream_file(file, mode, warnings, &mut visit)?;
        }
        Ok(())
    }
}

/// The `.mcap` files directly in `dir`, sorted by name.
pub(crate) fn mcap_files(dir: &Path) -> Result<Vec<PathBuf>, BagError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(BagError::io(dir))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    Ok(files)
}

/// Reads one `.mcap` file a piece at a time (mcap's sans-io reader), handing on each message.
pub(crate) fn stream_file(
    path: &Path,
    mode: ReadMode,
    warnings: &mut Vec<String>,
    visit: &mut impl FnMut(BagMessage) -> Result<(), BagError>,
) -> Result<(), BagError> {
    let mut file = std::fs::File::open(path).map_err(BagError::io(path))?;
    let corrupt = |e: mcap::McapError| BagError::Corrupt { path: path.to_path_buf(), message: e.to_string() };
    let options = LinearReaderOptions::default().with_skip_end_magic(mode == ReadMode::Salvage);
    let mut reader = MessageReader::new_with_options(options);
    let mut channels: HashMap<u16, [Arc<str>; 4]> = HashMap::new();
    let mut read = 0usize;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(MessageReadEvent::ReadRequest(wanted)) => {
                let filled = file.read(reader.insert(wanted)).map_err(BagError::io(path))?;
                reader.notify_read(filled);
            }
            Ok(MessageReadEvent::Message(message)) => {
                let channel = &message.channel;
                let [topic, type_name, schema_text, offered_qos] = channels
                    .entry(channel.id)
                    .or_insert_with(|| {
                        let (type_name, schema_text) = match &channel.schema {
                            Some(schema) => (schema.name.clone(), String::from_utf8_lossy(&schema.data).into_owned()),
                            None => (String::new(), String::new()),
                        };
                        let qos = channel.metadata.get("offered_qos_profiles").cloned().unwrap_or_default();
                        [channel.topic.as_str().into(), type_name.into(), schema_text.into(), qos.into()]
                    })
                    .clone();
                read += 1;
                visit(BagMessage {
                    topic,
                    type_name,
                    schema_text,
                    offered_qos,
                    log_time: message.log_time,
                    publish_time: message.publish_time,
                    data: message.data.into_owned(),
                })?;
            }
            Err(e) if mode == ReadMode::Salvage => {
                warnings.push(format!("{}: read {read} messages, then stopped: {e}", path.display()));
                break;
            }
            Err(e) => return Err(corrupt(e)),
        }
    }
    Ok(())
}
