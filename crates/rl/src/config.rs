//! The on-policy learner's settings: CleanRL's PPO defaults, and the choice of update.

use serde::{Deserialize, Serialize};
use wgail_envs::Task;

use crate::eval::DEFAULT_EVAL_EPISODES;
use crate::ppo_loss::LossCoefficients;

/// How the policy is updated on a rollout.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// PPO's clipped surrogate, `epochs` of Adam minibatches on the policy and value nets.
    #[default]
    Ppo,
    /// One TRPO step of the policy on the whole rollout, then `epochs` of Adam minibatches on
    /// the value net alone.
    Trpo,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    pub algorithm: Algorithm,
    /// The TRPO step's settings, used when `algorithm` is `trpo`.
    pub trpo: TrpoConfig,
    pub task: Task,
    pub seed: u64,
    pub total_steps: u64,
    pub num_envs: usize,
    /// Steps per env copy in one rollout; a rollout is `num_envs × steps_per_env` transitions.
    pub steps_per_env: usize,
    pub minibatch_size: usize,
    pub epochs: usize,
    pub learning_rate: f64,
    /// Linear decay of the learning rate to 0 over `total_steps`.
    pub anneal_learning_rate: bool,
    pub gamma: f64,
    pub gae_lambda: f64,
    pub clip_coef: f64,
    pub clip_value_loss: bool,
    pub entropy_coef: f64,
    pub value_coef: f64,
    pub max_grad_norm: f64,
    pub normalize_advantages: bool,
    pub normalize_rewards: bool,
    pub hidden: Vec<usize>,
    /// The policy's log-std at the start (CleanRL: 0; rl-baselines3-zoo's HalfCheetah PPO: −2).
    pub log_std_init: f64,
    pub adam_epsilon: f64,
    /// Threads stepping the env copies (1: in the training thread).
    pub env_threads: usize,
    /// With `env_threads` above 1, step the copies in the training thread instead wherever the
    /// env's steps measure that faster ([`crate::env_threads`]); the results are the same either way.
    pub choose_env_threads: bool,
    /// On the CPU, run the update without libtorch ([`crate::fused`]): the same arithmetic,
    /// rounded differently, several times faster.
    pub fused_cpu_update: bool,
    pub eval_interval_steps: u64,
    /// Before the window at the budget's end that holds the final figure's evaluations, evaluate
    /// only every this many steps (a multiple of `eval_interval_steps`): those evaluations draw
    /// the learning curve alone, and the figure and the training are the same either way.
    pub early_eval_interval_steps: Option<u64>,
    pub eval_episodes: usize,
    /// A run's final figure is the mean of its last this many evaluations.
    pub final_evaluations: usize,
}

impl Default for PpoConfig {
    /// CleanRL's `ppo_continuous_action.py` defaults.
    fn default() -> Self {
        PpoConfig {
            algorithm: Algorithm::Ppo,
            trpo: TrpoConfig::default(),
            task: Task::HalfCheetah,
            seed: 1,
            total_steps: 1_000_000,
            num_envs: 1,
            steps_per_env: 2048,
            minibatch_size: 64,
            epochs: 10,
            learning_rate: 3e-4,
            anneal_learning_rate: true,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_coef: 0.2,
            clip_value_loss: true,
            entropy_coef: 0.0,
            value_coef: 0.5,
            max_grad_norm: 0.5,
            normalize_advantages: true,
            normalize_rewards: true,
            hidden: vec![64, 64],
            log_std_init: 0.0,
            adam_epsilon: 1e-5,
            env_threads: 1,
            choose_env_threads: true,
            fused_cpu_update: false,
            eval_interval_steps: 20_480,
            early_eval_interval_steps: None,
            eval_episodes: DEFAULT_EVAL_EPISODES,
            final_evaluations: crate::eval::FINAL_EVALUATIONS,
        }
    }
}

impl PpoConfig {
    pub fn rollout_len(&self) -> usize {
        self.num_envs * self.steps_per_env
    }

    pub fn loss_coefficients(&self) -> LossCoefficients {
        LossCoefficients {
            clip_coef: self.clip_coef,
            clip_value_loss: self.clip_value_loss,
            entropy_coef: self.entropy_coef,
            value_coef: self.value_coef,
            normalize_advantages: self.normalize_advantages,
        }
    }

    pub fn total_updates(&self) -> u64 {
        self.total_steps.div_ceil(self.rollout_len() as u64)
    }
}

/// The WGAIL reference code's TRPO settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrpoConfig {
    /// δ, the bound on the mean KL of one step (in the quadratic model).
    pub max_kl: f64,
    /// Added to the Fisher, so the conjugate gradient stays well posed.
    pub damping: f64,
    pub cg_iterations: usize,
    /// Halvings of the step tried before none is taken.
    pub max_backtracks: usize,
    /// A step is taken when its gain is at least this share of the predicted gain.
    pub accept_ratio: f64,
}

impl Default for TrpoConfig {
    fn default() -> Self {
        TrpoConfig { max_kl: 0.01, damping: 0.1, cg_iterations: 10, max_backtracks: 10, accept_ratio: 0.1 }
    }
}
