//! Checkpoints: a directory with `state.json` (config, counters, statistics, RNG, env
//! snapshot, evaluations, provenance) and `tensors.safetensors` (the parameters and, for a
//! resumable checkpoint, Adam's moments), and whatever a learned reward adds. A policy-only
//! export leaves the training state out.
//!
//! A checkpoint is written whole into `<name>.saving/` and then renamed, so a directory under its
//! final name is always complete, and a staging folder is never taken for a checkpoint.

use std::path::{Path, PathBuf};

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};
use wgail_envs::{Task, VecEnvSnapshot};

use crate::config::PpoConfig;
use crate::eval::Evaluation;
use crate::learner::{snapshot_of, Counters, OnPolicyLearner};
use crate::nets::{Architecture, Layout};
use crate::normalize::{ObservationNormalizer, RewardNormalizer};
use crate::policy::PolicySnapshot;
use crate::rollout::EpisodeTracker;
use crate::vector_env::{StepError, VectorEnv};

pub const FORMAT: &str = "wgail-ppo-checkpoint/1";
const STATE_FILE: &str = "state.json";
const TENSORS_FILE: &str = "tensors.safetensors";
const PARAMS: &str = "params";
const FIRST_MOMENT: &str = "adam.first_moment";
const SECOND_MOMENT: &str = "adam.second_moment";

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    // The source is the error's cause, so chains (`{:#}`) print it once, after the path.
    #[error("{path}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a valid checkpoint state")]
    State { path: PathBuf, source: serde_json::Error },
    #[error("{path}: format {found:?}, this build reads {FORMAT:?}")]
    Format { path: PathBuf, found: String },
    #[error("{path}: cannot read the tensors: {message}")]
    Tensors { path: PathBuf, message: String },
    #[error("{path}: tensor {name:?} has {got} values, the architecture needs {expected}")]
    TensorSize { path: PathBuf, name: &'static str, expected: i64, got: i64 },
    #[error("{path}: tensor {name:?} is missing")]
    MissingTensor { path: PathBuf, name: &'static str },
    #[error("{path}: a policy-only export, which holds no training state to resume")]
    NotResumable { path: PathBuf },
    #[error("{path}: {what}")]
    Mismatch { path: PathBuf, what: String },
    #[error("{path}")]
    Env { path: PathBuf, source: StepError },
}

/// Where a checkpoint came from. `dataset` names the demonstrations (bags and their hashes)
/// a learned reward was trained on; `None` for env-reward runs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    pub git_commit: Option<String>,
    pub created_unix_s: u64,
    pub dataset: Option<serde_json::Value>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct TrainingState {
    rng: ChaCha8Rng,
    adam_steps: u64,
    /// `None` when the env could not be captured (a remote sim); resuming then starts new episodes.
    env: Option<VecEnvSnapshot>,
    episodes: EpisodeTracker,
    reward_normalizer: Option<RewardNormalizer>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct State {
    format: String,
    config: PpoConfig,
    architecture: Architecture,
    counters: Counters,
    observation_normalizer: ObservationNormalizer,
    action_low: Vec<f64>,
    action_high: Vec<f64>,
    evaluations: Vec<Evaluation>,
    provenance: Provenance,
    training: Option<TrainingState>,
}

/// A policy loaded from a checkpoint, with what it says about itself.
#[derive(Debug, Clone)]
pub struct LoadedPolicy {
    pub policy: PolicySnapshot,
    pub task: Task,
    pub config: PpoConfig,
    pub counters: Counters,
    pub evaluations: Vec<Evaluation>,
    pub provenance: Provenance,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io { path: path.to_owned(), source }
}

/// The suffix of the folder a checkpoint is written in before it gets its name.
pub const STAGING_SUFFIX: &str = ".saving";

/// Where the checkpoint `dir` is written before it is complete.
pub fn staging_dir(dir: &Path) -> PathBuf {
    let mut name = dir.file_name().unwrap_or_default().to_owned();
    name.push(STAGING_SUFFIX);
    dir.with_file_name(name)
}

/// Whether `dir` is a staging folder, never a checkpoint.
pub fn is_staging(dir: &Path) -> bool {
    dir.file_name().and_then(|name| name.to_str()).is_some_and(|name| name.ends_with(STAGING_SUFFIX))
}

/// The points of a save after which a crash leaves a different state on disk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SaveStage {
    LearnerWritten,
    MoreWritten,
    Staged,
    Renamed,
}

fn reached(_stage: SaveStage) {
    #[cfg(test)]
    crash_tests::crash_if_armed(_stage);
}

/// Writes `learner` to `dir` (replacing it); see [`save_with`].
pub fn save(
    learner: &OnPolicyLearner,
    dir: &Path,
    provenance: &Provenance,
    resumable: bool,
) -> Result<(), CheckpointError> {
    save_with(learner, dir, provenance, resumable, |_| Ok(()))
}

/// Writes `learner` to `dir` (replacing it), and with `more` whatever else the checkpoint holds
/// (a learned reward's state), all into [`staging_dir`] first, which is renamed to `dir` last.
pub fn save_with(
    learner: &OnPolicyLearner,
    dir: &Path,
    provenance: &Provenance,
    resumable: bool,
    more: impl FnOnce(&Path) -> Result<(), CheckpointError>,
) -> Result<(), CheckpointError> {
    let spec = learner.env.spec();
    let state = State {
        format: FORMAT.to_owned(),
        config: learner.config.clone(),
        architecture: learner.net.arch.clone(),
        counters: learner.counters.clone(),
        observation_normalizer: learner.observation_normalizer.clone(),
        action_low: spec.action_low.clone(),
        action_high: spec.action_high.clone(),
        evaluations: learner.evaluations.clone(),
        provenance: provenance.clone(),
        training: resumable.then(|| TrainingState {
            rng: learner.rng.clone(),
            adam_steps: learner.adam.steps,
            env: learner.env.snapshot(),
            episodes: learner.episodes.clone(),
            reward_normalizer: learner.reward_normalizer.clone(),
        }),
    };
    let staging = staging_dir(dir);
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(io(&staging))?;
    }
    std::fs::create_dir_all(&staging).map_err(io(&staging))?;
    let state_path = staging.join(STATE_FILE);
    let json = serde_json::to_vec_pretty(&state)
        .map_err(|source| CheckpointError::State { path: state_path.clone(), source })?;
    std::fs::write(&state_path, json).map_err(io(&state_path))?;

    let cpu = |t: &Tensor| t.detach().to_device(Device::Cpu).to_kind(Kind::Float);
    let mut tensors = vec![(PARAMS, cpu(&learner.net.params))];
    if resumable {
        tensors.push((FIRST_MOMENT, cpu(&learner.adam.first_moment)));
        tensors.push((SECOND_MOMENT, cpu(&learner.adam.second_moment)));
    }
    let tensors_path = staging.join(TENSORS_FILE);
    Tensor::write_safetensors(&tensors, &tensors_path)
        .map_err(|e| CheckpointError::Tensors { path: tensors_path.clone(), message: e.to_string() })?;
    reached(SaveStage::LearnerWritten);
    more(&staging)?;
    reached(SaveStage::MoreWritten);
    sync_dir(&staging)?;
    reached(SaveStage::Staged);

    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(io(dir))?;
    }
    std::fs::rename(&staging, dir).map_err(io(dir))?;
    reached(SaveStage::Renamed);
    Ok(())
}

/// Flushes the files of `dir` to disk, so the rename that follows never names unwritten data.
fn sync_dir(dir: &Path) -> Result<(), CheckpointError> {
    for entry in std::fs::read_dir(dir).map_err(io(dir))? {
        let path = entry.map_err(io(dir))?.path();
        std::fs::File::open(&path).and_then(|file| file.sync_all()).map_err(io(&path))?;
    }
    Ok(())
}

fn read_state(dir: &Path) -> Result<State, CheckpointError> {
    let path = dir.join(STATE_FILE);
    let bytes = std::fs::read(&path).map_err(io(&path))?;
    // Read the format first, so a newer or foreign file says so instead of a field error.
    #[derive(Deserialize)]
    struct FormatOnly {
        format: String,
    }
    let format: FormatOnly =
        serde_json::from_slice(&bytes).map_err(|source| CheckpointError::State { path: path.clone(), source })?;
    if format.format != FORMAT {
        return Err(CheckpointError::Format { path, found: format.format });
    }
    let state: State =
        serde_json::from_slice(&bytes).map_err(|source| CheckpointError::State { path: path.clone(), source })?;
    if state.architecture.observation_dim != state.observation_normalizer.stats.dim()
        || state.architecture.action_dim != state.action_low.len()
        || state.action_low.len() != state.action_high.len()
    {
        return Err(CheckpointError::Mismatch {
            path,
            what: "the architecture, the normalizer and the action bounds disagree in dimension".into(),
        });
    }
    Ok(state)
}

fn read_tensors(dir: &Path, expected_len: i64) -> Result<Vec<(&'static str, Tensor)>, CheckpointError> {
    let path = dir.join(TENSORS_FILE);
    if !path.exists() {
        return Err(io(&path)(std::io::Error::from(std::io::ErrorKind::NotFound)));
    }
    let tensors = Tensor::read_safetensors(&path)
        .map_err(|e| CheckpointError::Tensors { path: path.clone(), message: e.to_string() })?;
    let mut found = vec![];
    for name in [PARAMS, FIRST_MOMENT, SECOND_MOMENT] {
        if let Some((_, tensor)) = tensors.iter().find(|(n, _)| n == name) {
            let got = tensor.numel() as i64;
            if got != expected_len || tensor.kind() != Kind::Float {
                return Err(CheckpointError::TensorSize { path, name, expected: expected_len, got });
            }
            found.push((name, tensor.shallow_clone()));
        }
    }
    if !found.iter().any(|(n, _)| *n == PARAMS) {
        return Err(CheckpointError::MissingTensor { path, name: PARAMS });
    }
    Ok(found)
}

fn tensor<'a>(
    tensors: &'a [(&'static str, Tensor)],
    name: &'static str,
    dir: &Path,
) -> Result<&'a Tensor, CheckpointError> {
    tensors
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| t)
        .ok_or_else(|| CheckpointError::MissingTensor { path: dir.join(TENSORS_FILE), name })
}

/// Loads the policy alone (any checkpoint, resumable or not).
pub fn load_policy(dir: &Path) -> Result<LoadedPolicy, CheckpointError> {
    let state = read_state(dir)?;
    let layout = Layout::of(&state.architecture);
    let tensors = read_tensors(dir, layout.len)?;
    let mut net = crate::nets::ActorCritic::new(
        state.architecture.clone(),
        Device::Cpu,
        &mut rand::SeedableRng::seed_from_u64(0),
    );
    let params = tensor(&tensors, PARAMS, dir)?.view([-1]);
    tch::no_grad(|| net.params.copy_(&params));
    Ok(LoadedPolicy {
        policy: snapshot_of(&net, &state.observation_normalizer, &state.action_low, &state.action_high),
        task: state.config.task,
        config: state.config,
        counters: state.counters,
        evaluations: state.evaluations,
        provenance: state.provenance,
    })
}

/// Rebuilds a run from a resumable checkpoint, so it continues exactly where it was saved.
/// `total_steps` may be raised to train longer. Returns the run and its provenance.
pub fn resume(
    dir: &Path,
    device: Device,
    total_steps: Option<u64>,
) -> Result<(OnPolicyLearner, Provenance), CheckpointError> {
    resume_on(dir, device, total_steps, None)
}

/// [`resume`] on `env` instead of the in-process env (a remote sim starts new episodes).
pub fn resume_on(
    dir: &Path,
    device: Device,
    total_steps: Option<u64>,
    env: Option<Box<dyn VectorEnv>>,
) -> Result<(OnPolicyLearner, Provenance), CheckpointError> {
    let state = read_state(dir)?;
    let training = state.training.clone().ok_or_else(|| CheckpointError::NotResumable { path: dir.to_owned() })?;
    let layout = Layout::of(&state.architecture);
    let tensors = read_tensors(dir, layout.len)?;
    let mut config = state.config.clone();
    if let Some(total) = total_steps {
        config.total_steps = total;
    }
    let learner = match env {
        Some(env) => OnPolicyLearner::with_env(config, env, device),
        None => OnPolicyLearner::new(config, device),
    };
    let mut learner = learner.map_err(|source| CheckpointError::Env { path: dir.to_owned(), source })?;
    if learner.net.arch != state.architecture {
        return Err(CheckpointError::Mismatch {
            path: dir.join(STATE_FILE),
            what: format!("architecture {:?} does not fit {}", state.architecture, state.config.task),
        });
    }
    if let (Some(env), Some(_)) = (&training.env, learner.env.snapshot()) {
        learner.env.restore(env).map_err(|source| CheckpointError::Env { path: dir.join(STATE_FILE), source })?;
    }
    let on_device = |t: &Tensor| t.view([-1]).to_device(device);
    let params = on_device(tensor(&tensors, PARAMS, dir)?);
    tch::no_grad(|| learner.net.params.copy_(&params));
    learner.adam.first_moment = on_device(tensor(&tensors, FIRST_MOMENT, dir)?);
    learner.adam.second_moment = on_device(tensor(&tensors, SECOND_MOMENT, dir)?);
    learner.adam.steps = training.adam_steps;
    learner.observation_normalizer = state.observation_normalizer;
    learner.reward_normalizer = training.reward_normalizer;
    learner.rng = training.rng;
    learner.counters = state.counters;
    learner.episodes = training.episodes;
    learner.evaluations = state.evaluations;
    learner.refresh_policy();
    Ok((learner, state.provenance))
}

#[cfg(test)]
mod crash_tests;
