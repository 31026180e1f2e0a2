//! WGAIL training throughput (HalfCheetah-v5 unless `--task` names another): in process, and
//! over ROS 2 on one and on two lockstep sim nodes (loopback DDS, all in this process), with the
//! service round trips per iteration counted. Settings: 8 copies × 256 steps per update, batch
//! 64, 10 epochs, demo batch 1,024, 4 discriminator steps per round.
//!
//! `cargo bench -p wgail-trainer-node --bench throughput -- [--steps N] [--task T] [--in-process-only] BAG`
//!
//! In process, it runs the trainer's settings with the fused CPU update (the PPO update and D's
//! steps off libtorch: `ppo.fused_cpu_update` and `discriminator.fused_cpu_update`) on 2 and on
//! 1 env thread, and on whichever of the two the learner measures faster (`ppo.choose_env_threads`,
//! the default), the same on libtorch, and without D's gradient penalty; over ROS 2, fused, on one
//! and two sim nodes and on one under SROS2 (authenticated, signed, encrypted). Each row gives
//! the seconds of each phase, summed over the run, from the run's metrics.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use wgail_envs::Task;
use wgail_experiment::config::TrainerConfig;
use wgail_experiment::run::Trainer;
use wgail_rl::train::{read_metrics, PhaseSeconds, METRICS_FILE};
use wgail_rl::vector_env::VectorEnv;
use wgail_ros::{DdsArgs, DdsConfig};
use wgail_sim_node::{Mode, SimArgs};
use wgail_trainer_node::lockstep::LockstepEnv;

const DOMAIN: u16 = 126;

fn config(task: Task, steps: u64, env_threads: usize) -> TrainerConfig {
    let mut config = TrainerConfig::default();
    config.ppo.env_threads = env_threads;
    config.ppo.task = task;
    config.ppo.total_steps = steps;
    config.ppo.eval_interval_steps = u64::MAX;
    config.checkpoint_interval_steps = u64::MAX / 2;
    config.ppo.fused_cpu_update = true;
    config.discriminator.fused_cpu_update = true;
    config.ppo.choose_env_threads = false;
    config
}

/// With the env choosing between its threads and one from its steps' times (the default).
fn chosen_threads(mut config: TrainerConfig) -> TrainerConfig {
    config.ppo.choose_env_threads = true;
    config
}

/// Without D's gradient penalty (the paper's plain D), to show in the same run what it costs.
fn plain_d(mut config: TrainerConfig) -> TrainerConfig {
    config.discriminator.gradient_penalty = 0.0;
    config
}

/// With the PPO update and D's steps and reward on libtorch.
fn libtorch(mut config: TrainerConfig) -> TrainerConfig {
    config.ppo.fused_cpu_update = false;
    config.discriminator.fused_cpu_update = false;
    config
}

/// The enclave of the SROS2 row's sim node and trainer: all allowed.
const ENCLAVE: &str = "/wgail/bench";

fn sim(task: Task, namespace: &str, copies: u32) -> tokio::sync::oneshot::Sender<()> {
    sim_as(task, namespace, copies, None)
}

/// A lockstep sim node, authenticating as `enclave` when one is given (the environment's
/// ROS_SECURITY_* then switch SROS2 on, as for every node).
fn sim_as(task: Task, namespace: &str, copies: u32, enclave: Option<&str>) -> tokio::sync::oneshot::Sender<()> {
    let mut args = SimArgs {
        task,
        mode: Mode::Lockstep,
        namespace: namespace.into(),
        num_envs: copies,
        threads: None,
        real_time_factor: 1.0,
        command_timeout: 0.5,
        auto_reset: false,
        controller: "effort_controller".into(),
        seed: 0,
        dds: DdsArgs::loopback(DOMAIN),
    };
    args.dds.enclave = enclave.map(String::from);
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(wgail_sim_node::run(args, async move {
        let _ = stopped.await;
    }));
    stop
}

async fn measure(label: &str, bag: PathBuf, steps: u64, config: TrainerConfig, env: Option<LockstepEnv>) {
    let dir = tempfile::tempdir().unwrap();
    let round_trips = env.as_ref().map(|e| e.round_trips.clone());
    let run = dir.path().join("run");
    let (wall, iterations) = tokio::task::spawn_blocking({
        let run = run.clone();
        move || {
            tch::set_num_threads(1);
            let env = env.map(|e| Box::new(e) as Box<dyn VectorEnv>);
            let mut trainer = Trainer::new(config, &[bag], &run, env).unwrap();
            let start = Instant::now();
            trainer.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
            (start.elapsed().as_secs_f64(), trainer.learner.counters.updates)
        }
    })
    .await
    .unwrap();
    let trips = round_trips.map_or(0, |t| t.load(Ordering::Relaxed));
    let rows = read_metrics(&run.join(METRICS_FILE)).unwrap();
    let total = |phase: fn(&PhaseSeconds) -> f64| rows.iter().map(|r| phase(&r.phases)).sum::<f64>();
    println!(
        "{{\"setup\": \"{label}\", \"env_steps\": {steps}, \"wall_s\": {wall:.2}, \"env_steps_per_s\": {:.0}, \"round_trips_per_iteration\": {:.1}, \"rollout_s\": {:.3}, \"policy_update_s\": {:.3}, \"discriminator_s\": {:.3}, \"reward_s\": {:.3}}}",
        steps as f64 / wall,
        trips as f64 / iterations.max(1) as f64,
        total(|p| p.rollout_s),
        total(|p| p.policy_update_s),
        total(|p| p.discriminator_s),
        total(|p| p.reward_s),
    );
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let args: Vec<String> = std::env::args().collect();
    const USAGE: &str =
        "usage: cargo bench -p wgail-trainer-node --bench throughput -- [--steps N] [--task T] [--in-process-only] BAG";
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("{USAGE}");
        return;
    }
    let value = |flag: &str| args.iter().position(|a| a == flag).map(|i| args[i + 1].clone());
    let steps = value("--steps").map_or(40_960, |v| v.parse().unwrap());
    let task: Task = value("--task").map_or(Task::HalfCheetah, |v| v.parse().unwrap());
    // The one argument that is neither a flag nor a flag's value (cargo bench adds `--bench`).
    let bag = args
        .iter()
        .enumerate()
        .skip(1)
        .find(|(i, a)| !a.starts_with('-') && !matches!(args[i - 1].as_str(), "--steps" | "--task"))
        .map(|(_, a)| PathBuf::from(a));
    let Some(bag) = bag else {
        eprintln!("throughput: no demonstration bag given (a directory or .mcap file the recorder wrote)\n{USAGE}");
        std::process::exit(2);
    };
    let in_process = [
        ("in process, 8 copies, 2 env threads, fused CPU update", config(task, steps, 2)),
        ("in process, 8 copies, 1 env thread, fused CPU update", config(task, steps, 1)),
        (
            "in process, 8 copies, 2 env threads or 1 as measured faster (the default), fused",
            chosen_threads(config(task, steps, 2)),
        ),
        ("in process, 8 copies, 2 env threads, on libtorch", libtorch(config(task, steps, 2))),
        ("in process, 8 copies, 1 env thread, on libtorch", libtorch(config(task, steps, 1))),
        ("in process, 8 copies, 2 env threads, fused, plain D (no gradient penalty)", plain_d(config(task, steps, 2))),
    ];
    for (label, config) in in_process {
        measure(label, bag.clone(), steps, config, None).await;
    }
    if args.iter().any(|a| a == "--in-process-only") {
        return;
    }
    let context = DdsConfig::loopback(DOMAIN).context().unwrap();
    let mut stops = vec![sim(task, "/bench_a", 8)];
    let env = LockstepEnv::connect(&context, &["/bench_a".into()], task, Duration::from_secs(30)).await.unwrap();
    measure("over ROS 2, one sim node with 8 copies", bag.clone(), steps, config(task, steps, 1), Some(env)).await;
    stops.extend([sim(task, "/bench_b", 4), sim(task, "/bench_c", 4)]);
    // One spinning node per participant: the second trainer gets a participant of its own.
    let context = DdsConfig::loopback(DOMAIN).context().unwrap();
    let env = LockstepEnv::connect(&context, &["/bench_b".into(), "/bench_c".into()], task, Duration::from_secs(30))
        .await
        .unwrap();
    measure("over ROS 2, two sim nodes with 4 copies each", bag.clone(), steps, config(task, steps, 1), Some(env))
        .await;

    // SROS2, with the governance `wgail security` writes: sim node and trainer authenticated,
    // messages signed, submessages encrypted.
    let keystore_dir = tempfile::tempdir().unwrap();
    let keystore = wgail_security::Keystore::create(keystore_dir.path(), DOMAIN).unwrap();
    let validity = wgail_security::Validity::days_from_now(1);
    let enclave = keystore.create_enclave(&wgail_security::allow_all(ENCLAVE), DOMAIN, &validity).unwrap();
    std::env::set_var("ROS_SECURITY_ENABLE", "true");
    std::env::set_var("ROS_SECURITY_STRATEGY", "Enforce");
    std::env::set_var("ROS_SECURITY_KEYSTORE", keystore_dir.path());
    stops.push(sim_as(task, "/bench_sros2", 8, Some(ENCLAVE)));
    let secured = DdsConfig::loopback(DOMAIN).secured(enclave).context().unwrap();
    let env = LockstepEnv::connect(&secured, &["/bench_sros2".into()], task, Duration::from_secs(30)).await.unwrap();
    measure("over ROS 2, one sim node with 8 copies, SROS2", bag, steps, config(task, steps, 1), Some(env)).await;
    for stop in stops {
        let _ = stop.send(());
    }
}
