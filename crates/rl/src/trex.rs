//! T-REX (Brown et al., 2019): a reward learned from ranked trajectories, which PPO then
//! maximizes. Pairs of snippets are cut from trajectories of different ranks, and an ensemble
//! of reward nets learns, by the Bradley–Terry loss on the snippets' summed rewards, to give the
//! better-ranked snippet the larger return.
//!
//! Settings follow the T-REX code's MuJoCo runs: observations only (`include_action` adds the
//! action, as its `--include_action` does), 256-256 ReLU nets,
//! snippets of 40 steps with independent random starts, Adam at 1e-4, batches of 64 pairs, an
//! L2 term of 0.01 on the squared parameters, 80% of the pairs to train on. Where this departs:
//! 5,000 pairs and 3,000 steps per net (the D-REX code's, against T-REX's 10,000 and 10,000);
//! the observations standardized by the demonstrations' statistics, where the codes feed raw
//! ones (`standardize_observations: false`); each net's reward scaled by its standard deviation
//! over the observations it learned from, a fixed scale, where T-REX divides by a running one
//! over the agent's rewards (PPO normalizes the rewards it gets in any case); and the nets
//! initialized as PyTorch's `Linear` is, as the WGAIL authors' T-REX code (SAIL) has it, where
//! T-REX's draws N(0, 0.02).
//!
//! PPO maximizes the learned reward less a control cost, w·|a|², as both codes' MuJoCo runs do
//! (`--ctrl_coeff`). By default w is the task's own control cost weight, which is what the D-REX
//! code uses on HalfCheetah (0.1) and Hopper (0.001). T-REX's example on Hopper uses 0.1.
//! The reward's offset is free under the Bradley–Terry loss; T-REX's code leaves it as learned,
//! and D-REX's subtracts the reward's running mean over the agent's steps (`center_rewards`).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use rand::seq::SliceRandom;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

use crate::checkpoint::CheckpointError;
use crate::gail::Demonstrations;
use crate::inference::to_vec_f32;
use crate::reward::RewardSource;
use crate::rollout::Rollout;

/// Where a checkpoint keeps the learned reward.
pub const TREX_TENSORS_FILE: &str = "trex.safetensors";
pub const TREX_REPORT_FILE: &str = "trex.json";
/// Where a checkpoint keeps the running mean that PPO's reward is centred on.
pub const TREX_RUNNING_MEAN_FILE: &str = "trex_running_mean.json";
/// The learned reward is clipped to this many of its standard deviations.
const REWARD_CLIP: f64 = 10.0;

/// How T-REX learns its reward.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrexConfig {
    /// Reward nets in the ensemble; the reward is their mean.
    pub models: usize,
    /// Snippet pairs cut from the ranked trajectories.
    pub pairs: usize,
    /// Steps per snippet (fewer where a trajectory is shorter).
    pub snippet_steps: usize,
    /// Adam steps per net.
    pub iterations: u64,
    pub batch_pairs: usize,
    pub learning_rate: f64,
    /// Weight of the squared weights in the loss.
    pub l2: f64,
    pub hidden: Vec<i64>,
    /// The share of pairs held out to report each net's ranking accuracy.
    pub validation_fraction: f64,
    /// w of the control cost w·|a|² that PPO's reward subtracts; unset, the task's own weight.
    pub control_cost_weight: Option<f64>,
    /// Standardize the nets' inputs by the demonstrations' mean and standard deviation; the
    /// reference codes feed raw observations (false).
    pub standardize_observations: bool,
    /// The nets see each step's action beside its observation, as T-REX's `--include_action`
    /// and the WGAIL authors' own T-REX baseline have it.
    pub include_action: bool,
    /// PPO's reward is the learned one less its running mean over the agent's steps, as the
    /// D-REX code's MuJoCo runs have it (`preference_normalized_v2`); T-REX's code does not.
    pub center_rewards: bool,
}

impl Default for TrexConfig {
    fn default() -> Self {
        TrexConfig {
            models: 5,
            pairs: 5_000,
            snippet_steps: 40,
            iterations: 3_000,
            batch_pairs: 64,
            learning_rate: 1e-4,
            l2: 0.01,
            hidden: vec![256, 256],
            validation_fraction: 0.2,
            control_cost_weight: None,
            standardize_observations: true,
            include_action: false,
            center_rewards: false,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TrexError {
    #[error("T-REX ranks demonstrations by their confidence, and demonstration {0:?} has none")]
    NoConfidence(String),
    #[error("T-REX needs trajectories of at least two ranks; these demonstrations all have confidence {0}")]
    OneRank(f64),
    #[error("the ranked trajectories hold no two whose ranks differ by {0} or more, so no snippet pair can be cut")]
    NoPairs(f64),
    #[error("T-REX needs {what} of at least 1, got {value}")]
    Setting { what: &'static str, value: String },
    #[error("T-REX's control_cost_weight must be a finite number of 0 or more, got {0}")]
    ControlCostWeight(f64),
    #[error(
        "reward learning stopped after {nets_done} of {models} nets, which are kept in {}; the same command goes on \
         from there",
        dir.display()
    )]
    Stopped { nets_done: usize, models: usize, dir: PathBuf },
    #[error("{}: reward learning of other settings or data; remove it to learn afresh", dir.display())]
    OtherProgress { dir: PathBuf },
    #[error("the reward learning kept in {}", dir.display())]
    Progress { dir: PathBuf, source: CheckpointError },
}

/// Where [`LearnedReward::learn`] keeps each net as it finishes, so that a stopped or killed
/// learning goes on from the next net with the same result.
pub struct LearningProgress<'a> {
    pub dir: PathBuf,
    /// What is learned (the settings and data): progress kept under another key is refused.
    pub key: String,
    /// Set, the learning stops before its next Adam step, keeping the nets it has finished.
    pub stop: &'a AtomicBool,
}

/// The files of a [`LearningProgress`] directory.
const PROGRESS_TENSORS_FILE: &str = "nets.safetensors";
const PROGRESS_FILE: &str = "progress.json";

/// How far a learning has come: its first `nets_done` nets are in the tensors file.
#[derive(Debug, Serialize, Deserialize)]
struct SavedProgress {
    key: String,
    /// Of the inputs and the trajectories' ranks and rows.
    data_sha256: String,
    nets_done: usize,
    validation_accuracy: Vec<f64>,
    seconds: f64,
    /// The generator after the last finished net.
    rng: ChaCha8Rng,
}

impl LearningProgress<'_> {
    fn read(&self, data_sha256: &str) -> Result<Option<SavedProgress>, TrexError> {
        let path = self.dir.join(PROGRESS_FILE);
        if !path.exists() {
            return Ok(None);
        }
        let saved: SavedProgress = read_json(path).map_err(|source| self.error(source))?;
        if saved.key != self.key || saved.data_sha256 != data_sha256 {
            return Err(TrexError::OtherProgress { dir: self.dir.clone() });
        }
        Ok(Some(saved))
    }

    /// Writes the tensors, then the record that names how many of them are finished: a kill
    /// between the two leaves the record of the net before, which is still whole.
    fn write(&self, store: &nn::VarStore, saved: &SavedProgress) -> Result<(), TrexError> {
        let write = || -> Result<(), CheckpointError> {
            std::fs::create_dir_all(&self.dir)
                .map_err(|source| CheckpointError::Io { path: self.dir.clone(), source })?;
            let (path, staged) = (self.dir.join(PROGRESS_TENSORS_FILE), self.dir.join("nets.staged.safetensors"));
            store
                .save(&staged)
                .map_err(|e| CheckpointError::Tensors { path: staged.clone(), message: e.to_string() })?;
            std::fs::rename(&staged, &path).map_err(|source| CheckpointError::Io { path, source })?;
            let staged = self.dir.join("progress.staged.json");
            write_json(staged.clone(), saved)?;
            let path = self.dir.join(PROGRESS_FILE);
            std::fs::rename(&staged, &path).map_err(|source| CheckpointError::Io { path, source })
        };
        write().map_err(|source| self.error(source))
    }

    fn error(&self, source: CheckpointError) -> TrexError {
        TrexError::Progress { dir: self.dir.clone(), source }
    }
}

/// What the nets learn from, as a digest: a progress kept on other data is not gone on with.
fn data_sha256(inputs: &Tensor, trajectories: &[RankedTrajectory]) -> String {
    let mut hash = Sha256::new();
    for value in to_vec_f32(&inputs.contiguous().view([-1])) {
        hash.update(value.to_le_bytes());
    }
    for trajectory in trajectories {
        hash.update(trajectory.rank.to_le_bytes());
        hash.update((trajectory.rows.len() as u64).to_le_bytes());
        trajectory.rows.iter().for_each(|row| hash.update(row.to_le_bytes()));
    }
    hash.finalize().iter().map(|byte| format!("{byte:02x}")).collect()
}

/// The mean of every learned reward the agent has been paid so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RunningMean {
    pub mean: f64,
    pub count: u64,
}

impl RunningMean {
    /// Takes in a batch of rewards.
    pub fn update(&mut self, values: &[f64]) {
        if values.is_empty() {
            return;
        }
        let batch_mean = values.iter().sum::<f64>() / values.len() as f64;
        self.count += values.len() as u64;
        self.mean += (batch_mean - self.mean) * values.len() as f64 / self.count as f64;
    }
}

/// A trajectory's rows in the observation matrix, in time order, and its rank: of two
/// trajectories, the one of higher `rank` is the better.
#[derive(Debug, Clone, PartialEq)]
pub struct RankedTrajectory {
    pub rank: f64,
    pub rows: Vec<i64>,
}

/// Each demonstration as a trajectory, ranked by its confidence: for stage bags, whose
/// confidences grow with the checkpoints, this is the paper's time prior (ckpt3 > ckpt2 > ckpt1).
pub fn ranked_by_confidence(demos: &Demonstrations) -> Result<Vec<RankedTrajectory>, TrexError> {
    let mut rows = vec![vec![]; demos.demos.len()];
    for (row, &demo) in demos.demo_of_pair.iter().enumerate() {
        rows[demo as usize].push(row as i64);
    }
    let mut ranked = vec![];
    for (demo, rows) in demos.demos.iter().zip(rows).filter(|(_, rows)| !rows.is_empty()) {
        ranked.push((demo.confidence.ok_or_else(|| TrexError::NoConfidence(demo.demo_id.clone()))?, rows));
    }
    if let Some((first, _)) = ranked.first().filter(|(first, _)| ranked.iter().all(|(c, _)| c == first)) {
        return Err(TrexError::OneRank(*first));
    }
    Ok(ranked.into_iter().map(|(rank, rows)| RankedTrajectory { rank, rows }).collect())
}

/// Consecutive rows of one trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snippet {
    pub trajectory: usize,
    pub start: usize,
    pub steps: usize,
}

/// Two snippets of equal length from trajectories of different ranks, the better first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnippetPair {
    pub better: Snippet,
    pub worse: Snippet,
}

/// Whether ranks `a` and `b` differ, by at least `min_rank_gap`. Levels such as 0.05·k lie a
/// rounding error either side of their nominal gaps.
fn far_enough(a: f64, b: f64, min_rank_gap: f64) -> bool {
    a != b && (a - b).abs() >= min_rank_gap - 1e-9
}

/// Whether any two of `trajectories` can be paired.
fn can_pair(trajectories: &[RankedTrajectory], min_rank_gap: f64) -> bool {
    let (low, high) =
        trajectories.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), t| (l.min(t.rank), h.max(t.rank)));
    !trajectories.is_empty() && far_enough(low, high, min_rank_gap)
}

/// `count` snippet pairs: two trajectories whose ranks differ, by at least `min_rank_gap`, each
/// cut at a random start.
pub fn snippet_pairs(
    trajectories: &[RankedTrajectory],
    count: usize,
    steps: usize,
    min_rank_gap: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<SnippetPair> {
    let ranks: Vec<f64> = trajectories.iter().map(|t| t.rank).collect();
    assert!(
        can_pair(trajectories, min_rank_gap),
        "snippet pairs need two trajectories {min_rank_gap} or more apart in rank"
    );
    let mut pairs = Vec::with_capacity(count);
    while pairs.len() < count {
        let (a, b) = (rng.random_range(0..trajectories.len()), rng.random_range(0..trajectories.len()));
        if !far_enough(ranks[a], ranks[b], min_rank_gap) {
            continue;
        }
        let (better, worse) = if ranks[a] > ranks[b] { (a, b) } else { (b, a) };
        let steps = steps.min(trajectories[a].rows.len()).min(trajectories[b].rows.len());
        let mut cut = |t: usize| Snippet {
            trajectory: t,
            start: rng.random_range(0..=trajectories[t].rows.len() - steps),
            steps,
        };
        pairs.push(SnippetPair { better: cut(better), worse: cut(worse) });
    }
    pairs
}

/// Each net's share of held-out pairs it ranks right, and how long the ensemble took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrexReport {
    pub validation_accuracy: Vec<f64>,
    pub training_pairs: usize,
    pub validation_pairs: usize,
    pub seconds: f64,
}

/// Each step's input to the reward nets: its observation, and its action where they see it.
pub fn reward_inputs(include_action: bool, observations: &Tensor, actions: &Tensor) -> Tensor {
    match include_action {
        true => Tensor::cat(&[observations, actions], 1),
        false => observations.shallow_clone(),
    }
}

/// The ensemble's learned reward of a step: each net's output over its scale, averaged, then
/// clipped.
pub struct LearnedReward {
    store: nn::VarStore,
    nets: Vec<nn::Sequential>,
    include_action: bool,
    input_mean: Tensor,
    input_std: Tensor,
    /// Each net's standard deviation over the demonstrations.
    scales: Tensor,
    /// w of the control cost w·|a|² subtracted from the reward PPO maximizes.
    control_cost_weight: f64,
    /// What PPO's reward is centred on, where the config centres it.
    running_mean: Option<RunningMean>,
    pub report: TrexReport,
}

/// A ReLU net with all parameters 0: [`LearnedReward::learn`] draws them from its own seed, not
/// from libtorch's process-wide generator, which other work in the process may be drawing from.
fn reward_net(path: &nn::Path, inputs: i64, hidden: &[i64]) -> nn::Sequential {
    let zero = nn::LinearConfig { ws_init: nn::Init::Const(0.0), bs_init: Some(nn::Init::Const(0.0)), bias: true };
    let mut net = nn::seq();
    let mut width = inputs;
    for (i, &h) in hidden.iter().enumerate() {
        net = net.add(nn::linear(path / format!("fc{i}"), width, h, zero)).add_fn(|x| x.relu());
        width = h;
    }
    net.add(nn::linear(path / format!("fc{}", hidden.len()), width, 1, zero))
}

/// Draws `parameters` (a net's, by name) uniformly within ±1/√fan-in, as PyTorch's `Linear`
/// initializes, from `rng`.
fn initialize(parameters: &std::collections::HashMap<String, Tensor>, rng: &mut ChaCha8Rng) {
    let mut names: Vec<&String> = parameters.keys().collect();
    names.sort();
    for name in names {
        let layer = name.rsplit_once('.').map_or(name.as_str(), |(layer, _)| layer);
        let fan_in = parameters[&format!("{layer}.weight")].size()[1] as f64;
        let bound = 1.0 / fan_in.sqrt();
        let tensor = &parameters[name];
        let values: Vec<f32> = (0..tensor.numel()).map(|_| rng.random_range(-bound..bound) as f32).collect();
        tch::no_grad(|| tensor.shallow_clone().copy_(&Tensor::from_slice(&values).view(tensor.size().as_slice())));
    }
}

impl LearnedReward {
    fn empty(input_dim: usize, config: &TrexConfig) -> LearnedReward {
        let store = nn::VarStore::new(Device::Cpu);
        let root = store.root();
        let nets = (0..config.models)
            .map(|k| reward_net(&(&root / format!("net{k}")), input_dim as i64, &config.hidden))
            .collect();
        // Named as when the inputs were observations only, so that older checkpoints load.
        let input_mean = root.zeros_no_train("observation_mean", &[input_dim as i64]);
        let input_std = root.ones_no_train("observation_std", &[input_dim as i64]);
        let scales = root.ones_no_train("scales", &[config.models as i64]);
        let report = TrexReport { validation_accuracy: vec![], training_pairs: 0, validation_pairs: 0, seconds: 0.0 };
        LearnedReward {
            store,
            nets,
            include_action: config.include_action,
            input_mean,
            input_std,
            scales,
            control_cost_weight: 0.0,
            running_mean: config.center_rewards.then(RunningMean::default),
            report,
        }
    }

    /// Learns the ensemble from `trajectories`, whose rows index `inputs` (from
    /// [`reward_inputs`]), on snippet pairs whose ranks differ by at least `min_rank_gap`;
    /// with `progress`, each net is kept as it finishes, and kept nets are not learned again.
    pub fn learn(
        inputs: &Tensor,
        trajectories: &[RankedTrajectory],
        min_rank_gap: f64,
        config: &TrexConfig,
        rng: &mut ChaCha8Rng,
        progress: Option<&LearningProgress>,
    ) -> Result<LearnedReward, TrexError> {
        LearnedReward::learn_nets(inputs, trajectories, min_rank_gap, config, rng, progress, config.models)
    }

    /// [`LearnedReward::learn`], stopping as if asked to once `last_net` nets are finished.
    fn learn_nets(
        inputs: &Tensor,
        trajectories: &[RankedTrajectory],
        min_rank_gap: f64,
        config: &TrexConfig,
        rng: &mut ChaCha8Rng,
        progress: Option<&LearningProgress>,
        last_net: usize,
    ) -> Result<LearnedReward, TrexError> {
        for (what, value) in [
            ("models", config.models),
            ("pairs", config.pairs),
            ("snippet_steps", config.snippet_steps),
            ("batch_pairs", config.batch_pairs),
        ] {
            if value == 0 {
                return Err(TrexError::Setting { what, value: value.to_string() });
            }
        }
        if !can_pair(trajectories, min_rank_gap) {
            return Err(TrexError::NoPairs(min_rank_gap));
        }
        let started = std::time::Instant::now();
        let data_sha256 = match progress {
            Some(_) => data_sha256(inputs, trajectories),
            None => String::new(),
        };
        let saved = progress.map(|p| p.read(&data_sha256)).transpose()?.flatten();
        let mut reward = LearnedReward::empty(inputs.size()[1] as usize, config);
        if config.standardize_observations {
            tch::no_grad(|| {
                reward.input_mean.copy_(&inputs.mean_dim(0, false, Kind::Float));
                reward.input_std.copy_(&(inputs.std_dim(0, false, false) + 1e-6));
            });
        }
        let inputs = reward.standardize(inputs);

        let mut pairs = snippet_pairs(trajectories, config.pairs, config.snippet_steps, min_rank_gap, rng);
        pairs.shuffle(rng);
        let held_out = ((pairs.len() as f64 * config.validation_fraction).round() as usize).min(pairs.len() - 1);
        let (validation, training) = pairs.split_at(held_out);

        let (mut accuracy, mut seconds_before, mut first_net) = (Vec::with_capacity(config.models), 0.0, 0);
        if let (Some(saved), Some(progress)) = (saved, progress) {
            let path = progress.dir.join(PROGRESS_TENSORS_FILE);
            reward
                .store
                .load(&path)
                .map_err(|e| progress.error(CheckpointError::Tensors { path: path.clone(), message: e.to_string() }))?;
            (accuracy, seconds_before, first_net, *rng) =
                (saved.validation_accuracy, saved.seconds, saved.nets_done, saved.rng);
            log::info!(
                "reward learning: {first_net} of {} nets kept in {}, going on from there",
                config.models,
                progress.dir.display()
            );
        }
        let seconds = || seconds_before + started.elapsed().as_secs_f64();
        for (k, net) in reward.nets.iter().enumerate().skip(first_net) {
            if let Some(progress) = progress.filter(|_| k >= last_net) {
                return Err(TrexError::Stopped { nets_done: k, models: config.models, dir: progress.dir.clone() });
            }
            let path = format!("net{k}.");
            let mut variables = reward.store.variables();
            variables.retain(|name, _| name.starts_with(&path));
            initialize(&variables, rng);
            let parameters: Vec<Tensor> = variables.into_values().collect();
            let mut adam = nn::Adam::default().build(&reward.store, config.learning_rate).expect("an Adam optimizer");
            for step in 0..config.iterations {
                // A line a quarter of the way through each net: the whole can take many minutes.
                if step > 0 && step % config.iterations.div_ceil(4).max(1) == 0 {
                    let done = (k as u64 * config.iterations + step) as f64
                        / (config.models as u64 * config.iterations) as f64;
                    log::info!(
                        "reward learning: net {} of {}, step {step} of {}; {:.0}% done after {:.0} s",
                        k + 1,
                        config.models,
                        config.iterations,
                        100.0 * done,
                        seconds()
                    );
                }
                if let Some(progress) = progress.filter(|p| p.stop.load(Ordering::SeqCst)) {
                    return Err(TrexError::Stopped { nets_done: k, models: config.models, dir: progress.dir.clone() });
                }
                let batch: Vec<SnippetPair> =
                    (0..config.batch_pairs).map(|_| training[rng.random_range(0..training.len())]).collect();
                let returns = snippet_returns(net, &inputs, trajectories, &batch);
                // Bradley–Terry: the better snippet, first, is the class to predict.
                let loss = -returns.log_softmax(1, Kind::Float).select(1, 0).mean(Kind::Float);
                let l2 =
                    parameters.iter().map(|w| w.square().sum(Kind::Float)).fold(Tensor::from(0.0f32), |a, b| a + b);
                adam.backward_step(&(loss + l2 * config.l2));
            }
            accuracy.push(tch::no_grad(|| ranking_accuracy(net, &inputs, trajectories, validation)));
            log::info!(
                "reward learning: net {} of {} done after {:.0} s, ranking {:.3} of its held-out pairs right",
                k + 1,
                config.models,
                seconds(),
                accuracy[k]
            );
            let scale = tch::no_grad(|| net.forward(&inputs).std(false).double_value(&[]));
            tch::no_grad(|| {
                let _ = reward.scales.get(k as i64).fill_(scale.max(1e-6));
            });
            if let Some(progress) = progress {
                let saved = SavedProgress {
                    key: progress.key.clone(),
                    data_sha256: data_sha256.clone(),
                    nets_done: k + 1,
                    validation_accuracy: accuracy.clone(),
                    seconds: seconds(),
                    rng: rng.clone(),
                };
                progress.write(&reward.store, &saved)?;
            }
        }
        reward.report = TrexReport {
            validation_accuracy: accuracy,
            training_pairs: training.len(),
            validation_pairs: validation.len(),
            seconds: seconds(),
        };
        Ok(reward)
    }

    /// The same reward, with PPO's reward less `weight`·|a|².
    pub fn with_control_cost(self, weight: f64) -> Result<LearnedReward, TrexError> {
        if !(weight.is_finite() && weight >= 0.0) {
            return Err(TrexError::ControlCostWeight(weight));
        }
        Ok(LearnedReward { control_cost_weight: weight, ..self })
    }

    /// w of the control cost w·|a|² that PPO's reward subtracts.
    pub fn control_cost_weight(&self) -> f64 {
        self.control_cost_weight
    }

    /// The control cost w·|a|² of one action.
    pub fn control_cost(&self, action: impl IntoIterator<Item = f64>) -> f64 {
        self.control_cost_weight * action.into_iter().map(|x| x.powi(2)).sum::<f64>()
    }

    fn standardize(&self, inputs: &Tensor) -> Tensor {
        (inputs - &self.input_mean) / &self.input_std
    }

    /// The learned reward of each row of `inputs` (from [`reward_inputs`]).
    pub fn of_inputs(&self, inputs: &Tensor) -> Tensor {
        self.unclipped(inputs).clamp(-REWARD_CLIP, REWARD_CLIP)
    }

    /// The ensemble's mean of each net's reward over its scale.
    fn unclipped(&self, inputs: &Tensor) -> Tensor {
        tch::no_grad(|| {
            let inputs = self.standardize(inputs);
            let each: Vec<Tensor> = self.nets.iter().map(|net| net.forward(&inputs).view([-1])).collect();
            (Tensor::stack(&each, 1) / &self.scales).mean_dim(1, false, Kind::Float)
        })
    }

    /// The running mean PPO's reward is centred on, where the config centres it.
    pub fn running_mean(&self) -> Option<RunningMean> {
        self.running_mean
    }

    /// The learned reward of each step, its observation and action a row of each.
    pub fn of_steps(&self, observations: &Tensor, actions: &Tensor) -> Tensor {
        self.of_inputs(&reward_inputs(self.include_action, observations, actions))
    }

    /// A score per demonstrated pair from the learned reward, exp(r) over its mean: the
    /// Bradley–Terry model's per-step preference, on the scale of a weight.
    pub fn pair_scores(&self, demos: &Demonstrations) -> Vec<f64> {
        let reward = self.of_steps(&demos.observation_tensor(Device::Cpu), &demos.action_tensor(Device::Cpu));
        let preference = (&reward - reward.max()).exp();
        let scores = &preference / preference.mean(Kind::Float);
        to_vec_f32(&scores).into_iter().map(f64::from).collect()
    }

    /// Writes the ensemble into a checkpoint directory.
    pub fn save(&self, dir: &Path) -> Result<(), CheckpointError> {
        let path = dir.join(TREX_TENSORS_FILE);
        self.store.save(&path).map_err(|e| CheckpointError::Tensors { path, message: e.to_string() })?;
        write_json(dir.join(TREX_REPORT_FILE), &self.report)?;
        match &self.running_mean {
            Some(running_mean) => write_json(dir.join(TREX_RUNNING_MEAN_FILE), running_mean),
            None => Ok(()),
        }
    }

    /// Reads an ensemble that [`LearnedReward::save`] wrote, for steps of `observation_dim`
    /// observations and `action_dim` actions.
    pub fn load(
        dir: &Path,
        observation_dim: usize,
        action_dim: usize,
        config: &TrexConfig,
    ) -> Result<LearnedReward, CheckpointError> {
        let input_dim = observation_dim + if config.include_action { action_dim } else { 0 };
        let mut reward = LearnedReward::empty(input_dim, config);
        reward.report = read_json(dir.join(TREX_REPORT_FILE))?;
        let path = dir.join(TREX_TENSORS_FILE);
        reward.store.load(&path).map_err(|e| CheckpointError::Tensors { path, message: e.to_string() })?;
        if config.center_rewards {
            let path = dir.join(TREX_RUNNING_MEAN_FILE);
            if !path.exists() {
                let what = "no running mean of the learned reward, so the run did not centre it: set center_rewards \
                            to false in the run's config.yaml to resume it as it was trained"
                    .to_string();
                return Err(CheckpointError::Mismatch { path, what });
            }
            reward.running_mean = Some(read_json(path)?);
        }
        Ok(reward)
    }
}

fn write_json(path: std::path::PathBuf, value: &impl Serialize) -> Result<(), CheckpointError> {
    let json =
        serde_json::to_vec_pretty(value).map_err(|source| CheckpointError::State { path: path.clone(), source })?;
    std::fs::write(&path, json).map_err(|source| CheckpointError::Io { path, source })
}

fn read_json<T: serde::de::DeserializeOwned>(path: std::path::PathBuf) -> Result<T, CheckpointError> {
    let bytes = std::fs::read(&path).map_err(|source| CheckpointError::Io { path: path.clone(), source })?;
    serde_json::from_slice(&bytes).map_err(|source| CheckpointError::State { path, source })
}

/// Each pair's two summed rewards, `[pairs, 2]`, the better snippet's first.
fn snippet_returns(
    net: &nn::Sequential,
    inputs: &Tensor,
    trajectories: &[RankedTrajectory],
    pairs: &[SnippetPair],
) -> Tensor {
    let (mut rows, mut segment) = (vec![], vec![]);
    for (i, pair) in pairs.iter().enumerate() {
        for (side, snippet) in [pair.better, pair.worse].into_iter().enumerate() {
            let trajectory = &trajectories[snippet.trajectory].rows;
            rows.extend_from_slice(&trajectory[snippet.start..snippet.start + snippet.steps]);
            segment.extend(std::iter::repeat_n((2 * i + side) as i64, snippet.steps));
        }
    }
    let rewards = net.forward(&inputs.index_select(0, &Tensor::from_slice(&rows))).view([-1]);
    let sums = Tensor::zeros([2 * pairs.len() as i64], (Kind::Float, Device::Cpu));
    sums.index_add(0, &Tensor::from_slice(&segment), &rewards).view([-1, 2])
}

/// The share of `pairs` whose better snippet gets the larger summed reward.
fn ranking_accuracy(
    net: &nn::Sequential,
    inputs: &Tensor,
    trajectories: &[RankedTrajectory],
    pairs: &[SnippetPair],
) -> f64 {
    if pairs.is_empty() {
        return f64::NAN;
    }
    let returns = snippet_returns(net, inputs, trajectories, pairs);
    returns.select(1, 0).gt_tensor(&returns.select(1, 1)).to_kind(Kind::Float).mean(Kind::Float).double_value(&[])
}

/// The share of `pairs` whose better snippet the ensemble's reward ranks higher.
pub fn ensemble_ranking_accuracy(
    reward: &LearnedReward,
    inputs: &Tensor,
    trajectories: &[RankedTrajectory],
    pairs: &[SnippetPair],
) -> f64 {
    let per_row = reward.of_inputs(inputs);
    let sum = |s: Snippet| {
        let rows = &trajectories[s.trajectory].rows[s.start..s.start + s.steps];
        per_row.index_select(0, &Tensor::from_slice(rows)).sum(Kind::Float).double_value(&[])
    };
    pairs.iter().filter(|p| sum(p.better) > sum(p.worse)).count() as f64 / pairs.len() as f64
}

impl RewardSource for LearnedReward {
    fn rewards(&mut self, rollout: &Rollout) -> Vec<f64> {
        let observations = Tensor::from_slice(&rollout.raw_observations).view([-1, rollout.observation_dim as i64]);
        // The actions the env applied, which the reward may see, and its own control cost charged.
        let applied = Tensor::from_slice(&rollout.applied_actions).view([-1, rollout.action_dim as i64]);
        let inputs = reward_inputs(self.include_action, &observations, &applied);
        let learned: Vec<f64> = to_vec_f32(&self.unclipped(&inputs)).into_iter().map(f64::from).collect();
        // As D-REX's code does: the running mean takes in this batch first, then centres it.
        let center = self.running_mean.as_mut().map_or(0.0, |running| {
            running.update(&learned);
            running.mean
        });
        let actions = rollout.applied_actions.chunks(rollout.action_dim);
        learned
            .into_iter()
            .zip(actions)
            .map(|(r, a)| {
                (r - center).clamp(-REWARD_CLIP, REWARD_CLIP) - self.control_cost(a.iter().map(|&x| f64::from(x)))
            })
            .collect()
    }

    fn metrics(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut row = serde_json::Map::new();
        if let Some(running) = &self.running_mean {
            row.insert("learned_reward_mean".into(), running.mean.into());
        }
        row
    }

    fn save(&self, checkpoint: &Path) -> Result<(), CheckpointError> {
        LearnedReward::save(self, checkpoint)
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::gail::DemoInfo;

    /// Trajectories whose first observation drifts up with their confidence, under noise.
    fn drifting(confidences: &[f64], steps: usize, rng: &mut ChaCha8Rng) -> Demonstrations {
        let (mut observations, mut actions, mut demo_of_pair) = (vec![], vec![], vec![]);
        for (demo, &c) in confidences.iter().enumerate() {
            for _ in 0..steps {
                observations.extend([c as f32 + rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)]);
                actions.push(0.0);
                demo_of_pair.push(demo as u32);
            }
        }
        let info =
            |d: usize, c| DemoInfo { demo_id: format!("d{d}"), operator_name: format!("o{d}"), confidence: Some(c) };
        Demonstrations {
            observation_dim: 2,
            action_dim: 1,
            observations,
            actions,
            demo_of_pair,
            demos: confidences.iter().enumerate().map(|(d, &c)| info(d, c)).collect(),
        }
    }

    /// A one-env rollout of `raw_observations`, whose policy sampled `actions` and whose env applied
    /// `applied_actions`.
    fn one_env_rollout(
        observation_dim: usize,
        raw_observations: Vec<f32>,
        actions: Vec<f32>,
        applied_actions: Vec<f32>,
    ) -> Rollout {
        let steps = raw_observations.len() / observation_dim;
        Rollout {
            num_envs: 1,
            observation_dim,
            action_dim: actions.len() / steps,
            observations: vec![0.0; raw_observations.len()],
            raw_observations,
            actions,
            applied_actions,
            env_rewards: vec![0.0; steps],
            terminated: vec![false; steps],
            truncated: vec![false; steps],
            truncated_observations: vec![],
            last_observations: vec![0.0; observation_dim],
            finished_episodes: vec![],
        }
    }

    /// A small ensemble that learns in moments.
    fn small(models: usize, pairs: usize, iterations: u64, hidden: Vec<i64>) -> TrexConfig {
        TrexConfig { models, pairs, iterations, hidden, ..Default::default() }
    }

    #[test]
    fn ppo_reward_is_the_learned_reward_less_the_control_cost_of_the_applied_action() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let demos = drifting(&[0.0, 1.0], 200, &mut rng);
        let config = small(2, 200, 50, vec![8]);
        let trajectories = ranked_by_confidence(&demos).unwrap();
        let observations = demos.observation_tensor(Device::Cpu);
        let learn =
            || LearnedReward::learn(&observations, &trajectories, 0.0, &config, &mut rng.clone(), None).unwrap();
        let rollout =
            one_env_rollout(2, vec![0.5, -0.2, 1.5, 0.3], vec![3.0, -0.5, 0.0, 2.0], vec![1.0, -0.5, 0.0, 1.0]);
        let learned = learn().rewards(&rollout);
        let charged = learn().with_control_cost(0.1).unwrap().rewards(&rollout);
        for (got, want) in charged.iter().zip([learned[0] - 0.1 * 1.25, learned[1] - 0.1 * 1.0]) {
            assert!((got - want).abs() < 1e-12, "{got} against {want}");
        }
        for bad in [-0.1, f64::NAN, f64::INFINITY] {
            let err = learn().with_control_cost(bad).err().expect("a bad weight was taken");
            assert!(err.to_string().contains("control_cost_weight"), "{err}");
        }
    }

    #[test]
    fn only_standardized_inputs_make_the_reward_blind_to_each_observations_units() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let demos = drifting(&[0.0, 1.0], 100, &mut rng);
        let trajectories = ranked_by_confidence(&demos).unwrap();
        let observations = demos.observation_tensor(Device::Cpu);
        let rescaled = &observations * Tensor::from_slice(&[10.0f32, 0.1]) + 3.0;
        let rewards = |standardize_observations| {
            let config = TrexConfig { standardize_observations, ..small(1, 100, 20, vec![8]) };
            [&observations, &rescaled].map(|inputs| {
                let reward = LearnedReward::learn(inputs, &trajectories, 0.0, &config, &mut rng.clone(), None).unwrap();
                reward.of_inputs(inputs)
            })
        };
        let [original, rescaled] = rewards(true);
        assert!(original.allclose(&rescaled, 1e-3, 1e-4, false), "standardized inputs saw the units");
        let [original, rescaled] = rewards(false);
        assert!(!original.allclose(&rescaled, 1e-3, 1e-4, false), "raw inputs did not see the units");
    }

    #[test]
    fn trajectories_are_ranked_by_confidence_and_refused_without_two_ranks() {
        let demos = drifting(&[0.5, 0.2, 1.0, 0.2], 3, &mut ChaCha8Rng::seed_from_u64(0));
        let ranked = ranked_by_confidence(&demos).unwrap();
        assert_eq!(ranked.iter().map(|t| t.rank).collect::<Vec<_>>(), [0.5, 0.2, 1.0, 0.2]);
        assert_eq!(ranked[2].rows, [6, 7, 8]);
        assert!(matches!(
            ranked_by_confidence(&drifting(&[0.3, 0.3], 3, &mut ChaCha8Rng::seed_from_u64(0))),
            Err(TrexError::OneRank(_))
        ));
        let mut unlabelled = demos.clone();
        unlabelled.demos[1].confidence = None;
        let err = ranked_by_confidence(&unlabelled).unwrap_err();
        assert!(err.to_string().contains("\"d1\""), "{err}");
    }

    #[test]
    fn snippets_pair_different_ranks_better_first_within_their_trajectories() {
        let demos = drifting(&[0.2, 1.0, 0.6], 50, &mut ChaCha8Rng::seed_from_u64(0));
        let mut trajectories = ranked_by_confidence(&demos).unwrap();
        trajectories[2].rows.truncate(10);
        for pair in snippet_pairs(&trajectories, 300, 40, 0.0, &mut ChaCha8Rng::seed_from_u64(1)) {
            let (b, w) = (pair.better, pair.worse);
            assert!(trajectories[b.trajectory].rank > trajectories[w.trajectory].rank);
            assert_eq!(b.steps, w.steps);
            let expected = if b.trajectory == 2 || w.trajectory == 2 { 10 } else { 40 };
            assert_eq!(b.steps, expected);
            for s in [b, w] {
                assert!(s.start + s.steps <= trajectories[s.trajectory].rows.len());
            }
        }
    }

    #[test]
    fn snippets_respect_the_minimum_rank_gap() {
        let demos = drifting(&[0.0, 0.1, 0.5], 50, &mut ChaCha8Rng::seed_from_u64(0));
        let trajectories = ranked_by_confidence(&demos).unwrap();
        for pair in snippet_pairs(&trajectories, 100, 40, 0.3, &mut ChaCha8Rng::seed_from_u64(1)) {
            assert_eq!(pair.better.trajectory, 2, "only 0.5 lies 0.3 or more above another rank");
        }
    }

    #[test]
    fn a_reward_that_sees_the_action_ranks_by_it_and_reads_the_applied_action() {
        // The rank shows in the action alone: swap `drifting`'s first observation column into the action.
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut demos = drifting(&[0.0, 1.0], 300, &mut rng);
        for (row, action) in demos.actions.iter_mut().enumerate() {
            *action = std::mem::replace(&mut demos.observations[2 * row], rng.random_range(-1.0..1.0));
        }
        let trajectories = ranked_by_confidence(&demos).unwrap();
        let (observations, actions) = (demos.observation_tensor(Device::Cpu), demos.action_tensor(Device::Cpu));
        let held_out = snippet_pairs(&trajectories, 200, 40, 0.0, &mut ChaCha8Rng::seed_from_u64(9));
        let accuracy = |include_action| {
            let config = TrexConfig { include_action, ..small(1, 300, 200, vec![16]) };
            let inputs = reward_inputs(include_action, &observations, &actions);
            let reward = LearnedReward::learn(&inputs, &trajectories, 0.0, &config, &mut rng.clone(), None).unwrap();
            (ensemble_ranking_accuracy(&reward, &inputs, &trajectories, &held_out), reward)
        };
        let (blind, _) = accuracy(false);
        let (seeing, mut reward) = accuracy(true);
        assert!(blind < 0.75 && seeing >= 0.9, "ranked {blind:.3} without the action and {seeing:.3} with it");

        let rollout = one_env_rollout(2, vec![0.1, 0.2, 0.3, 0.4], vec![5.0, -5.0], vec![1.0, -1.0]);
        let want = reward.of_steps(
            &Tensor::from_slice(&rollout.raw_observations).view([2, 2]),
            &Tensor::from_slice(&rollout.applied_actions).view([2, 1]),
        );
        let got = reward.rewards(&rollout);
        for (got, want) in got.iter().zip(to_vec_f32(&want)) {
            assert!((got - f64::from(want)).abs() < 1e-6, "{got} against {want}");
        }
    }

    #[test]
    fn the_learned_reward_ranks_held_out_snippets_and_survives_a_save() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let demos = drifting(&[0.0, 0.5, 1.0], 300, &mut rng);
        let trajectories = ranked_by_confidence(&demos).unwrap();
        let config = small(2, 400, 300, vec![32, 32]);
        let observations = demos.observation_tensor(Device::Cpu);
        let reward = LearnedReward::learn(&observations, &trajectories, 0.0, &config, &mut rng, None).unwrap();
        assert_eq!(reward.report.validation_accuracy.len(), 2);
        let held_out = snippet_pairs(&trajectories, 200, 40, 0.0, &mut ChaCha8Rng::seed_from_u64(9));
        let accuracy = ensemble_ranking_accuracy(&reward, &observations, &trajectories, &held_out);
        assert!(accuracy >= 0.9, "the learned reward ranked {accuracy:.3} of the snippet pairs right");

        let one_level = [trajectories[0].clone()];
        let refused = LearnedReward::learn(&observations, &one_level, 0.0, &config, &mut rng, None);
        assert!(matches!(refused, Err(TrexError::NoPairs(_))), "one rank alone gave no error");

        let dir = tempfile::tempdir().unwrap();
        reward.save(dir.path()).unwrap();
        let loaded = LearnedReward::load(dir.path(), 2, 1, &config).unwrap();
        assert!(loaded.of_inputs(&observations).equal(&reward.of_inputs(&observations)));
        assert_eq!(loaded.report, reward.report);
        let scores = reward.pair_scores(&demos);
        let mean = scores.iter().sum::<f64>() / scores.len() as f64;
        assert!((mean - 1.0).abs() < 1e-4, "{mean}");
    }

    #[test]
    fn a_learning_stopped_between_nets_goes_on_to_the_same_reward_and_not_on_other_data() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let demos = drifting(&[0.0, 0.5, 1.0], 100, &mut rng);
        let trajectories = ranked_by_confidence(&demos).unwrap();
        let observations = demos.observation_tensor(Device::Cpu);
        let config = small(3, 200, 30, vec![8]);
        let learn = |inputs: &Tensor, progress: Option<&LearningProgress>, last_net| {
            LearnedReward::learn_nets(inputs, &trajectories, 0.0, &config, &mut rng.clone(), progress, last_net)
        };
        let whole = learn(&observations, None, 3).unwrap();

        let dir = tempfile::tempdir().unwrap();
        let (go_on, stop) = (AtomicBool::new(false), AtomicBool::new(true));
        let progress =
            |name: &str, key: &str, stop| LearningProgress { dir: dir.path().join(name), key: key.into(), stop };
        let kept = progress("kept", "run", &go_on);
        let stopped = learn(&observations, Some(&kept), 1).err().expect("went on past the first net");
        assert!(matches!(stopped, TrexError::Stopped { nets_done: 1, models: 3, .. }), "{stopped}");
        assert!(stopped.to_string().contains("1 of 3 nets") && stopped.to_string().contains("kept"), "{stopped}");
        // The kept net is read, not learned again: its recorded accuracy, marked, comes back.
        let record = kept.dir.join(PROGRESS_FILE);
        let mut saved: serde_json::Value = serde_json::from_slice(&std::fs::read(&record).unwrap()).unwrap();
        saved["validation_accuracy"][0] = (-1.0).into();
        std::fs::write(&record, serde_json::to_vec(&saved).unwrap()).unwrap();
        let mut accuracy = whole.report.validation_accuracy.clone();
        accuracy[0] = -1.0;
        // Gone on with, and once more with every net kept, as when a run is killed after learning.
        for _ in 0..2 {
            let went_on = learn(&observations, Some(&kept), 3).unwrap();
            assert!(went_on.of_inputs(&observations).equal(&whole.of_inputs(&observations)));
            assert_eq!(went_on.report.validation_accuracy, accuracy);
        }

        let asked = progress("asked", "run", &stop);
        let err = learn(&observations, Some(&asked), 3).err().expect("a stop was not heard");
        assert!(matches!(err, TrexError::Stopped { nets_done: 0, .. }), "{err}");
        assert!(!asked.dir.exists(), "no net was finished, yet something was kept");

        let other_settings = progress("kept", "another run", &go_on);
        let err = learn(&observations, Some(&other_settings), 3).err().expect("went on with other settings");
        assert!(matches!(err, TrexError::OtherProgress { .. }) && err.to_string().contains("kept"), "{err}");
        let err = learn(&(&observations * 2.0), Some(&kept), 3).err().expect("went on with other data");
        assert!(matches!(err, TrexError::OtherProgress { .. }), "{err}");
    }

    #[test]
    fn a_centred_reward_is_less_its_running_mean_over_every_step_paid_and_resumes_with_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let demos = drifting(&[0.0, 1.0], 100, &mut rng);
        let trajectories = ranked_by_confidence(&demos).unwrap();
        let observations = demos.observation_tensor(Device::Cpu);
        let learn = |center_rewards| {
            let config = TrexConfig { center_rewards, ..small(1, 100, 20, vec![8]) };
            LearnedReward::learn(&observations, &trajectories, 0.0, &config, &mut rng.clone(), None).unwrap()
        };
        let first = one_env_rollout(2, vec![0.0, 0.0, 1.0, 0.0, 2.0, 0.0], vec![0.0; 3], vec![0.0; 3]);
        let second = one_env_rollout(2, vec![-1.0, 0.0, 3.0, 0.0], vec![0.0; 2], vec![0.0; 2]);
        let (mut plain, mut centred) = (learn(false), learn(true));
        assert_eq!((plain.running_mean(), centred.running_mean()), (None, Some(RunningMean::default())));
        let learned: Vec<f64> = [&first, &second].iter().flat_map(|r| plain.rewards(r)).collect();
        let spread = learned.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - learned.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(spread > 1e-3, "the rollouts' learned rewards are all alike: {learned:?}");

        let mean_of = |values: &[f64]| values.iter().sum::<f64>() / values.len() as f64;
        let got = centred.rewards(&first);
        let center = mean_of(&learned[..3]);
        assert!((center - mean_of(&learned)).abs() > 1e-4, "the two batches' means are alike, so the test cannot tell");
        for (got, want) in got.iter().zip(&learned[..3]) {
            assert!((got - (want - center)).abs() < 1e-9, "{got} against {want} less {center}");
        }
        let dir = tempfile::tempdir().unwrap();
        centred.save(dir.path()).unwrap();
        let config = TrexConfig { center_rewards: true, ..small(1, 100, 20, vec![8]) };
        let mut resumed = LearnedReward::load(dir.path(), 2, 1, &config).unwrap();
        let center = mean_of(&learned);
        for reward in [&mut centred, &mut resumed] {
            let got = reward.rewards(&second);
            for (got, want) in got.iter().zip(&learned[3..]) {
                assert!((got - (want - center)).abs() < 1e-9, "{got} against {want} less {center}");
            }
            assert_eq!(reward.running_mean().unwrap().count, 5);
        }
        assert!(centred.metrics().contains_key("learned_reward_mean") && plain.metrics().is_empty());

        // A checkpoint of a run that did not centre its reward is not resumed as one that does.
        let uncentred = tempfile::tempdir().unwrap();
        plain.save(uncentred.path()).unwrap();
        let err = LearnedReward::load(uncentred.path(), 2, 1, &config).err().expect("resumed as centred");
        assert!(
            err.to_string().contains(TREX_RUNNING_MEAN_FILE) && err.to_string().contains("center_rewards"),
            "{err}"
        );
    }
}
