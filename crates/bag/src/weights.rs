//! The weights file: what the trainer writes and `bag filter` reads. JSON Lines:
//!
//! - the first row names the dataset: `{"dataset": {"bags": [{"path": …, "sha256": …}], "run": …}}`;
//! - then one row per state-action pair: `{"demo_id", "operator_name", "bag", "step", "weight"}`.

use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::reader::Bag;
use crate::BagError;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagRef {
    pub path: String,
    /// Of the bag's `.mcap` files, in order (see [`bag_sha256`]).
    pub sha256: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetRef {
    pub bags: Vec<BagRef>,
    /// The trainer run that estimated the weights.
    pub run: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Header {
    dataset: DatasetRef,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairWeight {
    pub demo_id: String,
    pub operator_name: String,
    pub bag: String,
    pub step: u64,
    pub weight: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct WeightsFile {
    pub dataset: DatasetRef,
    pub pairs: Vec<PairWeight>,
}

/// The content hash of a bag: SHA-256 over its `.mcap` files, in the order the bag lists them.
pub fn bag_sha256(path: &Path) -> Result<String, BagError> {
    let bag = Bag::open(path)?;
    let mut hasher = Sha256::new();
    for file in &bag.files {
        let mut reader = std::fs::File::open(file).map_err(BagError::io(file))?;
        std::io::copy(&mut reader, &mut hasher).map_err(BagError::io(file))?;
    }
    Ok(format!("{:x}", hasher.finalize()))
}

impl WeightsFile {
    pub fn write(&self, path: &Path) -> Result<(), BagError> {
        let file = std::fs::File::create(path).map_err(BagError::io(path))?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(out, "{}", json_line(&Header { dataset: self.dataset.clone() })).map_err(BagError::io(path))?;
        for pair in &self.pairs {
            writeln!(out, "{}", json_line(pair)).map_err(BagError::io(path))?;
        }
        out.flush().map_err(BagError::io(path))
    }

    pub fn read(path: &Path) -> Result<WeightsFile, BagError> {
        let bad = |line: usize, message: String| BagError::BadWeights { path: PathBuf::from(path), line, message };
        let file = std::fs::File::open(path).map_err(BagError::io(path))?;
        let mut lines = std::io::BufReader::new(file).lines().enumerate();
        let header: Header = match lines.next() {
            Some((_, Ok(text))) => {
                serde_json::from_str(&text).map_err(|e| bad(1, format!("the first row must name the dataset: {e}")))?
            }
            Some((_, Err(e))) => return Err(BagError::Io { path: path.into(), source: e }),
            None => return Err(bad(1, "the file is empty".into())),
        };
        let mut pairs = Vec::new();
        for (index, text) in lines {
            let text = text.map_err(BagError::io(path))?;
            if text.trim().is_empty() {
                continue;
            }
            let pair: PairWeight = serde_json::from_str(&text).map_err(|e| bad(index + 1, e.to_string()))?;
            if !pair.weight.is_finite() || pair.weight < 0.0 {
                return Err(bad(index + 1, format!("weight {} is not a finite, non-negative number", pair.weight)));
            }
            pairs.push(pair);
        }
        Ok(WeightsFile { dataset: header.dataset, pairs })
    }

    /// Each demonstration's mean weight over its pairs.
    pub fn mean_weights(&self) -> BTreeMap<String, f64> {
        let mut sums: BTreeMap<String, (f64, usize)> = BTreeMap::new();
        for pair in &self.pairs {
            let entry = sums.entry(pair.demo_id.clone()).or_default();
            entry.0 += pair.weight;
            entry.1 += 1;
        }
        sums.into_iter().map(|(id, (sum, n))| (id, sum / n as f64)).collect()
    }
}

fn json_line<T: Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("weights rows serialize")
}
