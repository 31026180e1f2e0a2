//! The on-policy learner: a policy and value net trained on rollouts of the vectorized env, by
//! PPO (Schulman et al. 2017, CleanRL's continuous-action defaults; [`crate::ppo`], or
//! [`crate::fused`] off libtorch) or by TRPO's update ([`crate::trpo`]), on rewards from any
//! [`crate::reward::RewardSource`]. Differences from CleanRL, on purpose:
//! - a time-limit truncation bootstraps from the value of the state it was cut in (CleanRL
//!   treats it as a termination);
//! - rollouts act with a nalgebra copy of the policy, refreshed after every update.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};
use wgail_envs::{Env, EnvError, VecEnv};

use crate::adam::Adam;
use crate::config::{Algorithm, PpoConfig};
use crate::env_threads::ChoosingEnv;
use crate::eval::{evaluate, Evaluation};
use crate::gae::{advantages, Next};
use crate::inference::to_vec_f32;
use crate::nets::{ActorCritic, Architecture};
use crate::normalize::{ObservationNormalizer, RewardNormalizer};
use crate::policy::PolicySnapshot;
use crate::ppo_loss::Minibatch;
use crate::rollout::{self, EpisodeTracker, Rollout};
use crate::update::UpdateStats;
use crate::vector_env::{StepError, VectorEnv};
use crate::{fused, ppo, trpo};

/// Where a training run stands; saved in checkpoints.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    pub env_steps: u64,
    pub updates: u64,
}

pub struct OnPolicyLearner {
    pub config: PpoConfig,
    pub device: Device,
    pub env: Box<dyn VectorEnv>,
    pub eval_env: Env,
    pub net: ActorCritic,
    pub adam: Adam,
    pub observation_normalizer: ObservationNormalizer,
    pub reward_normalizer: Option<RewardNormalizer>,
    /// Every random draw (initialization, action noise, minibatch order) comes from here, so a
    /// checkpoint can carry it and concurrent runs cannot disturb each other.
    pub rng: ChaCha8Rng,
    pub counters: Counters,
    pub episodes: EpisodeTracker,
    pub evaluations: Vec<Evaluation>,
    policy: PolicySnapshot,
}

impl OnPolicyLearner {
    /// A fresh run on the in-process env: networks initialized from `config.seed`, env copy
    /// `i` seeded `seed + i`.
    pub fn new(config: PpoConfig, device: Device) -> Result<OnPolicyLearner, StepError> {
        let env = VecEnv::new(config.task, config.num_envs, config.env_threads)?;
        let env: Box<dyn VectorEnv> = if config.choose_env_threads && env.threads() > 1 {
            Box::new(ChoosingEnv::new(env))
        } else {
            Box::new(env)
        };
        OnPolicyLearner::with_env(config, env, device)
    }

    /// A fresh run on `env`, which must be `config.num_envs` copies of `config.task`.
    pub fn with_env(
        config: PpoConfig,
        mut env: Box<dyn VectorEnv>,
        device: Device,
    ) -> Result<OnPolicyLearner, StepError> {
        if env.spec().task != config.task || env.num_envs() != config.num_envs {
            return Err(StepError::Remote(format!(
                "the env runs {} copies of {}, the config asks for {} of {}",
                env.num_envs(),
                env.spec().task,
                config.num_envs,
                config.task
            )));
        }
        let eval_env = Env::new(config.task)?;
        let spec = env.spec().clone();
        let arch = Architecture {
            observation_dim: spec.observation_dim(),
            action_dim: spec.action_dim(),
            hidden: config.hidden.clone(),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let net = ActorCritic::new(arch, device, &mut rng);
        net.set_log_std(config.log_std_init);
        let adam = Adam::new(&net.params, config.adam_epsilon);
        let mut observation_normalizer = ObservationNormalizer::new(spec.observation_dim());
        observation_normalizer.stats.update(env.reset(Some(config.seed))?);
        let reward_normalizer = config.normalize_rewards.then(|| RewardNormalizer::new(config.num_envs, config.gamma));
        let episodes = EpisodeTracker { returns: vec![0.0; config.num_envs], lengths: vec![0; config.num_envs] };
        let policy = snapshot_of(&net, &observation_normalizer, &spec.action_low, &spec.action_high);
        Ok(OnPolicyLearner {
            config,
            device,
            env,
            eval_env,
            net,
            adam,
            observation_normalizer,
            reward_normalizer,
            rng,
            counters: Counters::default(),
            episodes,
            evaluations: vec![],
            policy,
        })
    }

    /// The current policy, frozen, with the current observation statistics.
    pub fn policy(&self) -> &PolicySnapshot {
        &self.policy
    }

    /// Refreshes the rollout policy after the parameters or the statistics changed.
    pub fn refresh_policy(&mut self) {
        let spec = self.env.spec();
        self.policy = snapshot_of(&self.net, &self.observation_normalizer, &spec.action_low, &spec.action_high);
    }

    pub fn is_done(&self) -> bool {
        self.counters.env_steps >= self.config.total_steps
    }

    /// Runs `steps_per_env` vector steps with the current policy.
    pub fn collect_rollout(&mut self) -> Result<Rollout, StepError> {
        let rollout = rollout::collect(
            self.env.as_mut(),
            &self.policy,
            &mut self.observation_normalizer,
            &mut self.episodes,
            &mut self.rng,
            self.config.steps_per_env,
        )?;
        self.counters.env_steps += rollout.len() as u64;
        Ok(rollout)
    }

    fn tensor(&self, values: &[f32], columns: usize) -> Tensor {
        Tensor::from_slice(values).view([-1, columns as i64]).to_device(self.device)
    }

    fn values_of(&self, observations: &[f32]) -> Vec<f32> {
        if observations.is_empty() {
            return vec![];
        }
        let obs = self.tensor(observations, self.policy.observation_dim());
        to_vec_f32(&self.net.value(&obs))
    }

    /// The learning rate of the next update.
    pub fn learning_rate(&self) -> f64 {
        if self.config.anneal_learning_rate {
            let done = self.counters.updates as f64 / self.config.total_updates() as f64;
            self.config.learning_rate * (1.0 - done).max(0.0)
        } else {
            self.config.learning_rate
        }
    }

    /// One update on `rollout` with one reward per transition: the rewards scaled if
    /// configured, then GAE, then the configured algorithm's step.
    pub fn update(&mut self, rollout: &Rollout, mut rewards: Vec<f64>) -> UpdateStats {
        let (n, od, ad) = (rollout.num_envs, rollout.observation_dim, rollout.action_dim);
        assert_eq!(rewards.len(), rollout.len(), "the reward source returned the wrong number of rewards");
        if let Some(normalizer) = &mut self.reward_normalizer {
            let dones: Vec<bool> = rollout.terminated.iter().zip(&rollout.truncated).map(|(a, b)| *a || *b).collect();
            for (rewards, dones) in rewards.chunks_mut(n).zip(dones.chunks(n)) {
                normalizer.normalize_step(rewards, dones);
            }
        }

        let values = self.values_of(&rollout.observations);
        let mut truncated_values = self.values_of(&rollout.truncated_observations).into_iter();
        let last_values = self.values_of(&rollout.last_observations);
        let last_row = rollout.len() - n;
        let next: Vec<Next> = (0..rollout.len())
            .map(|k| {
                if rollout.terminated[k] {
                    Next::Terminated
                } else if rollout.truncated[k] {
                    Next::Bootstrap(truncated_values.next().expect("one final observation per truncation"))
                } else if k >= last_row {
                    Next::Bootstrap(last_values[k - last_row])
                } else {
                    Next::Continues
                }
            })
            .collect();
        let rewards_f32: Vec<f32> = rewards.iter().map(|&r| r as f32).collect();
        let (gamma, lambda) = (self.config.gamma as f32, self.config.gae_lambda as f32);
        let (advantages, returns) = advantages(&rewards_f32, &values, &next, n, gamma, lambda);

        let observations = self.tensor(&rollout.observations, od);
        let actions = self.tensor(&rollout.actions, ad);
        let old_log_probs = self.net.log_prob(&observations, &actions);
        let all = Minibatch {
            observations,
            actions,
            old_log_probs,
            advantages: self.tensor(&advantages, 1).squeeze_dim(1),
            returns: self.tensor(&returns, 1).squeeze_dim(1),
            old_values: self.tensor(&values, 1).squeeze_dim(1),
        };
        let learning_rate = self.learning_rate();
        let (net, adam, rng, config) = (&mut self.net, &mut self.adam, &mut self.rng, &self.config);
        let stats = match config.algorithm {
            Algorithm::Trpo => trpo::update(net, adam, rng, &all, config, learning_rate),
            Algorithm::Ppo if config.fused_cpu_update && self.device == Device::Cpu => {
                fused::update(net, adam, rng, &all, config, learning_rate)
            }
            Algorithm::Ppo => ppo::update(net, adam, rng, &all, config, learning_rate),
        };
        self.counters.updates += 1;
        self.refresh_policy();
        stats
    }

    /// Evaluates the current policy with the project's protocol and records the result.
    pub fn evaluate(&mut self) -> Result<&Evaluation, EnvError> {
        let evaluation =
            evaluate(&self.policy, &mut self.eval_env, self.config.eval_episodes, self.counters.env_steps)?;
        self.evaluations.push(evaluation);
        Ok(self.evaluations.last().expect("just pushed"))
    }
}

/// The acting copy of `net`'s policy, with the observation statistics and action bounds.
pub(crate) fn snapshot_of(
    net: &ActorCritic,
    normalizer: &ObservationNormalizer,
    action_low: &[f64],
    action_high: &[f64],
) -> PolicySnapshot {
    let (mean, log_std) = net.policy_snapshot();
    PolicySnapshot {
        mean,
        log_std,
        normalizer: normalizer.clone(),
        action_low: action_low.to_vec(),
        action_high: action_high.to_vec(),
    }
}
