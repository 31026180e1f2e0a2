//! Env steps per second: one env, and the vector env on 1 and 2 threads.
//!
//!   cargo bench -p wgail-envs --bench env_steps -- [--seconds S] [TASK ...]
//!
//! Prints one JSON object per line; `scripts/bench-envs` runs it beside Gymnasium and makes the
//! table in BENCHMARKS.md. Actions are uniform in the control range; episodes auto-reset.

use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wgail_envs::{Env, Task, VecEnv};

fn random_actions(rng: &mut ChaCha8Rng, low: &[f64], high: &[f64], rows: usize, count: usize) -> Vec<Vec<f64>> {
    (0..count)
        .map(|_| (0..rows).flat_map(|_| low.iter().zip(high)).map(|(l, h)| rng.random_range(*l..*h)).collect())
        .collect()
}

fn single(task: Task, seconds: f64) -> f64 {
    let mut env = Env::new(task).unwrap();
    let spec = env.spec().clone();
    let actions = random_actions(&mut ChaCha8Rng::seed_from_u64(0), &spec.action_low, &spec.action_high, 1, 1024);
    let mut obs = vec![0.0; spec.observation_dim()];
    env.reset(Some(0));
    let (start, mut steps) = (Instant::now(), 0u64);
    while start.elapsed() < Duration::from_secs_f64(seconds) {
        for action in &actions {
            if env.step(action, &mut obs).unwrap().done() {
                env.reset(None);
            }
        }
        steps += actions.len() as u64;
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

fn vectorized(task: Task, num_envs: usize, threads: usize, seconds: f64) -> f64 {
    let mut env = VecEnv::new(task, num_envs, threads).unwrap();
    let spec = env.spec().clone();
    let actions = random_actions(&mut ChaCha8Rng::seed_from_u64(0), &spec.action_low, &spec.action_high, num_envs, 256);
    env.reset(Some(0));
    let (start, mut steps) = (Instant::now(), 0u64);
    while start.elapsed() < Duration::from_secs_f64(seconds) {
        for action in &actions {
            env.step(action).unwrap();
        }
        steps += (actions.len() * num_envs) as u64;
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let mut seconds = 3.0;
    if let Some(i) = args.iter().position(|a| a == "--seconds") {
        seconds = args[i + 1].parse().expect("--seconds takes a number");
        args.drain(i..=i + 1);
    }
    let tasks: Vec<Task> = if args.is_empty() {
        vec![Task::HalfCheetah, Task::Hopper, Task::Ant]
    } else {
        args.iter().map(|a| a.parse().unwrap()).collect()
    };
    for task in tasks {
        let row = |setup: &str, steps_per_s: f64| {
            println!(r#"{{"impl": "rust", "task": "{task}", "setup": "{setup}", "steps_per_s": {steps_per_s:.0}}}"#)
        };
        row("1 env", single(task, seconds));
        row("VecEnv 8 envs, 1 thread", vectorized(task, 8, 1, seconds));
        row("VecEnv 8 envs, 2 threads", vectorized(task, 8, 2, seconds));
    }
}
