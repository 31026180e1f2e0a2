//! Where the rewards the learner maximizes come from: the env (experts) or a learned reward
//! (GAIL's discriminator).

use std::path::Path;

use crate::checkpoint::CheckpointError;
use crate::learner::OnPolicyLearner;
use crate::rollout::Rollout;

/// A reward for every transition of a rollout, and the state that comes with it.
pub trait RewardSource {
    /// Trains a learned reward on `rollout` before its rewards are read (GAIL's discriminator
    /// steps); the env's reward has nothing to learn.
    fn fit(&mut self, _rollout: &Rollout) {}

    /// One reward per transition of `rollout`, in its order.
    fn rewards(&mut self, rollout: &Rollout) -> Vec<f64>;

    /// Called after each update, when the run has reached `learner.counters.env_steps` from
    /// `steps_before` (GAIL re-estimates its weights here).
    fn after_update(&mut self, _learner: &OnPolicyLearner, _steps_before: u64) {}

    /// Figures to add to the metrics row of the update just made.
    fn metrics(&self) -> serde_json::Map<String, serde_json::Value> {
        serde_json::Map::new()
    }

    /// Writes this source's state into a checkpoint directory before it is complete, so a
    /// resumed run continues it.
    fn save(&self, _checkpoint: &Path) -> Result<(), CheckpointError> {
        Ok(())
    }
}

/// The env's own reward, for experts.
pub struct EnvReward;

impl RewardSource for EnvReward {
    fn rewards(&mut self, rollout: &Rollout) -> Vec<f64> {
        rollout.env_rewards.clone()
    }
}
