//! What a trainer run directory holds: its files by name, and the rows of its weights history.
//! The run writes them ([`crate::run`]), and the report redraws from them ([`crate::report`]).
//!
//! ```text
//! <run>/config.yaml             the trainer config the run started with
//! <run>/provenance.json         commit, command line, seed, bags with their hashes, CPU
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
/// Where a T-REX or D-REX run keeps its reward nets as each finishes, until its training starts.
pub const REWARD_LEARNING_DIR: &str = "reward_learning";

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
    Ok(wgail_rl::train::read_jsonl(&run.join(WEIGHTS_HISTORY_FILE))?)
}

/// Refuses a directory that already holds a run, saying how to `resume` it. A run killed before
/// its first checkpoint holds nothing to resume: its rows are removed, and it starts again.
pub(crate) fn refuse_occupied(dir: &Path, resume: &str) -> Result<()> {
    let (metrics, finished) = (dir.join(wgail_rl::train::METRICS_FILE), dir.join(SUMMARY_FILE).exists());
    if !metrics.exists() && !finished {
        return Ok(());
    }
    if !finished && no_checkpoint(dir)? {
        log::info!("{}: its run stopped before its first checkpoint, so it starts again", dir.display());
        for stale in [metrics, dir.join(WEIGHTS_HISTORY_FILE), dir.join(WEIGHTS_FILE)] {
            if stale.exists() {
                std::fs::remove_file(&stale).map_err(ExperimentError::io(&stale))?;
            }
        }
        return Ok(());
    }
    let dir = dir.display();
    Err(ExperimentError::Refused(format!("{dir} already holds a run; {resume}, or choose another --out")))
}

/// Whether the run in `dir` has no complete checkpoint; an unreadable checkpoints folder is an
/// error, not taken for an empty one.
fn no_checkpoint(dir: &Path) -> Result<bool> {
    match wgail_rl::train::checkpoints(dir) {
        Ok(found) => Ok(found.is_empty()),
        Err(wgail_rl::train::TrainError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
            Ok(true)
        }
        Err(e) => Err(e.into()),
    }
}

/// Makes `dir` a run directory with `config` in its `config.yaml`; refuses one that holds a run.
pub(crate) fn create_run_dir(dir: &Path, config: &impl Serialize, resume: &str) -> Result<()> {
    refuse_occupied(dir, resume)?;
    std::fs::create_dir_all(dir).map_err(ExperimentError::io(dir))?;
    let path = dir.join(CONFIG_FILE);
    let text = serde_saphyr::to_string(config).map_err(|e| ExperimentError::unreadable(&path, e))?;
    std::fs::write(&path, text).map_err(ExperimentError::io(&path))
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
    read_yaml(&run_dir_of(checkpoint)?.join(CONFIG_FILE), "a trainer config")
}

/// A YAML file's contents as `T` (a config), or an error that names the file and says it is not
/// `what`.
pub fn read_yaml<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(ExperimentError::io(path))?;
    serde_saphyr::from_str(&text).map_err(|e| ExperimentError::unreadable(path, format!("not {what}: {e}")))
}
