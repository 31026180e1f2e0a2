//! The trainer on streaming sims, as on a robot bridge: two streaming sim nodes over loopback
//! DDS, one copy each, stepping at their own control rate; a copy left alone (as during a PPO
//! update) is cut and reset, the trainer's commands are what they mostly apply, and training
//! runs to its budget.

mod support;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use wgail_envs::Task;
use wgail_experiment::run::Trainer;
use wgail_rl::vector_env::VectorEnv;
use wgail_ros::DdsConfig;
use wgail_sim_node::Mode;
use wgail_trainer_node::streaming::StreamingEnv;

/// 10 ms of wall time per 50 ms step: slack for a loaded 2-core machine.
const REAL_TIME_FACTOR: f64 = 5.0;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_copy_left_alone_is_cut_and_reset_and_training_runs_to_its_budget() {
    let domain = 164;
    let dir = tempfile::tempdir().unwrap();
    let bag = support::repo_root().join("bags/halfcheetah-good-poor");
    let sims = ["/stream_a", "/stream_b"].map(|ns| support::sim_node(Mode::Streaming, ns, domain, 1, REAL_TIME_FACTOR));
    let namespaces = ["/stream_a".to_owned(), "/stream_b".to_owned()];
    let dds = DdsConfig::loopback(domain);

    // The env alone: steps at the sims' rate, then a pause (as a PPO update is) cuts both copies.
    let mut env = StreamingEnv::connect(&dds, &namespaces, Task::HalfCheetah, Duration::from_secs(30)).await.unwrap();
    let counters = env.counters.clone();
    let env = tokio::task::spawn_blocking(move || {
        let actions = vec![0.1; 2 * 6];
        env.reset(Some(7)).unwrap();
        for _ in 0..20 {
            let step = env.step(&actions).unwrap();
            assert!(step.infos.iter().all(|i| !i.done() && i.reward.is_finite()));
        }
        let held = env.observations().to_vec();
        std::thread::sleep(Duration::from_millis(300)); // 30 control steps at 5x real time
        let step = env.step(&actions).unwrap();
        assert!(step.infos.iter().all(|i| i.truncated && i.reward == 0.0), "{:?}", step.infos);
        assert_eq!(step.final_observations, held, "the cut episodes end at the observations held");
        let step = env.step(&actions).unwrap();
        assert!(step.infos.iter().all(|i| !i.done()), "the new episodes go on");
        env
    })
    .await
    .unwrap();
    assert_eq!(counters.resyncs.load(Ordering::Relaxed), 2);
    assert_eq!(counters.steps.load(Ordering::Relaxed), 2 * 22);
    drop(env);

    // Training on them, to the budget.
    let env = StreamingEnv::connect(&dds, &namespaces, Task::HalfCheetah, Duration::from_secs(30)).await.unwrap();
    let counters = env.counters.clone();
    let config = support::small_wgail(Task::HalfCheetah, 3, 1024, 2, 256);
    let run_dir = dir.path().join("run");
    let summary = train_to_budget(config, bag, run_dir, env, "on streaming sims").await;
    for (stop, task) in sims {
        let _ = stop.send(());
        task.await.unwrap().unwrap();
    }

    assert_eq!(summary.env_steps, 1024);
    let (steps, late, resyncs) = (
        counters.steps.load(Ordering::Relaxed),
        counters.late.load(Ordering::Relaxed),
        counters.resyncs.load(Ordering::Relaxed),
    );
    assert_eq!(steps, 1024, "two copies, 512 vector steps");
    eprintln!("streaming rollouts: {steps} steps, {late} late, {resyncs} resyncs");
    // Timing is the machine's; that the trainer's commands are what the sims mostly apply is not.
    assert!(late < steps / 2, "{late} of {steps} transitions applied something else than the trainer's command");
    let operators: Vec<&String> = summary.operators.keys().collect();
    assert_eq!(operators, ["good", "poor"]);
}

/// Trains on `bag` with `env` to the budget, within two minutes.
async fn train_to_budget(
    config: wgail_experiment::config::TrainerConfig,
    bag: std::path::PathBuf,
    run_dir: std::path::PathBuf,
    env: StreamingEnv,
    what: &str,
) -> wgail_experiment::summary::Summary {
    tokio::time::timeout(
        Duration::from_secs(120),
        tokio::task::spawn_blocking(move || {
            let mut trainer = Trainer::new(config, &[bag], &run_dir, Some(Box::new(env))).unwrap();
            trainer.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap()
        }),
    )
    .await
    .unwrap_or_else(|_| panic!("training {what} stalled"))
    .unwrap()
}

/// The trainer through a robot bridge: the sim node's ros2_control stand-in plays the robot,
/// the bridge serves it, and training on the Hopper bag runs to its budget, with the trainer's
/// commands what the robot mostly applies.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn training_through_a_robot_bridge_runs_to_its_budget() {
    let domain = 158.to_string();
    let dds_words = ["--domain", domain.as_str(), "--loopback"];
    let words = |node: &[&str]| -> Vec<String> { node.iter().chain(&dds_words).map(|w| w.to_string()).collect() };
    let robot = ["--mode", "ros2-control", "--task", "Hopper-v5", "--namespace", "/", "--command-timeout", "2"];
    // At real time, 8 ms a period: at twice that a loaded machine made a third of the steps late.
    let robot: wgail_sim_node::SimArgs =
        wgail_ros::parse_args(words(&[&robot[..], &["--real-time-factor", "1"]].concat())).unwrap();
    let description = support::repo_root().join("configs/robots/hopper.yaml");
    let bridge = ["--robot", description.to_str().unwrap(), "--namespace", "/robot_train"];
    let bridge: wgail_bridge_node::BridgeArgs = wgail_ros::parse_args(words(&bridge)).unwrap();
    let (stop_robot, stopped) = wgail_ros::shutdown_trigger();
    let robot = tokio::spawn(wgail_sim_node::run(robot, stopped));
    let (stop_bridge, stopped) = wgail_ros::shutdown_trigger();
    let bridge = tokio::spawn(wgail_bridge_node::run(bridge, stopped));

    let dds = DdsConfig::loopback(158);
    let namespaces = ["/robot_train".to_owned()];
    let env = StreamingEnv::connect(&dds, &namespaces, Task::Hopper, Duration::from_secs(30)).await.unwrap();
    let counters = env.counters.clone();
    let config = support::small_wgail(Task::Hopper, 3, 512, 1, 256);
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let bag = support::repo_root().join("bags/hopper-good-poor");
    let summary = train_to_budget(config, bag, run_dir, env, "through the bridge").await;
    let _ = stop_bridge.send(());
    bridge.await.unwrap().unwrap();
    let _ = stop_robot.send(());
    robot.await.unwrap().unwrap();

    assert_eq!(summary.env_steps, 512);
    let (steps, late) = (counters.steps.load(Ordering::Relaxed), counters.late.load(Ordering::Relaxed));
    assert_eq!(steps, 512);
    eprintln!("rollouts through the bridge: {steps} steps, {late} late");
    assert!(late < steps / 2, "{late} of {steps} transitions applied something else than the trainer's command");
}
