//! A skill: a trained policy loaded from a checkpoint (a PPO expert's or a trainer run's),
//! checked against the sim it is to drive (its `wgail_msgs` env spec), and what it is worth (its
//! evaluation return). The policy node drives with it, and the operator node errs with it.

use std::path::{Path, PathBuf};

use crate::checkpoint::{self, CheckpointError};
use crate::eval::{evaluate, final_figures, DEFAULT_EVAL_EPISODES};
use crate::policy::PolicySnapshot;
use crate::train::{resolve_checkpoint, TrainError};
use wgail_envs::{Env, EnvError, Task};
use wgail_msgs::EnvSpec;

#[derive(Debug, thiserror::Error)]
pub enum SkillError {
    #[error("cannot load the skill: {0}")]
    Checkpoint(CheckpointError),
    #[error("cannot load the skill")]
    Run(#[source] TrainError),
    #[error("{checkpoint} holds a policy for {skill}, but the sim on {namespace} serves {sim}")]
    WrongTask { checkpoint: PathBuf, skill: Task, namespace: String, sim: String },
    #[error("{checkpoint}: the policy takes {what} of {skill} values, the sim on {namespace} has {sim}")]
    WrongDimension { checkpoint: PathBuf, what: &'static str, skill: usize, namespace: String, sim: usize },
    /// The bounds as `(low, high)` text.
    #[error("{checkpoint}: the policy's action bounds {skill} differ from the sim's {sim} on {namespace}")]
    WrongBounds { checkpoint: PathBuf, skill: String, namespace: String, sim: String },
    #[error("the sim on {namespace} runs in {mode} mode; driving it needs a streaming sim")]
    NotStreaming { namespace: String, mode: String },
}

/// What a skill's return figure came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReturnSource {
    /// The mean of the checkpoint's last evaluations ([`final_figures`]).
    CheckpointEvaluations,
    /// A fresh evaluation with the project's protocol, the checkpoint having none.
    FreshEvaluation,
}

/// A policy to act with, and where it came from.
#[derive(Debug, Clone)]
pub struct Skill {
    pub checkpoint: PathBuf,
    pub task: Task,
    pub policy: PolicySnapshot,
    pub loaded: checkpoint::LoadedPolicy,
}

impl Skill {
    pub fn load(dir: &Path) -> Result<Skill, SkillError> {
        let loaded = checkpoint::load_policy(dir).map_err(SkillError::Checkpoint)?;
        Ok(Skill { checkpoint: dir.to_owned(), task: loaded.task, policy: loaded.policy.clone(), loaded })
    }

    /// Loads a checkpoint, or the latest checkpoint of a run directory (a trainer's or PPO's).
    pub fn load_latest(path: &Path) -> Result<Skill, SkillError> {
        let dir = resolve_checkpoint(path).map_err(SkillError::Run)?;
        Skill::load(&dir)
    }

    /// The action the skill intends for a raw observation (the policy's mean, within bounds).
    /// The skill's mean action, unclipped: the operator adds its noise, then clips.
    pub fn intended_action(&self, observation: &[f64]) -> Vec<f64> {
        self.policy.mean(observation)
    }

    /// The spread of the skill's own Gaussian, per action dimension.
    pub fn action_std(&self) -> Vec<f64> {
        self.policy.std()
    }

    /// Refuses a sim this skill cannot drive: another task, other dimensions or bounds, or a
    /// sim that does not stream.
    pub fn check_against(&self, spec: &EnvSpec, namespace: &str) -> Result<(), SkillError> {
        let checkpoint = self.checkpoint.clone();
        let namespace = namespace.to_owned();
        if spec.task != self.task.id() {
            return Err(SkillError::WrongTask { checkpoint, skill: self.task, namespace, sim: spec.task.clone() });
        }
        if spec.mode != "streaming" {
            return Err(SkillError::NotStreaming { namespace, mode: spec.mode.clone() });
        }
        let dims = [
            ("an observation", self.policy.observation_dim(), spec.observation_names.len()),
            ("an action", self.policy.action_dim(), spec.action_names.len()),
            ("action bounds", self.policy.action_low.len(), spec.action_low.len()),
            ("action bounds", self.policy.action_high.len(), spec.action_high.len()),
        ];
        if let Some(&(what, skill, sim)) = dims.iter().find(|(_, skill, sim)| skill != sim) {
            return Err(SkillError::WrongDimension { checkpoint, what, skill, namespace, sim });
        }
        if self.policy.action_low != spec.action_low || self.policy.action_high != spec.action_high {
            return Err(SkillError::WrongBounds {
                checkpoint,
                skill: format!("{:?}", (&self.policy.action_low, &self.policy.action_high)),
                namespace,
                sim: format!("{:?}", (&spec.action_low, &spec.action_high)),
            });
        }
        Ok(())
    }

    /// The skill's mean evaluation return: the checkpoint's final figure, or, when it holds no
    /// evaluation, a fresh one with the project's protocol (mean action, fixed seeds).
    pub fn evaluation_return(&self) -> Result<(f64, ReturnSource), EnvError> {
        if let Some((mean_return, _)) = final_figures(&self.loaded.evaluations, self.loaded.config.final_evaluations) {
            return Ok((mean_return, ReturnSource::CheckpointEvaluations));
        }
        let mut env = Env::new(self.task)?;
        let evaluation = evaluate(&self.policy, &mut env, DEFAULT_EVAL_EPISODES, self.loaded.counters.env_steps)?;
        Ok((evaluation.mean_return(), ReturnSource::FreshEvaluation))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkpoint::Provenance;
    use crate::config::PpoConfig;
    use crate::learner::OnPolicyLearner;
    use tch::Device;

    fn saved_skill(task: Task, dir: &Path) -> Skill {
        let learner =
            OnPolicyLearner::new(PpoConfig { task, num_envs: 1, ..PpoConfig::default() }, Device::Cpu).unwrap();
        checkpoint::save(&learner, dir, &Provenance::default(), false).unwrap();
        Skill::load(dir).unwrap()
    }

    /// The env spec a streaming sim of `task` publishes.
    fn spec_of(task: Task) -> EnvSpec {
        let env = Env::new(task).unwrap();
        let spec = env.spec();
        EnvSpec {
            task: task.id().into(),
            mode: "streaming".into(),
            num_envs: 1,
            observation_names: spec.observation_names.clone(),
            action_names: spec.action_names.clone(),
            action_low: spec.action_low.clone(),
            action_high: spec.action_high.clone(),
            ..EnvSpec::default()
        }
    }

    #[test]
    fn a_skill_drives_only_a_streaming_sim_of_its_task_and_dimensions() {
        let dir = tempfile::tempdir().unwrap();
        let skill = saved_skill(Task::InvertedPendulum, &dir.path().join("ckpt"));
        skill.check_against(&spec_of(Task::InvertedPendulum), "/sim0").unwrap();

        let err = skill.check_against(&spec_of(Task::HalfCheetah), "/sim0").unwrap_err();
        assert!(
            err.to_string()
                .ends_with("holds a policy for InvertedPendulum-v5, but the sim on /sim0 serves HalfCheetah-v5"),
            "{err}"
        );

        let mut lockstep = spec_of(Task::InvertedPendulum);
        lockstep.mode = "lockstep".into();
        let err = skill.check_against(&lockstep, "/sim1").unwrap_err();
        assert_eq!(err.to_string(), "the sim on /sim1 runs in lockstep mode; driving it needs a streaming sim");

        let mut wider = spec_of(Task::InvertedPendulum);
        wider.observation_names.push("extra".into());
        let err = skill.check_against(&wider, "/sim0").unwrap_err();
        assert!(
            err.to_string().ends_with("the policy takes an observation of 4 values, the sim on /sim0 has 5"),
            "{err}"
        );

        let mut two_actions = spec_of(Task::InvertedPendulum);
        two_actions.action_names.push("extra".into());
        let err = skill.check_against(&two_actions, "/sim0").unwrap_err();
        assert!(err.to_string().ends_with("the policy takes an action of 1 values, the sim on /sim0 has 2"), "{err}");

        let mut other_bounds = spec_of(Task::InvertedPendulum);
        other_bounds.action_high = vec![1.0];
        let err = skill.check_against(&other_bounds, "/sim0").unwrap_err();
        assert!(
            err.to_string()
                .ends_with("the policy's action bounds ([-3.0], [3.0]) differ from the sim's ([-3.0], [1.0]) on /sim0"),
            "{err}"
        );
    }

    #[test]
    fn a_missing_checkpoint_is_named() {
        let err = Skill::load(Path::new("/nonexistent/ckpt")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/ckpt/state.json"), "{err}");
    }

    #[test]
    fn a_checkpoint_without_evaluations_is_evaluated_with_the_project_protocol() {
        let dir = tempfile::tempdir().unwrap();
        let skill = saved_skill(Task::InvertedPendulum, &dir.path().join("ckpt"));
        let (mean_return, source) = skill.evaluation_return().unwrap();
        let mut env = Env::new(Task::InvertedPendulum).unwrap();
        let expected = evaluate(&skill.policy, &mut env, DEFAULT_EVAL_EPISODES, 0).unwrap().mean_return();
        assert_eq!((mean_return, source), (expected, ReturnSource::FreshEvaluation));
        assert!(mean_return >= 1.0, "InvertedPendulum pays 1 per step survived");
    }
}
