//! The sim node driven over loopback DDS by a Rust client, in both modes, bad input included.

use std::time::Duration;

use futures::StreamExt;
use ros2_client::{Context, Node};
use tokio::sync::oneshot;
use wgail_envs::{Env, Task};
use wgail_msgs::{Reset, ResetRequest, Step, StepRecord, StepRequest};
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsArgs, DdsConfig};
use wgail_sim_node::{Mode, SimArgs};
use wgail_tests::conformance::{self, Subject};

const LIMIT: Duration = Duration::from_secs(30);

fn sim_args(mode: Mode, task: Task, domain: u16, num_envs: u32) -> SimArgs {
    SimArgs {
        task,
        mode,
        namespace: "/sim_test".into(),
        num_envs,
        threads: None,
        real_time_factor: 20.0,
        command_timeout: 0.5,
        auto_reset: false,
        controller: "effort_controller".into(),
        seed: 0,
        dds: DdsArgs::loopback(domain),
    }
}

/// Runs the node in this process until the returned sender is dropped or fired.
fn start_node(args: SimArgs) -> (oneshot::Sender<()>, tokio::task::JoinHandle<anyhow::Result<()>>) {
    let (stop, stopped) = oneshot::channel::<()>();
    let handle = tokio::spawn(wgail_sim_node::run(args, async move {
        let _ = stopped.await;
    }));
    (stop, handle)
}

fn client_node(domain: u16) -> (Context, Node) {
    let context = DdsConfig::loopback(domain).context().unwrap();
    let node = wgail_ros::spinning_node(&context, "/sim_test_client", "client").unwrap();
    (context, node)
}

fn name(leaf: &str) -> String {
    topics::under("/sim_test", leaf)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_over_ros_is_the_in_process_env_and_survives_bad_requests() {
    let domain = 71;
    let (stop, node_task) = start_node(sim_args(Mode::Lockstep, Task::HalfCheetah, domain, 3));
    let (_context, mut node) = client_node(domain);
    let reset = wgail_ros::client::<Reset>(&mut node, &name(leaf::RESET)).unwrap();
    let step = wgail_ros::client::<Step>(&mut node, &name(leaf::STEP)).unwrap();
    let records =
        wgail_ros::subscription::<StepRecord>(&mut node, &name(leaf::STEP_RECORD), &qos::reliable_stream(1000))
            .unwrap();
    assert!(wgail_ros::matched_within(LIMIT, || reset.wait_for_service(&node)).await, "reset service never appeared");
    assert!(wgail_ros::matched_within(LIMIT, || step.wait_for_service(&node)).await, "step service never appeared");

    let seeds = vec![5, 6, 7];
    let response = reset.async_call_service(ResetRequest { seeds: seeds.clone(), ..Default::default() }).await.unwrap();
    assert!(response.success, "{}", response.message);
    let mut lone: Vec<Env> = seeds
        .iter()
        .map(|&s| {
            let mut env = Env::new(Task::HalfCheetah).unwrap();
            env.reset(Some(s));
            env
        })
        .collect();
    let mut obs = vec![0.0; 17];
    for (i, env) in lone.iter().enumerate() {
        env.observe(&mut obs).unwrap();
        assert_eq!(response.observations[i * 17..(i + 1) * 17], obs[..], "copy {i} reset");
    }

    let steps = 40;
    for t in 0..steps {
        let actions: Vec<f64> = (0..18).map(|k| (((t * 31 + k * 17) % 21) as f64 / 10.0) - 1.0).collect();
        let response =
            step.async_call_service(StepRequest { env_indices: vec![], actions: actions.clone() }).await.unwrap();
        assert!(response.success, "{}", response.message);
        for (i, env) in lone.iter_mut().enumerate() {
            let info = env.step(&actions[i * 6..(i + 1) * 6], &mut obs).unwrap();
            assert_eq!(response.observations[i * 17..(i + 1) * 17], obs[..], "copy {i} step {t}");
            assert_eq!((response.rewards[i], response.x_positions[i]), (info.reward, info.x_position));
        }
    }

    // Bad requests are answered, and the node goes on serving.
    let bad = step.async_call_service(StepRequest { env_indices: vec![9], actions: vec![0.0; 6] }).await.unwrap();
    assert!(!bad.success && bad.message.contains("env index 9 is unknown"), "{}", bad.message);
    let bad = step.async_call_service(StepRequest { env_indices: vec![0], actions: vec![f64::NAN; 6] }).await.unwrap();
    assert!(!bad.success && bad.message.contains("NaN"), "{}", bad.message);
    let good = step.async_call_service(StepRequest { env_indices: vec![1], actions: vec![0.0; 6] }).await.unwrap();
    assert!(good.success);

    // One record per copy and step, in order per copy.
    let mut received = Vec::new();
    let mut stream = Box::pin(records.async_stream());
    while received.len() < 3 * steps + 1 {
        let (record, _) =
            tokio::time::timeout(LIMIT, stream.next()).await.expect("step records stopped").unwrap().unwrap();
        received.push(record);
    }
    for copy in 0..3u32 {
        let indices: Vec<u64> = received.iter().filter(|r| r.env_index == copy).map(|r| r.step).collect();
        let expected: Vec<u64> = (0..steps as u64 + u64::from(copy == 1)).collect();
        assert_eq!(indices, expected, "copy {copy}");
    }
    drop(stop);
    node_task.await.unwrap().unwrap();
}

/// The streaming interface's conformance checks (`wgail_tests::conformance`), which a robot
/// bridge passes too (`nodes/bridge/tests/conformance.rs`).
fn streaming_subject(domain: u16, real_time_factor: f64) -> Subject {
    Subject {
        domain,
        namespace: "/sim_test".into(),
        task: "HalfCheetah-v5",
        observation_dim: 17,
        action_dim: 6,
        control_period_s: 0.05,
        real_time_factor,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn streaming_steps_at_its_rate_takes_commands_and_counts_bad_ones() {
    let domain = 72;
    let (stop, node_task) = start_node(sim_args(Mode::Streaming, Task::HalfCheetah, domain, 1));
    conformance::takes_commands_and_counts_bad_ones(&streaming_subject(domain, 20.0)).await;
    drop(stop);
    node_task.await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_of_bad_commands_does_not_stall_the_sim() {
    let domain = 75;
    let mut args = sim_args(Mode::Streaming, Task::HalfCheetah, domain, 1);
    args.real_time_factor = 10.0;
    args.auto_reset = true;
    let (stop, node_task) = start_node(args);
    conformance::a_flood_of_bad_commands_does_not_stall_it(&streaming_subject(domain, 10.0)).await;
    drop(stop);
    node_task.await.unwrap().unwrap();
}
