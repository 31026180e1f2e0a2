//! The trainer over ROS 2: rollouts on two lockstep sim nodes over loopback DDS equal in-process
//! rollouts, the weights reach a foreign Cyclone DDS subscriber, and the node trains on the task
//! its bags were recorded on.

mod support;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::oneshot;
use wgail_envs::Task;
use wgail_experiment::config::{Method, TrainerConfig};
use wgail_experiment::run::Trainer;
use wgail_ros::{DdsArgs, DdsConfig};
use wgail_sim_node::Mode;
use wgail_trainer_node::args::TrainerArgs;
use wgail_trainer_node::lockstep::LockstepEnv;

fn demo_bag(dir: &std::path::Path) -> std::path::PathBuf {
    let steady = support::Operator {
        name: "steady",
        confidence: 0.9,
        demos: 2,
        steps: 120,
        act: Box::new(|_| vec![0.3, -0.2, 0.1, 0.3, -0.2, 0.1]),
    };
    let wobbly = support::Operator {
        name: "wobbly",
        confidence: 0.3,
        demos: 2,
        steps: 120,
        act: Box::new(|obs: &[f64]| obs[..6].iter().map(|x| (x * 7.0).sin()).collect()),
    };
    support::write_bag(&dir.join("demos"), Task::HalfCheetah, &[steady, wobbly], 40)
}

fn config(num_envs: usize) -> TrainerConfig {
    support::small_wgail(Task::HalfCheetah, 9, 1024, num_envs, 64)
}

/// The trainer node's arguments for a run in process on loopback `domain`, with no flag set.
fn node_args(bag: std::path::PathBuf, run_dir: std::path::PathBuf, domain: u16) -> TrainerArgs {
    TrainerArgs {
        bags: vec![bag],
        out: Some(run_dir),
        resume: None,
        config: None,
        task: None,
        method: None,
        beta: None,
        labelled_fraction: None,
        steps: None,
        seed: None,
        sims: vec![],
        streaming: false,
        discovery_timeout: 30.0,
        reply_timeout: 6.0,
        publish_period: None,
        overrides: vec![],
        quiet: true,
        dds: DdsArgs::loopback(domain),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rollouts_on_two_lockstep_sim_nodes_train_exactly_as_in_process() {
    let domain = 122;
    let dir = tempfile::tempdir().unwrap();
    let bag = demo_bag(dir.path());

    let in_process_dir = dir.path().join("in_process");
    let bags = vec![bag.clone()];
    let local = tokio::task::spawn_blocking(move || {
        let mut trainer = Trainer::new(config(4), &bags, &in_process_dir, None).unwrap();
        trainer.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
        (trainer.learner.net.params_to_vec(), trainer.gail.unwrap().weights)
    })
    .await
    .unwrap();

    let (stop_a, sim_a) = support::sim_node(Mode::Lockstep, "/sim_a", domain, 3, 1.0);
    let (stop_b, sim_b) = support::sim_node(Mode::Lockstep, "/sim_b", domain, 1, 1.0);
    let context = DdsConfig::loopback(domain).context().unwrap();
    let env =
        LockstepEnv::connect(&context, &["/sim_a".into(), "/sim_b".into()], Task::HalfCheetah, Duration::from_secs(30))
            .await
            .unwrap();
    let round_trips = env.round_trips.clone();
    let over_ros_dir = dir.path().join("over_ros");
    let remote = tokio::task::spawn_blocking(move || {
        let mut trainer = Trainer::new(config(4), &[bag], &over_ros_dir, Some(Box::new(env))).unwrap();
        trainer.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
        (trainer.learner.net.params_to_vec(), trainer.gail.unwrap().weights)
    })
    .await
    .unwrap();

    assert_eq!(remote.1, local.1, "the weights differ between ROS and in-process rollouts");
    assert!(remote.0 == local.0, "the policies differ between ROS and in-process rollouts");
    // 1024 env steps over 4 copies: 256 vector steps of 2 step requests each, plus resets.
    let trips = round_trips.load(std::sync::atomic::Ordering::Relaxed);
    assert!(trips >= 512, "{trips} round trips");
    for (stop, task) in [(stop_a, sim_a), (stop_b, sim_b)] {
        let _ = stop.send(());
        task.await.unwrap().unwrap();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_trainer_node_publishes_weights_that_a_cyclone_subscriber_decodes() {
    use wgail_tests::{cyclone_peer, BoundedChild};
    let domain = 123;
    let dir = tempfile::tempdir().unwrap();
    let bag = demo_bag(dir.path());
    let run_dir = dir.path().join("run");
    let config_path = dir.path().join("trainer.yaml");
    std::fs::write(&config_path, serde_saphyr::to_string(&config(2)).unwrap()).unwrap();

    // The foreign subscriber listens first; the trainer's first weights reach it live.
    let mut peer = cyclone_peer("cyclone_peer.py");
    peer.args(["echo-demo-weights", "--domain", &domain.to_string(), "--timeout", "60"]);
    let peer = tokio::task::spawn_blocking(move || {
        BoundedChild::spawn(peer, "Cyclone DemoWeights subscriber").wait(Duration::from_secs(75))
    });

    let args = TrainerArgs {
        config: Some(config_path),
        // Long enough for the peer's discovery; the stop below ends it early.
        steps: Some(1 << 20),
        publish_period: Some(0.5),
        ..node_args(bag, run_dir.clone(), domain)
    };
    let (stop, stopped) = oneshot::channel::<()>();
    let trainer = tokio::spawn(wgail_trainer_node::node::run(
        args,
        async move {
            let _ = stopped.await;
        },
        |_| {},
    ));

    let finished = peer.await.unwrap();
    let _ = stop.send(());
    let (summary, _) = trainer.await.unwrap().unwrap();
    assert!(finished.success, "Cyclone peer failed:\n{}", finished.stderr);
    let received: wgail_msgs::DemoWeights = serde_json::from_str(finished.stdout.trim())
        .unwrap_or_else(|e| panic!("no DemoWeights ({e}):\n{}", finished.stdout));
    assert_eq!(received.demos.len(), 4);
    assert_eq!(received.beta, 1.0);
    let history = std::fs::read_to_string(run_dir.join(wgail_experiment::layout::WEIGHTS_HISTORY_FILE)).unwrap();
    let published: Vec<wgail_experiment::layout::WeightsUpdate> =
        history.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let matching = published
        .iter()
        .find(|u| u.env_steps == received.env_steps)
        .expect("the received weights are in the run's history");
    for (sent, got) in matching.demos.iter().zip(&received.demos) {
        assert_eq!((&sent.demo_id, &sent.operator_name, sent.steps), (&got.demo_id, &got.operator_name, got.steps));
        assert_eq!(sent.mean_weight, got.mean_weight, "{}", sent.demo_id);
    }
    assert!(summary.stopped_early, "the stop request ended training early, with outputs written");
    assert!(run_dir.join(wgail_experiment::layout::SUMMARY_FILE).exists());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_trainer_node_trains_on_the_task_its_bags_were_recorded_on() {
    let domain = 181;
    let dir = tempfile::tempdir().unwrap();
    let hopper = support::Operator {
        name: "hopper",
        confidence: 1.0,
        demos: 2,
        steps: 60,
        act: Box::new(|_| vec![0.1, -0.1, 0.2]),
    };
    let bag = support::write_bag(&dir.path().join("hopper"), Task::Hopper, &[hopper], 5);
    let small = [
        "ppo.num_envs=1",
        "ppo.steps_per_env=64",
        "ppo.epochs=1",
        "ppo.eval_episodes=1",
        "discriminator.batch_size=32",
    ];
    let overrides: Vec<String> = small.map(String::from).to_vec();

    // No task named: the default (HalfCheetah-v5) gives way to the bags' Hopper-v5.
    let args = TrainerArgs {
        steps: Some(128),
        method: Some(Method::Gail),
        overrides: overrides.clone(),
        ..node_args(bag.clone(), dir.path().join("run"), domain)
    };
    let (summary, _) = wgail_trainer_node::node::run(args, std::future::pending(), |_| {}).await.unwrap();
    assert_eq!((summary.task.as_str(), summary.env_steps), ("Hopper-v5", 128));

    // A named task is kept, and then the bags' dimensions are refused with a hint.
    let named = TrainerArgs {
        task: Some(Task::HalfCheetah),
        steps: Some(128),
        overrides,
        ..node_args(bag, dir.path().join("named"), domain)
    };
    let err = wgail_trainer_node::node::run(named, std::future::pending(), |_| {}).await.unwrap_err();
    assert!(format!("{err:#}").contains("HalfCheetah-v5 has 17 and 6 (name the bags' task with --task)"), "{err:#}");
}
