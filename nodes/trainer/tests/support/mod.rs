#![allow(dead_code)] // each test file uses a part of it
//! Demonstration bags (the experiment crate's test support) and HalfCheetah sim nodes to roll
//! out on.

#[path = "../../../../crates/experiment/tests/support/mod.rs"]
mod bags;

pub use bags::*;

use wgail_envs::Task;

/// A HalfCheetah sim node on loopback DDS, running until the sender is used or dropped.
pub fn sim_node(
    mode: wgail_sim_node::Mode,
    namespace: &str,
    domain: u16,
    copies: u32,
    real_time_factor: f64,
) -> (tokio::sync::oneshot::Sender<()>, tokio::task::JoinHandle<anyhow::Result<()>>) {
    let args = wgail_sim_node::SimArgs {
        task: Task::HalfCheetah,
        mode,
        namespace: namespace.into(),
        num_envs: copies,
        threads: None,
        real_time_factor,
        command_timeout: 0.5,
        auto_reset: false,
        controller: "effort_controller".into(),
        seed: 0,
        dds: wgail_ros::DdsArgs::loopback(domain),
    };
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    (
        stop,
        tokio::spawn(wgail_sim_node::run(args, async move {
            let _ = stopped.await;
        })),
    )
}

/// A small WGAIL run on `task`: a weight every 256 steps, two PPO epochs of minibatches of 64, and
/// no evaluation or checkpoint before `total_steps`.
pub fn small_wgail(
    task: Task,
    seed: u64,
    total_steps: u64,
    num_envs: usize,
    steps_per_env: usize,
) -> wgail_experiment::config::TrainerConfig {
    use wgail_experiment::config::{Method, TrainerConfig};
    TrainerConfig {
        method: Method::Wgail,
        schedule: wgail_rl::gail::WeightSchedule { warmup_steps: 256, interval_steps: 256, stop_steps: total_steps },
        ppo: wgail_rl::config::PpoConfig {
            task,
            seed,
            total_steps,
            num_envs,
            steps_per_env,
            minibatch_size: 64,
            epochs: 2,
            eval_interval_steps: 100_000,
            eval_episodes: 1,
            ..Default::default()
        },
        discriminator: wgail_rl::gail::DiscriminatorConfig { batch_size: 64, ..Default::default() },
        checkpoint_interval_steps: 100_000,
        ..TrainerConfig::default()
    }
}
