//! The training loop around [`OnPolicyLearner`]: rollouts, rewards and updates until the step
//! budget, evaluations on their interval, JSONL metrics, and resumable checkpoints. Progress
//! display and plots are the caller's, through the per-iteration report.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::checkpoint::{self, CheckpointError, Provenance};
use crate::eval::{EvalSchedule, Evaluation};
use crate::learner::{Counters, OnPolicyLearner};
use crate::reward::RewardSource;
use crate::rollout::EpisodeStats;
use crate::update::UpdateStats;

pub const METRICS_FILE: &str = "metrics.jsonl";
pub const CHECKPOINTS_DIR: &str = "checkpoints";

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Env(#[from] wgail_envs::EnvError),
    #[error(transparent)]
    Step(#[from] crate::vector_env::StepError),
    /// A remote env failed mid-rollout (a sim host gone, say), after the last complete
    /// iteration was saved.
    #[error("training stopped, and its last complete iteration ({env_steps} env steps) is saved in {} (--resume continues from it)", checkpoint.display())]
    RolloutFailed { source: crate::vector_env::StepError, env_steps: u64, checkpoint: PathBuf },
    #[error("{path}")] // the source follows in the error chain
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Config(String),
}

/// One line of `metrics.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsRow {
    pub env_steps: u64,
    pub update: u64,
    /// Training episodes that ended in this rollout, with their mean return and final x.
    pub episodes: usize,
    pub episode_return: Option<f64>,
    pub episode_final_x: Option<f64>,
    pub eval_return: Option<f64>,
    pub eval_final_x: Option<f64>,
    #[serde(flatten)]
    pub update_stats: UpdateStats,
    /// Env steps per second of training: the rollout and the update phases.
    pub steps_per_s: f64,
    /// The threads the copies step on at the rollout's end, where the env chooses them
    /// (`ppo.choose_env_threads`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env_threads: Option<usize>,
    #[serde(flatten)]
    pub phases: PhaseSeconds,
    /// The reward source's own figures (the discriminator's, for GAIL).
    #[serde(flatten)]
    pub reward: serde_json::Map<String, serde_json::Value>,
}

/// Wall seconds of each phase since the previous metrics row: 0 for an evaluation or a
/// checkpoint that did not happen. A checkpoint is written after its iteration's row, so its time
/// is in the next row.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PhaseSeconds {
    pub rollout_s: f64,
    pub policy_update_s: f64,
    pub discriminator_s: f64,
    pub reward_s: f64,
    pub weight_estimation_s: f64,
    pub evaluation_s: f64,
    pub checkpoint_s: f64,
}

impl PhaseSeconds {
    /// The rollout and the update phases: what the env-step rate counts.
    pub fn training_s(&self) -> f64 {
        self.rollout_s + self.policy_update_s + self.discriminator_s + self.reward_s + self.weight_estimation_s
    }
}

/// Seconds since the last lap.
struct Lap(Instant);

impl Lap {
    fn next(&mut self) -> f64 {
        let now = Instant::now();
        let seconds = now.duration_since(self.0).as_secs_f64();
        self.0 = now;
        seconds
    }
}

pub struct IterationReport<'a> {
    pub counters: &'a Counters,
    pub total_steps: u64,
    pub row: &'a MetricsRow,
    pub episodes: &'a [EpisodeStats],
    pub evaluation: Option<&'a Evaluation>,
}

pub struct TrainOptions {
    /// A resumable checkpoint every this many env steps (and always at the end).
    pub checkpoint_interval_steps: u64,
    /// When set (by a signal handler, say), training stops after the current iteration and
    /// writes a resumable checkpoint.
    pub stop: Arc<AtomicBool>,
}

impl TrainOptions {
    pub fn new(checkpoint_interval_steps: u64) -> Self {
        TrainOptions { checkpoint_interval_steps, stop: Arc::default() }
    }
}

pub fn checkpoint_dir(run: &Path, env_steps: u64) -> PathBuf {
    run.join(CHECKPOINTS_DIR).join(format!("step-{env_steps:09}"))
}

/// The complete checkpoints of the run directory `run`, oldest first.
pub fn checkpoints(run: &Path) -> Result<Vec<PathBuf>, TrainError> {
    let dir = run.join(CHECKPOINTS_DIR);
    let entries = std::fs::read_dir(&dir).map_err(|source| TrainError::Io { path: dir.clone(), source })?;
    let mut found: Vec<PathBuf> = entries
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| !checkpoint::is_staging(p) && p.join("state.json").exists())
        .collect();
    // Checkpoint names are zero-padded step counts, so names sort by age.
    found.sort();
    Ok(found)
}

/// `path` itself if it is a checkpoint, else the latest complete checkpoint of the run
/// directory `path`.
pub fn resolve_checkpoint(path: &Path) -> Result<PathBuf, TrainError> {
    let not_found = |what: &str| TrainError::Io {
        path: path.to_owned(),
        source: std::io::Error::new(std::io::ErrorKind::NotFound, what.to_owned()),
    };
    if checkpoint::is_staging(path) {
        return Err(not_found("a checkpoint that was never completed (a crash interrupted its save)"));
    }
    if path.join("state.json").exists() {
        return Ok(path.to_owned());
    }
    if !path.join(CHECKPOINTS_DIR).is_dir() {
        return Err(not_found("neither a checkpoint nor a run directory"));
    }
    checkpoints(path)?.pop().ok_or_else(|| not_found("a run directory without complete checkpoints"))
}

/// Removes the staging folders that saves interrupted by a crash left in `run`, with a warning.
fn remove_stale_staging(run: &Path) -> Result<(), TrainError> {
    let dir = run.join(CHECKPOINTS_DIR);
    let Ok(entries) = std::fs::read_dir(&dir) else { return Ok(()) };
    for path in entries.filter_map(|entry| entry.ok().map(|e| e.path())).filter(|p| checkpoint::is_staging(p)) {
        log::warn!("removing {}: a checkpoint whose save was interrupted, never completed", path.display());
        std::fs::remove_dir_all(&path).map_err(|source| TrainError::Io { path, source })?;
    }
    Ok(())
}

/// The run directory a checkpoint belongs to (`<run>/checkpoints/step-N/`).
pub fn run_of_checkpoint(checkpoint: &Path) -> Option<&Path> {
    checkpoint.parent().and_then(Path::parent)
}

fn mean(values: impl ExactSizeIterator<Item = f64>) -> Option<f64> {
    let n = values.len();
    (n > 0).then(|| values.sum::<f64>() / n as f64)
}

/// Keeps only the rows of the JSONL file `path` (if there is one) whose `env_steps` is at most
/// `env_steps`, so a run resumed from a checkpoint does not repeat the rows an interrupted run
/// wrote after it. A row that does not parse (a line cut short by a crash) goes too.
pub fn keep_rows_up_to(path: &Path, env_steps: u64) -> Result<(), TrainError> {
    #[derive(Deserialize)]
    struct Row {
        env_steps: u64,
    }
    let io = |source| TrainError::Io { path: path.to_owned(), source };
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io(e)),
    };
    let kept: String = text
        .lines()
        .filter(|line| serde_json::from_str::<Row>(line).is_ok_and(|row| row.env_steps <= env_steps))
        .map(|line| format!("{line}\n"))
        .collect();
    std::fs::write(path, kept).map_err(io)
}

/// Trains until the step budget or a stop request; `run` holds the metrics and checkpoints.
/// `on_iteration` sees each iteration's report and the reward source after it.
pub fn train<R: RewardSource>(
    learner: &mut OnPolicyLearner,
    reward: &mut R,
    run: &Path,
    provenance: &Provenance,
    options: &TrainOptions,
    mut on_iteration: impl FnMut(&IterationReport, &R),
) -> Result<(), TrainError> {
    std::fs::create_dir_all(run).map_err(|source| TrainError::Io { path: run.to_owned(), source })?;
    remove_stale_staging(run)?;
    let metrics_path = run.join(METRICS_FILE);
    keep_rows_up_to(&metrics_path, learner.counters.env_steps)?;
    let io = |source| TrainError::Io { path: metrics_path.clone(), source };
    let file = std::fs::OpenOptions::new().create(true).append(true).open(&metrics_path).map_err(io)?;
    let mut metrics = BufWriter::new(file);

    let schedule = EvalSchedule::of(&learner.config).map_err(TrainError::Config)?;
    let mut checkpoint_s = 0.0;
    while !learner.is_done() {
        let mut lap = Lap(Instant::now());
        let before = learner.counters.env_steps;
        let rollout = match learner.collect_rollout() {
            Ok(rollout) => rollout,
            Err(source @ crate::vector_env::StepError::Remote(_)) => {
                let checkpoint = checkpoint_dir(run, before);
                if !checkpoint.join("state.json").exists() {
                    checkpoint::save_with(learner, &checkpoint, provenance, true, |staging| reward.save(staging))?;
                }
                return Err(TrainError::RolloutFailed { source, env_steps: before, checkpoint });
            }
            Err(e) => return Err(e.into()),
        };
        let rollout_s = lap.next();
        reward.fit(&rollout);
        let discriminator_s = lap.next();
        let rewards = reward.rewards(&rollout);
        let reward_s = lap.next();
        let update_stats = learner.update(&rollout, rewards);
        let policy_update_s = lap.next();
        reward.after_update(learner, before);
        let weight_estimation_s = lap.next();
        let steps = learner.counters.env_steps;
        let evaluation =
            (schedule.due(before, steps) || learner.is_done()).then(|| learner.evaluate()).transpose()?.cloned();
        let evaluation_s = lap.next();
        let phases = PhaseSeconds {
            rollout_s,
            policy_update_s,
            discriminator_s,
            reward_s,
            weight_estimation_s,
            evaluation_s: if evaluation.is_some() { evaluation_s } else { 0.0 },
            checkpoint_s,
        };
        let episodes = &rollout.finished_episodes;
        let row = MetricsRow {
            env_steps: steps,
            update: learner.counters.updates,
            episodes: episodes.len(),
            episode_return: mean(episodes.iter().map(|e| e.episode_return)),
            episode_final_x: mean(episodes.iter().map(|e| e.final_x)),
            eval_return: evaluation.as_ref().map(Evaluation::mean_return),
            eval_final_x: evaluation.as_ref().map(Evaluation::mean_final_x),
            update_stats,
            steps_per_s: rollout.len() as f64 / phases.training_s(),
            env_threads: learner.env.chosen_threads(),
            phases,
            reward: reward.metrics(),
        };
        serde_json::to_writer(&mut metrics, &row).map_err(|e| io(e.into()))?;
        metrics.write_all(b"\n").and_then(|_| metrics.flush()).map_err(io)?;

        let every = options.checkpoint_interval_steps.max(1);
        let stopping = options.stop.load(Ordering::SeqCst);
        let report = IterationReport {
            counters: &learner.counters,
            total_steps: learner.config.total_steps,
            row: &row,
            episodes,
            evaluation: evaluation.as_ref(),
        };
        // The iteration's rows (the metrics, and any the caller writes) go before its checkpoint,
        // so a resumed run never misses one; those after its checkpoint it drops.
        on_iteration(&report, reward);
        checkpoint_s = 0.0;
        if steps / every > before / every || learner.is_done() || stopping {
            let saving = Instant::now();
            let dir = checkpoint_dir(run, steps);
            checkpoint::save_with(learner, &dir, provenance, true, |staging| reward.save(staging))?;
            checkpoint_s = saving.elapsed().as_secs_f64();
        }
        if stopping {
            break;
        }
    }
    Ok(())
}

/// Reads a run's metrics, for plots and tables.
pub fn read_metrics(path: &Path) -> Result<Vec<MetricsRow>, TrainError> {
    read_jsonl(path)
}

/// Reads the rows of a JSONL file, naming the line that does not parse.
pub fn read_jsonl<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, TrainError> {
    let io = |source| TrainError::Io { path: path.to_owned(), source };
    let text = std::fs::read_to_string(path).map_err(io)?;
    text.lines()
        .enumerate()
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(i, line)| {
            serde_json::from_str(line)
                .map_err(|e| io(std::io::Error::new(std::io::ErrorKind::InvalidData, format!("line {}: {e}", i + 1))))
        })
        .collect()
}
