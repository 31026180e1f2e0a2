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

use crate::config::PpoConfig;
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

/// When training evaluates: at the end of each iteration that passes a multiple of
/// `eval_interval_steps`, and at the budget's end. With `early_eval_interval_steps`, iterations
/// that end before the final figure's window evaluate only where they pass a multiple of that.
/// Those are a subset of the dense schedule's evaluations, and the window holds all of the
/// dense schedule's last `final_evaluations`, so the final figures are the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvalSchedule {
    interval: u64,
    early: Option<(u64, u64)>,
}

impl EvalSchedule {
    pub fn of(config: &PpoConfig) -> Result<EvalSchedule, String> {
        let interval = config.eval_interval_steps.max(1);
        let Some(early) = config.early_eval_interval_steps else { return Ok(EvalSchedule { interval, early: None }) };
        if early < interval || early % interval != 0 {
            return Err(format!(
                "ppo.early_eval_interval_steps: {early} is not a multiple of ppo.eval_interval_steps ({interval})"
            ));
        }
        // How far apart consecutive evaluations lie at most: every iteration evaluates where a
        // rollout is as long as the interval; otherwise each passes at most one multiple.
        let rollout = config.rollout_len() as u64;
        let gap = if rollout >= interval { rollout } else { interval + rollout };
        let window = (config.final_evaluations as u64 + 1) * gap;
        Ok(EvalSchedule { interval, early: Some((early, config.total_steps.saturating_sub(window))) })
    }

    /// Whether the iteration from `before` to `after` env steps ends with an evaluation (besides
    /// the budget's last, which always does).
    pub fn due(&self, before: u64, after: u64) -> bool {
        let passes = |every: u64| after / every > before / every;
        match self.early {
            Some((early, dense_from)) if after < dense_from => passes(early),
            _ => passes(self.interval),
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The env steps at which a run of `config` evaluates, as `train` decides it.
    fn evaluated_at(config: &PpoConfig) -> Vec<u64> {
        let schedule = EvalSchedule::of(config).unwrap();
        let rollout = config.rollout_len() as u64;
        let mut steps = vec![];
        let mut before = 0;
        while before < config.total_steps {
            let after = before + rollout;
            if schedule.due(before, after) || after >= config.total_steps {
                steps.push(after);
            }
            before = after;
        }
        steps
    }

    #[test]
    fn sparse_early_evaluations_keep_every_evaluation_the_final_figure_averages() {
        // The paper's protocol at 1M and 5M steps, a rollout longer than the interval, and odd sizes.
        for (total_steps, num_envs, steps_per_env, interval, early, finals) in [
            (1_000_000, 8, 256, 5_000, 50_000, 50),
            (5_000_000, 8, 256, 5_000, 50_000, 50),
            (400_000, 4, 2_048, 5_000, 20_000, 10),
            (30_001, 3, 100, 700, 2_100, 7),
        ] {
            let dense = PpoConfig {
                total_steps,
                num_envs,
                steps_per_env,
                eval_interval_steps: interval,
                final_evaluations: finals,
                ..PpoConfig::default()
            };
            let sparse = PpoConfig { early_eval_interval_steps: Some(early), ..dense.clone() };
            let (all, some) = (evaluated_at(&dense), evaluated_at(&sparse));
            assert!(some.iter().all(|s| all.contains(s)), "{total_steps}: a sparse evaluation the dense run lacks");
            assert_eq!(
                all[all.len() - finals..],
                some[some.len() - finals..],
                "{total_steps}: the final window differs"
            );
            assert!(some.len() < all.len() * 2 / 3, "{total_steps}: {} of {} evaluations kept", some.len(), all.len());
        }
    }

    #[test]
    fn an_early_interval_that_is_not_a_multiple_of_the_interval_is_refused() {
        for early in [2_500, 7_500] {
            let config = PpoConfig {
                eval_interval_steps: 5_000,
                early_eval_interval_steps: Some(early),
                ..PpoConfig::default()
            };
            let refused = EvalSchedule::of(&config).unwrap_err();
            assert!(refused.contains("ppo.early_eval_interval_steps") && refused.contains("5000"), "{refused}");
        }
    }
}
