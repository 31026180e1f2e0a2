//! PPO training throughput on HalfCheetah-v5 with the settings of SB3's side of the benchmark
//! (scripts/bench-sb3-ppo.py): 8 envs × 256 steps per update, batch 64, 10 epochs, [64, 64] tanh
//! nets, obs and reward normalization, 1 libtorch thread. Times rollouts plus updates, as SB3's
//! `learn()`; no evaluation or checkpoints. Prints one JSON line.
//!
//! `cargo bench -p wgail-rl --bench ppo_throughput -- [--steps N] [--env-threads T] [--fused] [--trpo]`
//! (`--fused`: the update without libtorch, `fused_cpu_update`; `--trpo`: a TRPO step of the
//! policy and the same 10 epochs of minibatches on the value net in place of PPO's epochs).

use std::time::Instant;

use wgail_envs::Task;
use wgail_rl::config::{Algorithm, PpoConfig};
use wgail_rl::learner::OnPolicyLearner;
use wgail_rl::Device;

fn arg(name: &str, default: u64) -> u64 {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).map_or(default, |v| v.parse().expect(name))
}

fn main() {
    let steps = arg("--steps", 100_352);
    let env_threads = arg("--env-threads", 1) as usize;
    let fused_cpu_update = std::env::args().any(|a| a == "--fused");
    let algorithm = if std::env::args().any(|a| a == "--trpo") { Algorithm::Trpo } else { Algorithm::Ppo };
    tch::set_num_threads(1);
    let config = PpoConfig {
        task: Task::HalfCheetah,
        total_steps: steps,
        num_envs: 8,
        steps_per_env: 256,
        env_threads,
        choose_env_threads: false,
        fused_cpu_update,
        algorithm,
        ..PpoConfig::default()
    };
    let mut ppo = OnPolicyLearner::new(config, Device::Cpu).expect("HalfCheetah-v5 loads");
    let (mut rollout_s, mut update_s) = (0.0, 0.0);
    let start = Instant::now();
    while !ppo.is_done() {
        let t = Instant::now();
        let rollout = ppo.collect_rollout().expect("the env steps");
        rollout_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        ppo.update(&rollout, rollout.env_rewards.clone());
        update_s += t.elapsed().as_secs_f64();
    }
    let wall_s = start.elapsed().as_secs_f64();
    let done = ppo.counters.env_steps;
    println!(
        "{{\"impl\": \"{}\", \"env_id\": \"HalfCheetah-v5\", \"num_envs\": 8, \"n_steps\": 256, \"env_threads\": {env_threads}, \"steps\": {done}, \"wall_s\": {wall_s:.3}, \"rollout_s\": {rollout_s:.3}, \"update_s\": {update_s:.3}, \"env_steps_per_s\": {:.1}}}",
        match (algorithm, fused_cpu_update) {
            (Algorithm::Trpo, _) => "wgail-rl trpo",
            (Algorithm::Ppo, true) => "wgail-rl fused",
            (Algorithm::Ppo, false) => "wgail-rl",
        },
        done as f64 / wall_s
    );
}
