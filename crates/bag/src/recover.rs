//! Rewriting a crashed recording into a valid bag.
//!
//! A recorder killed mid-file leaves `.mcap` files without a summary or footer, and no
//! `metadata.yaml`. Every chunk it flushed is still complete, and reads back; the chunk that
//! was open is lost. `recover` reads what can be read and writes it into a new, valid bag.

use std::path::{Path, PathBuf};

use crate::reader::{stream_file, BagMessage, ReadMode};
use crate::rewrite::write_bag;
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
    let files = crate::reader::mcap_files(path)?;
    if files.is_empty() {
        return Err(BagError::NothingToRecover(path.to_path_buf()));
    }
    Ok(files)
}

/// Reads every flushed message of `crashed` and writes them into the new bag `output`.
pub fn recover(crashed: &Path, output: &Path) -> Result<RecoverSummary, BagError> {
    let files = crashed_files(crashed)?;
    let mut warnings = Vec::new();
    let mut messages: Vec<BagMessage> = Vec::new();
    for file in &files {
        stream_file(file, ReadMode::Salvage, &mut warnings, &mut |message| {
            messages.push(message);
            Ok(())
        })?;
    }
    messages.sort_by_key(|m| m.log_time);
    let messages_written = write_bag(&messages, output, &mut warnings)?;
    Ok(RecoverSummary { files_read: files.len(), messages: messages_written, warnings })
}
