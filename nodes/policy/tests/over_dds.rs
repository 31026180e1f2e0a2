//! The policy node over loopback DDS: it evaluates a shipped expert on a real streaming sim
//! node, refuses a checkpoint of another task, and, against a scripted sim, stops commanding
//! when observations go stale, commands again when they resume, and skips bad observations.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use futures::StreamExt;
use wgail_envs::{Env, Task};
use wgail_msgs::std_msgs::Float64MultiArray;
use wgail_msgs::{EnvSpec, Observation, Reset, ResetResponse};
use wgail_policy_node::{EpisodeEnd, Evaluation, PolicyArgs};
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsArgs, DdsConfig};
use wgail_sim_node::{Mode, SimArgs};

const LIMIT: Duration = Duration::from_secs(60);

fn expert(task: &str, checkpoint: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../experts").join(task).join(checkpoint)
}

fn dds(domain: u16) -> DdsArgs {
    DdsArgs::loopback(domain)
}

fn streaming_sim(task: Task, namespace: &str, domain: u16) -> SimArgs {
    SimArgs {
        task,
        mode: Mode::Streaming,
        namespace: namespace.into(),
        num_envs: 1,
        threads: None,
        real_time_factor: 10.0,
        command_timeout: 0.5,
        auto_reset: false,
        controller: "effort_controller".into(),
        seed: 0,
        dds: dds(domain),
    }
}

fn policy_args(checkpoint: PathBuf, namespace: &str, domain: u16) -> PolicyArgs {
    PolicyArgs {
        checkpoint,
        namespace: namespace.into(),
        episodes: 0,
        seed: wgail_rl::eval::EVAL_SEED_BASE,
        max_steps: None,
        stale_timeout: 1.0,
        discovery_timeout: 15.0,
        out: None,
        dds: dds(domain),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn evaluates_an_expert_on_a_streaming_sim_node() {
    let (domain, ns) = (160, "/policy_eval");
    let dir = tempfile::tempdir().unwrap();
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    // Hopper's control step is 8 ms at real time. Not HalfCheetah's expert: its mean action has a
    // standing fixed point, and after a late first command or two most episodes stand (README).
    let sim_args = SimArgs { real_time_factor: 1.0, ..streaming_sim(Task::Hopper, ns, domain) };
    let sim = tokio::spawn(wgail_sim_node::run(sim_args, sim_stopped));

    let out = dir.path().join("evaluation.json");
    let args = PolicyArgs {
        episodes: 2,
        max_steps: Some(200),
        out: Some(out.clone()),
        ..policy_args(expert("Hopper-v5", "ckpt3"), ns, domain)
    };
    let evaluation = tokio::time::timeout(LIMIT, wgail_policy_node::run(args, std::future::pending()))
        .await
        .expect("the evaluation stalled")
        .unwrap();
    let _ = stop_sim.send(());
    sim.await.unwrap().unwrap();

    assert_eq!(evaluation.episodes.len(), 2, "{evaluation}");
    for (k, episode) in evaluation.episodes.iter().enumerate() {
        assert_eq!(episode.end, EpisodeEnd::StepLimit);
        assert_eq!(episode.seed, Some(wgail_rl::eval::EVAL_SEED_BASE + k as u64));
        // The best Hopper expert earns about 3 per step and hops forward, late commands or not:
        // in-process, with 3 zero actions first, 200 steps earned at least 593 (x 3.1).
        assert!(episode.episode_return > 400.0 && episode.final_x > 2.0, "{episode:?}");
        // Timing is the machine's; that its commands are mostly what the sim applies is not.
        assert!(episode.late_steps < 100, "{episode:?}");
    }
    assert!(
        evaluation.commands >= 390 && evaluation.bad_observations == 0 && evaluation.stale_periods == 0,
        "{evaluation}"
    );
    assert!(
        evaluation.episodes.iter().all(|e| e.steps == 200),
        "each cut after the record of its step 199: {evaluation:?}"
    );
    let written: Evaluation = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(written, evaluation);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn refuses_a_checkpoint_of_another_task() {
    let (domain, ns) = (161, "/policy_refuse");
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    let sim = tokio::spawn(wgail_sim_node::run(streaming_sim(Task::HalfCheetah, ns, domain), sim_stopped));
    let args = policy_args(expert("Hopper-v5", "ckpt3"), ns, domain);
    let err =
        tokio::time::timeout(LIMIT, wgail_policy_node::run(args, std::future::pending())).await.unwrap().unwrap_err();
    let _ = stop_sim.send(());
    sim.await.unwrap().unwrap();
    assert!(
        err.to_string().contains("holds a policy for Hopper-v5, but the sim on /policy_refuse serves HalfCheetah-v5"),
        "{err:#}"
    );
}

/// Commands that reached the scripted sim so far.
fn drain(commands: &ros2_client::Subscription<Float64MultiArray>) -> usize {
    std::iter::from_fn(|| commands.take().ok().flatten()).count()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stops_commanding_on_stale_observations_and_skips_bad_ones() {
    let (domain, ns) = (162, "/policy_stale");
    let task = Task::HalfCheetah;
    let env = Env::new(task).unwrap();
    let spec = env.spec();
    let observation_dim = spec.observation_names.len();

    // A scripted sim: the env spec, a reset service, observations when the test says.
    let context = DdsConfig::loopback(domain).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, ns, "scripted_sim").unwrap();
    let name = |l: &str| topics::under(ns, l);
    let spec_publisher = wgail_ros::publisher::<EnvSpec>(&mut node, &name(leaf::ENV_SPEC), &qos::latched()).unwrap();
    let observations =
        wgail_ros::publisher::<Observation>(&mut node, &name(leaf::OBSERVATION), &qos::reliable_stream(10)).unwrap();
    let commands =
        wgail_ros::subscription::<Float64MultiArray>(&mut node, &name(leaf::COMMAND), &qos::reliable_stream(100))
            .unwrap();
    let resets = wgail_ros::server::<Reset>(&mut node, &name(leaf::RESET)).unwrap();
    let reset_server = tokio::spawn(async move {
        let mut requests = Box::pin(resets.receive_request_stream());
        while let Some(Ok((id, _))) = requests.next().await {
            let _ = resets.async_send_response(id, ResetResponse { success: true, ..Default::default() }).await;
        }
    });
    spec_publisher.async_publish(wgail_sim_node::env_spec_message(spec, Mode::Streaming, 1)).await.unwrap();

    let (stop_policy, policy_stopped) = wgail_ros::shutdown_trigger();
    let args = PolicyArgs { stale_timeout: 0.3, ..policy_args(expert("HalfCheetah-v5", "ckpt3"), ns, domain) };
    let policy = tokio::spawn(wgail_policy_node::run(args, policy_stopped));
    let started = Instant::now();
    tokio::time::timeout(LIMIT, commands.wait_for_publisher(&node)).await.expect("the policy node never came up");

    let observation =
        |step: u64, values: Vec<f64>| Observation { demo_id: "teleop".into(), step, values, ..Default::default() };
    let publish_steps = |from: u64, to: u64| {
        let observations = &observations;
        async move {
            for step in from..to {
                observations.async_publish(observation(step, vec![0.0; observation_dim])).await.unwrap();
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        }
    };
    // Observations until the policy answers: discovery takes a moment.
    let mut step = 0;
    let mut answered = 0;
    while answered == 0 {
        assert!(started.elapsed() < LIMIT, "the policy never answered");
        publish_steps(step, step + 5).await;
        step += 5;
        answered += drain(&commands);
    }
    publish_steps(step, step + 10).await;
    step += 10;
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert!(drain(&commands) >= 5, "it answers fresh observations");

    // Bad observations are skipped: the wrong length, a value that is not finite.
    observations.async_publish(observation(step, vec![0.0; observation_dim + 1])).await.unwrap();
    let mut with_nan = vec![0.0; observation_dim];
    with_nan[3] = f64::NAN;
    observations.async_publish(observation(step, with_nan)).await.unwrap();

    // Silence past the stale timeout: nothing more is commanded.
    tokio::time::sleep(Duration::from_millis(800)).await;
    let after_stale = drain(&commands);
    assert_eq!(after_stale, 0, "no commands without fresh observations");

    // Observations resume: so do the commands.
    publish_steps(step, step + 10).await;
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert!(drain(&commands) >= 5, "it commands again");

    let _ = stop_policy.send(());
    let evaluation = tokio::time::timeout(LIMIT, policy).await.unwrap().unwrap().unwrap();
    reset_server.abort();
    assert_eq!((evaluation.bad_observations, evaluation.stale_periods), (2, 1), "{evaluation}");
    assert_eq!(evaluation.episodes.len(), 1, "one followed episode, ended by the shutdown");
    assert_eq!(evaluation.episodes[0].end, EpisodeEnd::Shutdown);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_resets_of_its_own_it_follows_the_episodes_the_sim_runs() {
    let (domain, ns) = (163, "/policy_follow");
    let dir = tempfile::tempdir().unwrap();
    // An untrained InvertedPendulum policy drops the pole within a few dozen steps, so the
    // sim (auto-resetting, its episodes unnamed) runs many short episodes.
    let checkpoint = dir.path().join("ckpt");
    let ppo = wgail_rl::learner::OnPolicyLearner::new(
        wgail_rl::config::PpoConfig { task: Task::InvertedPendulum, num_envs: 1, ..Default::default() },
        wgail_rl::Device::Cpu,
    )
    .unwrap();
    wgail_rl::checkpoint::save(&ppo, &checkpoint, &wgail_rl::checkpoint::Provenance::default(), false).unwrap();
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    let sim_args = SimArgs { auto_reset: true, ..streaming_sim(Task::InvertedPendulum, ns, domain) };
    let sim = tokio::spawn(wgail_sim_node::run(sim_args, sim_stopped));

    let (stop_policy, policy_stopped) = wgail_ros::shutdown_trigger();
    let policy = tokio::spawn(wgail_policy_node::run(policy_args(checkpoint, ns, domain), policy_stopped));
    tokio::time::sleep(Duration::from_secs(4)).await;
    let _ = stop_policy.send(());
    let evaluation = tokio::time::timeout(LIMIT, policy).await.unwrap().unwrap().unwrap();
    let _ = stop_sim.send(());
    sim.await.unwrap().unwrap();

    let complete: Vec<_> = evaluation.complete().collect();
    assert!(complete.len() >= 3, "{evaluation}");
    assert!(evaluation.episodes.iter().all(|e| e.end != EpisodeEnd::CutByReset), "{:#?}", evaluation.episodes);
    for episode in &complete {
        // InvertedPendulum-v5 pays 1 per step the pole stays up, 0 for the step it falls: every
        // record of the episode counted, once.
        assert_eq!(episode.episode_return, (episode.steps - 1) as f64, "{episode:?}");
        assert!(episode.steps >= 2 && episode.end == EpisodeEnd::Terminated, "{episode:?}");
    }
    assert_eq!(evaluation.episodes.last().unwrap().end, EpisodeEnd::Shutdown);
}
