//! What PPO steps: copies of one task, in this process ([`VecEnv`]) or behind an interface such
//! as the sim node's lockstep services, so another sim or a robot plugs in.

use wgail_envs::{EnvError, EnvSpec, VecEnv, VecEnvSnapshot, VecStep};

/// Why a vector step failed: the env's own error, or a remote sim's, as its message.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error("{0}")]
    Remote(String),
}

/// Same-step auto-reset semantics, as [`VecEnv`]: a copy whose episode ends is reset within the
/// step; `final_observations` holds the ended episode's last observation.
pub trait VectorEnv: Send {
    fn spec(&self) -> &EnvSpec;
    fn num_envs(&self) -> usize;
    /// Resets every copy (copy `i` seeded `seed + i`) and returns the first observations.
    fn reset(&mut self, seed: Option<u64>) -> Result<&[f64], StepError>;
    /// The observations to act on next.
    fn observations(&self) -> &[f64];
    fn step(&mut self, actions: &[f64]) -> Result<&VecStep, StepError>;
    /// The state a checkpoint needs to continue bit for bit; `None` where it cannot be taken
    /// (a remote sim), and a resumed run then starts new episodes.
    fn snapshot(&self) -> Option<VecEnvSnapshot>;
    fn restore(&mut self, snapshot: &VecEnvSnapshot) -> Result<(), StepError>;
    /// The threads it steps its copies on now, where it chooses them itself
    /// ([`crate::env_threads::ChoosingEnv`]).
    fn chosen_threads(&self) -> Option<usize> {
        None
    }
}

impl VectorEnv for VecEnv {
    fn spec(&self) -> &EnvSpec {
        VecEnv::spec(self)
    }

    fn num_envs(&self) -> usize {
        VecEnv::num_envs(self)
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<&[f64], StepError> {
        Ok(VecEnv::reset(self, seed))
    }

    fn observations(&self) -> &[f64] {
        VecEnv::observations(self)
    }

    fn step(&mut self, actions: &[f64]) -> Result<&VecStep, StepError> {
        Ok(VecEnv::step(self, actions)?)
    }

    fn snapshot(&self) -> Option<VecEnvSnapshot> {
        Some(VecEnv::snapshot(self))
    }

    fn restore(&mut self, snapshot: &VecEnvSnapshot) -> Result<(), StepError> {
        Ok(VecEnv::restore(self, snapshot)?)
    }
}
