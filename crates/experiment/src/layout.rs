//! What a trainer run directory holds: its files by name, and the rows of its weights history.
//! The run writes them ([`crate::run`]), and the report redraws from them ([`crate::report`]).
//!
//! ```text
//! <run>/config.yaml             the trainer config the run started with
//! <run>/provenance.json         commit, command line, seed, bags with their hashes
//! <run>/metrics.jsonl           one row per iteration (wgail_rl::train::MetricsRow)
//! <run>/weights_history.jsonl   every demonstration's weight after each re-estimation
//! <run>/weights.jsonl           the final weight of every pair, for `wgail bag filter --weights`
//! <run>/summary.json            the outcome (crate::summary::Summary)
//! <run>/checkpoints/step-N/     resumable checkpoints
//! <run>/report/                 the plots
//! <run>/evaluation.json         the policy node's evaluation, when it was given --out <run>
//! ```

use std::io::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use wgail_msgs::DemoWeight;

use crate::config::TrainerConfig;
use crate::error::{ExperimentError, Result};

pub const CONFIG_FILE: &str = "config.yaml";
pub const PROVENANCE_FILE: &str = "provenance.json";
pub const WEIGHTS_FILE: &str = "weights.jsonl";
pub const WEIGHTS_HISTORY_FILE: &str = "weights_history.jsonl";
pub const SUMMARY_FILE: &str = "summary.json";
pub const REPORT_DIR: &str = "report";
pub const EVALUATION_FILE: &str = "evaluation.json";

/// Every demonstration's weight at one point of training: a row of the weights history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightsUpdate {
    pub iteration: u64,
    pub env_steps: u64,
    pub beta: f64,
    pub estimation: u64,
    /// As `/wgail/demo_weights` carries them.
    pub demos: Vec<DemoWeight>,
}

/// The weights history of a run, in order.
pub fn read_history(run: &Path) -> Result<Vec<WeightsUpdate>> {
    let path = run.join(WEIGHTS_HISTORY_FILE);
    let text = std::fs::read_to_string(&path).map_err(ExperimentError::io(&path))?;
    text.lines()
        .enumerate()
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(i, line)| {
            serde_json::from_str(line).map_err(|e| ExperimentError::unreadable(&path, format!("line {}: {e}", i + 1)))
        })
        .collect()
}

/// Appends one JSON line to `path`.
pub(crate) fn append_json_line(path: &Path, value: &impl Serialize) -> Result<()> {
    let mut file =
        std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(ExperimentError::io(path))?;
    let line = serde_json::to_string(value).map_err(|e| ExperimentError::unreadable(path, e))?;
    writeln!(file, "{line}").map_err(ExperimentError::io(path))
}

/// Writes `value` to `path` as pretty JSON.
pub(crate) fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| ExperimentError::unreadable(path, e))? + "\n";
    std::fs::write(path, text).map_err(ExperimentError::io(path))
}

/// The run directory a checkpoint belongs to.
pub fn run_dir_of(checkpoint: &Path) -> Result<PathBuf> {
    wgail_rl::train::run_of_checkpoint(checkpoint).map(Path::to_owned).ok_or_else(|| {
        ExperimentError::Refused(format!("{}: a checkpoint sits in <run>/checkpoints/", checkpoint.display()))
    })
}

/// The trainer config of the run a checkpoint belongs to.
pub fn saved_config(checkpoint: &Path) -> Result<TrainerConfig> {
    let path = run_dir_of(checkpoint)?.join(CONFIG_FILE);
    let text = std::fs::read_to_string(&path).map_err(ExperimentError::io(&path))?;
    serde_saphyr::from_str(&text).map_err(|e| ExperimentError::unreadable(&path, format!("not a trainer config: {e}")))
}
