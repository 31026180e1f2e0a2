//! The rollout phase beside the raw step rate of the same env copies on the same threads, on
//! the same states: HalfCheetah-v5 (or `--task`), 8 copies, 1 and 2 env threads, the learner's
//! rollouts of 256 steps per copy with a fresh policy. "raw" counts only the time inside the
//! vector env's `step` (MuJoCo and the threads' hand-off); "rollout" the whole phase (policy
//! sampling, observation normalization, bookkeeping as well). Prints one JSON line per row.
//!
//! `cargo bench -p wgail-rl --bench rollout -- [--steps N] [--task T]`

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use wgail_envs::{EnvSpec, Task, VecEnv, VecEnvSnapshot, VecStep};
use wgail_rl::config::PpoConfig;
use wgail_rl::learner::OnPolicyLearner;
use wgail_rl::vector_env::{StepError, VectorEnv};
use wgail_rl::Device;

/// A vector env that adds the wall time of its steps to a shared counter, in nanoseconds.
struct Timed {
    env: VecEnv,
    stepping_ns: Arc<AtomicU64>,
}

impl VectorEnv for Timed {
    fn spec(&self) -> &EnvSpec {
        self.env.spec()
    }
    fn num_envs(&self) -> usize {
        self.env.num_envs()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<&[f64], StepError> {
        Ok(self.env.reset(seed))
    }
    fn observations(&self) -> &[f64] {
        self.env.observations()
    }
    fn step(&mut self, actions: &[f64]) -> Result<&VecStep, StepError> {
        let started = Instant::now();
        let step = self.env.step(actions)?;
        self.stepping_ns.fetch_add(started.elapsed().as_nanos() as u64, Ordering::Relaxed);
        Ok(step)
    }
    fn snapshot(&self) -> Option<VecEnvSnapshot> {
        Some(self.env.snapshot())
    }
    fn restore(&mut self, snapshot: &VecEnvSnapshot) -> Result<(), StepError> {
        Ok(self.env.restore(snapshot)?)
    }
}

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned()
}

fn main() {
    let steps: usize = arg("--steps").map_or(204_800, |v| v.parse().expect("--steps"));
    let task: Task = arg("--task").map_or(Task::HalfCheetah, |v| v.parse().expect("--task"));
    let copies = 8;
    for threads in [1, 2] {
        let stepping_ns = Arc::new(AtomicU64::new(0));
        let env = Timed {
            env: VecEnv::new(task, copies, threads).expect("the task loads"),
            stepping_ns: stepping_ns.clone(),
        };
        let config =
            PpoConfig { task, num_envs: copies, steps_per_env: 256, env_threads: threads, ..PpoConfig::default() };
        let mut learner = OnPolicyLearner::with_env(config, Box::new(env), Device::Cpu).expect("the task loads");
        let started = Instant::now();
        let mut done = 0;
        while done < steps {
            done += learner.collect_rollout().expect("the env steps").len();
        }
        let rollout = done as f64 / started.elapsed().as_secs_f64();
        let raw = done as f64 / (stepping_ns.load(Ordering::Relaxed) as f64 * 1e-9);
        println!(
            "{{\"task\": \"{task}\", \"copies\": {copies}, \"env_threads\": {threads}, \"raw_steps_per_s\": {raw:.0}, \"rollout_steps_per_s\": {rollout:.0}, \"rollout_share_of_raw\": {:.3}}}",
            rollout / raw
        );
    }
}
