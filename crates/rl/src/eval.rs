//! The evaluation protocol of the project: `episodes` episodes from the fixed seeds
//! `EVAL_SEED_BASE + k`, reporting each episode's return and its final x-position (x of the
//! root at the episode's last step). Training runs and the trainer evaluate the mean action; an
//! operator's skill is judged on [`SKILL_EVAL_EPISODES`] episodes of the sampled action, which
//! is how operators act. A run's "final" figure is the mean over its last
//! `final_evaluations` evaluations: [`FINAL_EVALUATIONS`] for PPO runs; the trainer's default
//! is the paper's protocol, 3 episodes every 5,000 steps and the last 50.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use wgail_envs::{Env, EnvError};

use crate::policy::PolicySnapshot;

/// Far from the training seeds (which start at the run's seed), so evaluation never replays a
/// training episode's start.
pub const EVAL_SEED_BASE: u64 = 1_000_000;
pub const DEFAULT_EVAL_EPISODES: usize = 5;
pub const FINAL_EVALUATIONS: usize = 10;
/// Episodes an operator skill is judged on.
pub const SKILL_EVAL_EPISODES: usize = 20;
/// The ChaCha stream of a sampled evaluation's action draws (episode k seeds it with its seed).
const ACTION_STREAM: u64 = 7;

/// The action an evaluation takes in each state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EvalAction {
    /// The Gaussian's mean, clipped (the paper's evaluation of a learned policy).
    #[default]
    Mean,
    /// A draw of the Gaussian, clipped, as an operator acting with the skill does by default.
    Sampled,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Env steps of training when the evaluation ran.
    pub env_steps: u64,
    pub returns: Vec<f64>,
    pub final_x: Vec<f64>,
    pub lengths: Vec<u32>,
    /// The action the episodes took (checkpoints written before this field evaluated the mean).
    #[serde(default)]
    pub action: EvalAction,
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

impl Evaluation {
    pub fn mean_return(&self) -> f64 {
        mean(&self.returns)
    }

    pub fn mean_final_x(&self) -> f64 {
        mean(&self.final_x)
    }
}

/// Evaluates the mean action.
pub fn evaluate(
    policy: &PolicySnapshot,
    env: &mut Env,
    episodes: usize,
    env_steps: u64,
) -> Result<Evaluation, EnvError> {
    evaluate_with(policy, env, episodes, env_steps, EvalAction::Mean)
}

/// Evaluates with the given action; a sampled episode's draws depend only on its seed.
pub fn evaluate_with(
    policy: &PolicySnapshot,
    env: &mut Env,
    episodes: usize,
    env_steps: u64,
    how: EvalAction,
) -> Result<Evaluation, EnvError> {
    let mut evaluation = Evaluation { env_steps, returns: vec![], final_x: vec![], lengths: vec![], action: how };
    let mut observation = vec![0.0; env.spec().observation_dim()];
    for k in 0..episodes {
        let seed = EVAL_SEED_BASE + k as u64;
        env.reset(Some(seed));
        env.observe(&mut observation)?;
        let mut draws = ChaCha8Rng::seed_from_u64(seed);
        draws.set_stream(ACTION_STREAM);
        let (mut total, mut length) = (0.0, 0u32);
        let final_x = loop {
            let action = match how {
                EvalAction::Mean => policy.mean_action(&observation),
                EvalAction::Sampled => policy.sampled_action(&observation, &mut draws),
            };
            let info = env.step(&action, &mut observation)?;
            total += info.reward;
            length += 1;
            if info.done() {
                break info.x_position;
            }
        };
        evaluation.returns.push(total);
        evaluation.final_x.push(final_x);
        evaluation.lengths.push(length);
    }
    Ok(evaluation)
}

/// Mean return and mean final x over the last `count` evaluations (a config's
/// `final_evaluations`; [`FINAL_EVALUATIONS`] by default).
pub fn final_figures(evaluations: &[Evaluation], count: usize) -> Option<(f64, f64)> {
    let last = &evaluations[evaluations.len().saturating_sub(count.max(1))..];
    (!last.is_empty()).then(|| {
        let returns: Vec<f64> = last.iter().map(Evaluation::mean_return).collect();
        let xs: Vec<f64> = last.iter().map(Evaluation::mean_final_x).collect();
        (mean(&returns), mean(&xs))
    })
}
