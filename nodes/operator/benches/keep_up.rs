//! How fast a streaming sim can run with the operator still answering every observation in
//! time: the sim, the recorder and the operator in one process on loopback DDS (as `wgail
//! collect` runs them), HalfCheetah-v5, two 1000-step demonstrations per real-time factor.
//!
//!   cargo bench -p wgail-operator-node --bench keep_up -- [--demos N] [RTF ...]

use std::path::Path;
use std::time::{Duration, Instant};

use futures::StreamExt;
use wgail_envs::Task;
use wgail_msgs::SimStatus;
use wgail_operator_node::{ImperfectionArgs, MistakeKind, OperatorArgs};
use wgail_recorder_node::RecorderArgs;
use wgail_rl::checkpoint::{self, Provenance};
use wgail_rl::config::PpoConfig;
use wgail_rl::learner::OnPolicyLearner;
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsArgs, DdsConfig};
use wgail_sim_node::{Mode, SimArgs};

const DOMAIN: u16 = 104;

async fn status_where(status: &ros2_client::Subscription<SimStatus>, until: impl Fn(&SimStatus) -> bool) -> SimStatus {
    let mut stream = Box::pin(status.async_stream());
    loop {
        let (s, _) = tokio::time::timeout(Duration::from_secs(60), stream.next())
            .await
            .expect("no sim status")
            .unwrap()
            .unwrap();
        if until(&s) {
            return s;
        }
    }
}

async fn one_factor(checkpoint: &Path, bags: &Path, real_time_factor: f64, demos: usize) {
    let namespace = format!("/keep_up_{}", (real_time_factor * 10.0) as u64);
    let dds = DdsArgs::loopback(DOMAIN);
    let sim = SimArgs {
        task: Task::HalfCheetah,
        mode: Mode::Streaming,
        namespace: namespace.clone(),
        num_envs: 1,
        threads: None,
        real_time_factor,
        command_timeout: 0.5,
        auto_reset: false,
        controller: "effort_controller".into(),
        seed: 0,
        dds: dds.clone(),
    };
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    let sim_task = tokio::spawn(wgail_sim_node::run(sim, sim_stopped));
    let recorder = RecorderArgs {
        output: bags.join(&namespace[1..]),
        namespace: namespace.clone(),
        topics: vec![],
        max_bag_size: None,
        max_bag_duration: None,
        flush_interval: 1.0,
        discovery_timeout: 5.0,
        queue_capacity: 100_000,
        dds: dds.clone(),
    };
    let (stop_recorder, recorder_stopped) = wgail_ros::shutdown_trigger();
    let recorder_task = tokio::spawn(wgail_recorder_node::run(recorder, recorder_stopped));
    let context = DdsConfig::loopback(DOMAIN).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/keep_up_bench", "watch").unwrap();
    let status = wgail_ros::subscription::<SimStatus>(
        &mut node,
        &topics::under(&namespace, leaf::STATUS),
        &qos::reliable_stream(10),
    )
    .unwrap();
    // The sim's first, unnamed episode: 1000 steps of the zero action, all timeouts.
    let idle = status_where(&status, |s| s.steps >= 1000).await;

    let args = OperatorArgs {
        checkpoint: checkpoint.to_owned(),
        namespace: namespace.clone(),
        command_topic: None,
        operator_name: "bench".into(),
        confidence: Some(1.0),
        imperfection: ImperfectionArgs {
            mean_action: true,
            noise_std: 0.0,
            mistake_prob: 0.0,
            mistake_steps: 1,
            mistake_kind: MistakeKind::Random,
        },
        demos,
        min_pairs: None,
        max_steps: None,
        seed: 0,
        stale_timeout: 5.0,
        discovery_timeout: 15.0,
        wait_for_recorder: true,
        dds,
    };
    let started = Instant::now();
    let summary = wgail_operator_node::run(args, std::future::pending()).await.unwrap();
    let wall_s = started.elapsed().as_secs_f64();
    let after = status_where(&status, |s| s.steps >= idle.steps + summary.steps()).await;
    let _ = stop_recorder.send(());
    let recording = recorder_task.await.unwrap().unwrap();
    let _ = stop_sim.send(());
    sim_task.await.unwrap().unwrap();
    let timeouts = after.command_timeouts - idle.command_timeouts;
    let superseded: u64 = summary.demos.iter().map(|d| d.superseded_observations).sum();
    println!(
        "| {real_time_factor} | {:.2} | {} | {} | {} | {} | {} |",
        wall_s / summary.steps() as f64 * 1000.0,
        summary.steps(),
        summary.late_steps(),
        superseded,
        timeouts,
        recording.dropped
    );
}

fn main() {
    wgail_ros::init_logging();
    let mut demos = 2;
    let mut factors = Vec::new();
    let mut args = std::env::args().skip(1).filter(|a| a != "--bench");
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--demos" => demos = args.next().and_then(|n| n.parse().ok()).expect("--demos N"),
            factor => factors.push(factor.parse::<f64>().expect("a real-time factor")),
        }
    }
    if factors.is_empty() {
        factors = vec![10.0, 20.0, 40.0, 80.0];
    }
    let dir = tempfile::tempdir().unwrap();
    let ppo = OnPolicyLearner::new(
        PpoConfig { task: Task::HalfCheetah, num_envs: 1, ..PpoConfig::default() },
        wgail_rl::Device::Cpu,
    )
    .unwrap();
    let checkpoint = dir.path().join("ckpt");
    checkpoint::save(&ppo, &checkpoint, &Provenance::default(), false).unwrap();
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build().unwrap();
    println!("| real-time factor | wall s per 1000 steps | steps | late steps | superseded observations | sim timeouts | recorder drops |");
    println!("|---:|---:|---:|---:|---:|---:|---:|");
    for factor in factors {
        runtime.block_on(one_factor(&checkpoint, dir.path(), factor, demos));
    }
}
