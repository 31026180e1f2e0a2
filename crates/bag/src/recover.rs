//! Rewriting a crashed recording into a valid bag.
//!
//! A recorder killed mid-file leaves `.mcap` files without a summary or footer, and no
//! `metadata.yaml`. Every chunk it flushed is still complete, and reads back; the chunk that
//! was open is lost. `recover` reads what can be read and writes it into a new, valid bag.

use std::path::{Path, PathBuf};

use crate::bag_writer::{BagWriter, SplitPolicy, TopicId};
use crate::mcap_writer::Stamps;
use crate::qos::QosProfile;
use crate::reader::{read_file, BagMessage, ReadMode};
use crate::BagError;

#[derive(Debug, Clone, PartialEq)]
pub struct RecoverSummary {
    pub files_read: usize,
    pub messages: u64,
    pub warnings: Vec<String>,
}

/// The `.mcap` files of a crashed bag directory (in name order), or the crashed file itself.
fn crashed_files(path: &Path) -> Result<Vec<PathBuf>, BagError> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    if !path.is_dir() {
        return Err(BagError::NotFound(path.to_path_buf()));
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(BagError::io(path))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(BagError::NoDemonstrations(path.to_path_buf()));
    }
    Ok(files)
}

/// Reads every flushed message of `crashed` and writes them into the new bag `output`.
pub fn recover(crashed: &Path, output: &Path) -> Result<RecoverSummary, BagError> {
    let files = crashed_files(crashed)?;
    let mut warnings = Vec::new();
    let mut messages: Vec<BagMessage> = Vec::new();
    for file in &files {
        read_file(file, ReadMode::Salvage, &mut messages, &mut warnings)?;
    }
    messages.sort_by_key(|m| m.log_time);
    let mut bag = BagWriter::create(output, SplitPolicy::default())?;
    let mut topics: Vec<(String, String, TopicId)> = Vec::new();
    for message in &messages {
        let id = match topics.iter().find(|(t, ty, _)| *t == message.topic && *ty == message.type_name) {
            Some((_, _, id)) => *id,
            None => {
                let qos: Vec<QosProfile> = if message.offered_qos.is_empty() {
                    Vec::new()
                } else {
                    serde_saphyr::from_str(&message.offered_qos).unwrap_or_else(|e| {
                        warnings.push(format!("{}: unreadable offered_qos_profiles, left out: {e}", message.topic));
                        Vec::new()
                    })
                };
                let id = bag.add_topic_named(&message.topic, &message.type_name, &qos)?;
                topics.push((message.topic.clone(), message.type_name.clone(), id));
                id
            }
        };
        bag.write_serialized(id, Stamps { log_time: message.log_time, publish_time: message.publish_time }, &message.data)?;
    }
    let info = bag.finish()?;
    Ok(RecoverSummary { files_read: files.len(), messages: info.message_count, warnings })
}
