//! Many copies of one environment, stepped in parallel across the cores.
//!
//! **Auto-reset, same step.** A copy whose episode ends is reset within the same `step` call:
//! `observations` holds the new episode's first observation and `final_observations` the last
//! observation of the episode that ended. Gymnasium 1.x vector envs default to next-step
//! auto-reset instead, where the step after the end ignores its action and returns the reset
//! observation with reward 0. We use same-step because every transition a rollout stores is
//! then real (no dummy steps to mask out of GAE), and the final observation is at hand for
//! bootstrapping the value of a truncated episode.

use rayon::prelude::*;

use serde::{Deserialize, Serialize};

use crate::env::{Env, EnvError, EnvSnapshot, StepInfo};
use crate::spec::EnvSpec;
use crate::tasks::Task;

/// The result of one vector step, one row per copy.
#[derive(Debug, Clone)]
pub struct VecStep {
    /// Row-major, `num_envs × observation_dim`: the observation to act on next.
    pub observations: Vec<f64>,
    /// Row-major like `observations`; row `i` is valid where `infos[i].done()`.
    pub final_observations: Vec<f64>,
    pub infos: Vec<StepInfo>,
}

/// Every copy's [`EnvSnapshot`] plus the observations to act on next.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VecEnvSnapshot {
    pub envs: Vec<EnvSnapshot>,
    pub observations: Vec<f64>,
}

pub struct VecEnv {
    envs: Vec<Env>,
    pool: Option<rayon::ThreadPool>,
    /// Whether `step` uses the pool; stepping in the caller's thread gives the same results.
    parallel: bool,
    last: VecStep,
}

impl VecEnv {
    /// `num_envs` copies, stepped on `threads` worker threads (1: in the caller's thread).
    pub fn new(task: Task, num_envs: usize, threads: usize) -> Result<Self, EnvError> {
        assert!(num_envs > 0 && threads > 0, "a vector env needs at least one copy and one thread");
        let envs = (0..num_envs).map(|_| Env::new(task)).collect::<Result<Vec<_>, _>>()?;
        let pool = (threads > 1).then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|i| format!("vec-env-{i}"))
                .build()
                .expect("building the env thread pool")
        });
        let obs_dim = envs[0].spec().observation_dim();
        let last = VecStep {
            observations: vec![0.0; num_envs * obs_dim],
            final_observations: vec![0.0; num_envs * obs_dim],
            infos: vec![StepInfo::default(); num_envs],
        };
        Ok(VecEnv { envs, pool, parallel: true, last })
    }

    /// Its worker threads (1: it steps in the caller's thread).
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, rayon::ThreadPool::current_num_threads)
    }

    /// Steps on the worker threads (`true`, the default) or in the caller's thread. The results
    /// are the same either way; which is faster depends on the machine and its load.
    pub fn set_parallel(&mut self, parallel: bool) {
        self.parallel = parallel;
    }

    /// The threads `step` uses now.
    pub fn threads_in_use(&self) -> usize {
        if self.parallel {
            self.threads()
        } else {
            1
        }
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    pub fn spec(&self) -> &EnvSpec {
        self.envs[0].spec()
    }

    /// Resets every copy; with a seed, copy `i` is seeded `seed + i` (Gymnasium's rule).
    /// Returns the first observations, row-major.
    pub fn reset(&mut self, seed: Option<u64>) -> &[f64] {
        let obs_dim = self.spec().observation_dim();
        for (i, (env, row)) in self.envs.iter_mut().zip(self.last.observations.chunks_mut(obs_dim)).enumerate() {
            env.reset(seed.map(|s| s.wrapping_add(i as u64)));
            env.observe(row).expect("row has the observation's length");
        }
        &self.last.observations
    }

    /// The last step's result; after a reset or a restore only its `observations` are new.
    pub fn last_step(&self) -> &VecStep {
        &self.last
    }

    /// The observations to act on next: after `reset`, `step` or `restore`.
    pub fn observations(&self) -> &[f64] {
        &self.last.observations
    }

    pub fn snapshot(&self) -> VecEnvSnapshot {
        VecEnvSnapshot {
            envs: self.envs.iter().map(Env::snapshot).collect(),
            observations: self.last.observations.clone(),
        }
    }

    pub fn restore(&mut self, snapshot: &VecEnvSnapshot) -> Result<(), EnvError> {
        let task = self.spec().task;
        if snapshot.envs.len() != self.envs.len() {
            return Err(EnvError::SnapshotCopies { task, expected: self.envs.len(), got: snapshot.envs.len() });
        }
        // Check every copy first, so a refused snapshot leaves this env untouched.
        for (env, saved) in self.envs.iter().zip(&snapshot.envs) {
            env.check_snapshot(saved)?;
        }
        if snapshot.observations.len() != self.last.observations.len() {
            return Err(EnvError::SnapshotCopies { task, expected: self.envs.len(), got: snapshot.envs.len() });
        }
        for (env, saved) in self.envs.iter_mut().zip(&snapshot.envs) {
            env.restore(saved)?;
        }
        self.last.observations.copy_from_slice(&snapshot.observations);
        Ok(())
    }

    /// Steps every copy with its row of `actions` (row-major, `num_envs × action_dim`).
    pub fn step(&mut self, actions: &[f64]) -> Result<&VecStep, EnvError> {
        let (obs_dim, act_dim) = (self.spec().observation_dim(), self.spec().action_dim());
        if actions.len() != self.envs.len() * act_dim {
            return Err(EnvError::ActionDim {
                task: self.spec().task,
                expected: self.envs.len() * act_dim,
                got: actions.len(),
            });
        }
        let VecStep { observations, final_observations, infos } = &mut self.last;
        type Row<'a> = (((&'a mut Env, &'a [f64]), &'a mut [f64]), (&'a mut [f64], &'a mut StepInfo));
        let step_one = |(((env, action), observation), (final_observation, info)): Row| -> Result<(), EnvError> {
            *info = env.step(action, observation)?;
            if info.done() {
                final_observation.copy_from_slice(observation);
                env.reset(None);
                env.observe(observation)?;
            }
            Ok(())
        };
        match self.pool.as_ref().filter(|_| self.parallel) {
            None => self
                .envs
                .iter_mut()
                .zip(actions.chunks(act_dim))
                .zip(observations.chunks_mut(obs_dim))
                .zip(final_observations.chunks_mut(obs_dim).zip(infos.iter_mut()))
                .try_for_each(step_one)?,
            Some(pool) => pool.install(|| {
                self.envs
                    .par_iter_mut()
                    .zip(actions.par_chunks(act_dim))
                    .zip(observations.par_chunks_mut(obs_dim))
                    .zip(final_observations.par_chunks_mut(obs_dim).zip(infos.par_iter_mut()))
                    .try_for_each(step_one)
            })?,
        }
        Ok(&self.last)
    }
}
