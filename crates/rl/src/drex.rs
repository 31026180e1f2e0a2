//! D-REX (Brown, Goo and Niekum, 2019): rankings without labels. A BC policy acts with
//! ε-greedy noise (a uniform random action with probability ε) at several noise levels; less
//! noise ranks better, and T-REX learns its reward from those rollouts.
//!
//! Settings follow the D-REX code's MuJoCo runs: ε from 0 to 0.95 in steps of 0.05, 5 episodes
//! per level, pairs only of levels at least 0.3 apart, 5,000 snippet pairs of 50 steps, 3 nets
//! of 3,000 steps each, and PPO's reward less the task's control cost (D-REX's `--ctrl_coeff`,
//! 0.1 on HalfCheetah and 0.001 on Hopper), centred on its running mean over the agent's steps
//! (D-REX's `preference_normalized_v2`). Where this departs: the BC policy is the trainer's own
//! (`bc`), and it acts by its mean action, where D-REX's is a deterministic MLP; and the reward's
//! scale is fixed, as T-REX's is here (the `trex` module), where D-REX divides by a running
//! standard deviation, clips at 100 and, by a slip its code marks, keeps only the last net's reward.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::Tensor;
use wgail_envs::{Env, EnvError};

use crate::policy::PolicySnapshot;
use crate::trex::{RankedTrajectory, TrexConfig};

/// Far from the training and evaluation seeds, so no rollout replays their episodes' starts.
const ROLLOUT_SEED_BASE: u64 = 2_000_000;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DrexConfig {
    /// The ε of each noise level.
    pub noise_levels: Vec<f64>,
    pub episodes_per_level: usize,
    /// Snippet pairs come only from levels at least this far apart.
    pub min_noise_gap: f64,
    /// The reward learning on the rollouts.
    pub trex: TrexConfig,
}

impl Default for DrexConfig {
    fn default() -> Self {
        DrexConfig {
            // k/20, not k·0.05, so each level is the decimal the config file writes.
            noise_levels: (0..20).map(|k| k as f64 / 20.0).collect(),
            episodes_per_level: 5,
            min_noise_gap: 0.3,
            trex: TrexConfig { models: 3, snippet_steps: 50, center_rewards: true, ..TrexConfig::default() },
        }
    }
}

/// The noisy rollouts: their observations and actions, one row per step, and each episode as a
/// trajectory ranked by −ε.
pub struct NoisyRollouts {
    pub observations: Tensor,
    /// Within the action bounds, as the env applied them.
    pub actions: Tensor,
    pub trajectories: Vec<RankedTrajectory>,
    /// Each episode's return under the env's reward, for reporting only.
    pub returns: Vec<f64>,
}

/// Rolls `policy` out in `env` with ε-greedy noise at every level of `config` (each ε within
/// [0, 1]), each episode from its own seed.
pub fn noisy_rollouts(
    policy: &PolicySnapshot,
    env: &mut Env,
    config: &DrexConfig,
    rng: &mut ChaCha8Rng,
) -> Result<NoisyRollouts, EnvError> {
    let (low, high) = (env.spec().action_low.clone(), env.spec().action_high.clone());
    let dim = env.spec().observation_dim();
    let mut observation = vec![0.0; dim];
    let (mut rows, mut actions, mut trajectories, mut returns) = (Vec::<f32>::new(), vec![], vec![], vec![]);
    for (level, &epsilon) in config.noise_levels.iter().enumerate() {
        for episode in 0..config.episodes_per_level {
            env.reset(Some(ROLLOUT_SEED_BASE + (level * config.episodes_per_level + episode) as u64));
            env.observe(&mut observation)?;
            let (first, mut total) = ((rows.len() / dim) as i64, 0.0);
            loop {
                rows.extend(observation.iter().map(|&x| x as f32));
                let action = if rng.random_bool(epsilon) {
                    low.iter().zip(&high).map(|(&l, &h)| rng.random_range(l..=h)).collect()
                } else {
                    policy.mean_action(&observation)
                };
                actions.extend(action.iter().map(|&a| a as f32));
                let info = env.step(&action, &mut observation)?;
                total += info.reward;
                if info.done() {
                    break;
                }
            }
            let last = (rows.len() / dim) as i64;
            trajectories.push(RankedTrajectory { rank: -epsilon, rows: (first..last).collect() });
            returns.push(total);
        }
    }
    let observations = Tensor::from_slice(&rows).view([-1, dim as i64]);
    let actions = Tensor::from_slice(&actions).view([-1, low.len() as i64]);
    Ok(NoisyRollouts { observations, actions, trajectories, returns })
}
