//! One rollout: the current policy acting in the vectorized env for a fixed number of steps,
//! with what PPO, TRPO and a learned reward need of each transition.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::normalize::ObservationNormalizer;
use crate::policy::PolicySnapshot;
use crate::vector_env::{StepError, VectorEnv};

/// The episode in progress in each env copy, so returns span rollouts (and resumes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeTracker {
    pub returns: Vec<f64>,
    pub lengths: Vec<u32>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeStats {
    pub episode_return: f64,
    pub length: u32,
    pub final_x: f64,
}

/// One rollout, time-major (`t * num_envs + i`), with rows of `observation_dim`/`action_dim`.
pub struct Rollout {
    pub num_envs: usize,
    pub observation_dim: usize,
    pub action_dim: usize,
    /// Observations as the env returned them, for reward sources that keep their own scaling.
    pub raw_observations: Vec<f32>,
    /// Observations as the policy saw them (normalized with the statistics of that step).
    pub observations: Vec<f32>,
    /// The sampled actions, before clipping to the bounds (their log-prob is what PPO needs).
    pub actions: Vec<f32>,
    /// The actions as the env applied them, clipped to the bounds (what demonstrations hold).
    pub applied_actions: Vec<f32>,
    pub env_rewards: Vec<f64>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// For each truncated transition, in order: the normalized final observation.
    pub truncated_observations: Vec<f32>,
    /// The normalized observations after the last step, to bootstrap from.
    pub last_observations: Vec<f32>,
    pub finished_episodes: Vec<EpisodeStats>,
}

impl Rollout {
    pub fn len(&self) -> usize {
        self.env_rewards.len()
    }

    pub fn is_empty(&self) -> bool {
        self.env_rewards.is_empty()
    }
}

/// Runs `steps_per_env` vector steps of `env` with `policy`, which samples its actions from `rng`
/// and sees observations scaled by `normalizer`, whose statistics grow with every step. The
/// episodes in progress carry over between rollouts in `episodes`.
pub fn collect(
    env: &mut dyn VectorEnv,
    policy: &PolicySnapshot,
    normalizer: &mut ObservationNormalizer,
    episodes: &mut EpisodeTracker,
    rng: &mut ChaCha8Rng,
    steps_per_env: usize,
) -> Result<Rollout, StepError> {
    let (n, od, ad) = (env.num_envs(), policy.observation_dim(), policy.action_dim());
    let len = n * steps_per_env;
    let mut rollout = Rollout {
        num_envs: n,
        observation_dim: od,
        action_dim: ad,
        raw_observations: Vec::with_capacity(len * od),
        observations: vec![0.0; len * od],
        actions: vec![0.0; len * ad],
        applied_actions: Vec::with_capacity(len * ad),
        env_rewards: Vec::with_capacity(len),
        terminated: Vec::with_capacity(len),
        truncated: Vec::with_capacity(len),
        truncated_observations: vec![],
        last_observations: vec![0.0; n * od],
        finished_episodes: vec![],
    };
    let mut env_actions = vec![0.0f64; n * ad];
    let mut current = env.observations().to_vec();
    for t in 0..steps_per_env {
        let rows = t * n..(t + 1) * n;
        rollout.raw_observations.extend(current.iter().map(|&x| x as f32));
        let normalized = &mut rollout.observations[rows.start * od..rows.end * od];
        normalizer.normalize_into(&current, normalized);
        let sampled = &mut rollout.actions[rows.start * ad..rows.end * ad];
        for (i, (obs, action)) in normalized.chunks(od).zip(sampled.chunks_mut(ad)).enumerate() {
            policy.sample_normalized(obs, rng, action);
            policy.clip_into(action, &mut env_actions[i * ad..(i + 1) * ad]);
        }
        rollout.applied_actions.extend(env_actions.iter().map(|&a| a as f32));
        let step = env.step(&env_actions)?;
        normalizer.stats.update(&step.observations);
        for (i, info) in step.infos.iter().enumerate() {
            rollout.env_rewards.push(info.reward);
            rollout.terminated.push(info.terminated);
            rollout.truncated.push(info.truncated && !info.terminated);
            episodes.returns[i] += info.reward;
            episodes.lengths[i] += 1;
            if info.done() {
                rollout.finished_episodes.push(EpisodeStats {
                    episode_return: episodes.returns[i],
                    length: episodes.lengths[i],
                    final_x: info.x_position,
                });
                episodes.returns[i] = 0.0;
                episodes.lengths[i] = 0;
                if info.truncated && !info.terminated {
                    let final_row = &step.final_observations[i * od..(i + 1) * od];
                    rollout.truncated_observations.extend(normalizer.normalize(final_row));
                }
            }
        }
        current.copy_from_slice(&step.observations);
    }
    normalizer.normalize_into(&current, &mut rollout.last_observations);
    Ok(rollout)
}
