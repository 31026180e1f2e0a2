//! The sim node driven over loopback DDS by a Rust client, in both modes, bad input included.

use std::time::Duration;

use futures::StreamExt;
use ros2_client::{Context, Node};
use tokio::sync::oneshot;
use wgail_envs::{Env, Task};
use wgail_msgs::std_msgs::Float64MultiArray;
use wgail_msgs::{EnvSpec, Reset, ResetRequest, SimStatus, Step, StepRecord, StepRequest};
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsArgs, DdsConfig};
use wgail_sim_node::{Mode, SimArgs};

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
        seed: 0,
        dds: DdsArgs { domain: Some(domain), loopback: true },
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn streaming_steps_at_its_rate_takes_commands_and_counts_bad_ones() {
    let domain = 72;
    let (stop, node_task) = start_node(sim_args(Mode::Streaming, Task::HalfCheetah, domain, 1));
    let (_context, mut node) = client_node(domain);
    let spec = wgail_ros::subscription::<EnvSpec>(&mut node, &name(leaf::ENV_SPEC), &qos::latched()).unwrap();
    let records =
        wgail_ros::subscription::<StepRecord>(&mut node, &name(leaf::STEP_RECORD), &qos::reliable_stream(1000))
            .unwrap();
    let status =
        wgail_ros::subscription::<SimStatus>(&mut node, &name(leaf::STATUS), &qos::reliable_stream(10)).unwrap();
    let commands =
        wgail_ros::publisher::<Float64MultiArray>(&mut node, &name(leaf::COMMAND), &qos::reliable_stream(10)).unwrap();
    let reset = wgail_ros::client::<Reset>(&mut node, &name(leaf::RESET)).unwrap();

    let (spec, _) = tokio::time::timeout(LIMIT, spec.async_take()).await.expect("no env spec").unwrap();
    assert_eq!((spec.task.as_str(), spec.mode.as_str(), spec.num_envs), ("HalfCheetah-v5", "streaming", 1));
    assert_eq!((spec.observation_names.len(), spec.action_names.len()), (17, 6));
    assert!((spec.control_period_s - 0.05).abs() < 1e-12);

    assert!(wgail_ros::matched_within(LIMIT, || reset.wait_for_service(&node)).await, "reset service never appeared");
    let response = reset
        .async_call_service(ResetRequest {
            seeds: vec![1],
            demo_ids: vec!["tester-0000beef".into()],
            ..Default::default()
        })
        .await
        .unwrap();
    assert!(response.success);

    // A valid command, two bad ones, then one out of bounds, which must show up clipped.
    assert!(
        wgail_ros::matched_within(LIMIT, || commands.wait_for_subscription(&node)).await,
        "the sim never subscribed"
    );
    let out_of_bounds = vec![2.0, -3.0, 0.5, 0.0, 0.0, 0.0];
    for data in [vec![0.1; 6], vec![0.0; 4], vec![f64::NAN; 6], out_of_bounds.clone()] {
        commands.async_publish(Float64MultiArray::from_vec(data)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let mut stream = Box::pin(records.async_stream());
    let clipped = loop {
        let (record, _) =
            tokio::time::timeout(LIMIT, stream.next()).await.expect("step records stopped").unwrap().unwrap();
        if record.demo_id == "tester-0000beef" && record.action_commanded == out_of_bounds {
            break record;
        }
    };
    assert_eq!(clipped.action_applied, [1.0, -1.0, 0.5, 0.0, 0.0, 0.0]);
    assert_eq!(clipped.observation.len(), 17);

    // The status counts the bad commands, and the sim runs at its real-time factor.
    let mut status_stream = Box::pin(status.async_stream());
    let counted = loop {
        let (s, _) = tokio::time::timeout(LIMIT, status_stream.next()).await.expect("no status").unwrap().unwrap();
        if s.commands_received >= 4 && s.real_time_factor > 0.0 {
            break s;
        }
    };
    assert_eq!((counted.commands_rejected, counted.commands_clipped), (2, 1), "{counted:?}");
    assert!(counted.steps > 0 && counted.mode == "streaming");
    assert!(counted.real_time_factor > 5.0, "ran at {}x, asked for 20x", counted.real_time_factor);
    drop(stop);
    node_task.await.unwrap().unwrap();
}

/// A bounded flood of bad commands (2,000 NaN commands, sent as fast as DDS takes them) does
/// not slow the sim: it keeps its real-time factor and counts what it rejects.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_of_bad_commands_does_not_stall_the_sim() {
    let domain = 75;
    let mut args = sim_args(Mode::Streaming, Task::HalfCheetah, domain, 1);
    args.real_time_factor = 10.0;
    args.auto_reset = true;
    let (stop, node_task) = start_node(args);
    let (_context, mut node) = client_node(domain);
    let status =
        wgail_ros::subscription::<SimStatus>(&mut node, &name(leaf::STATUS), &qos::reliable_stream(10)).unwrap();
    let commands =
        wgail_ros::publisher::<Float64MultiArray>(&mut node, &name(leaf::COMMAND), &qos::reliable_stream(10)).unwrap();
    assert!(
        wgail_ros::matched_within(LIMIT, || commands.wait_for_subscription(&node)).await,
        "the sim never subscribed"
    );

    let flood_started = std::time::Instant::now();
    for _ in 0..2000 {
        let _ = commands.async_publish(Float64MultiArray::from_vec(vec![f64::NAN; 6])).await;
        if flood_started.elapsed() > Duration::from_secs(10) {
            break;
        }
    }
    // The first status published wholly after the flood shows the rate the sim kept meanwhile.
    let mut stream = Box::pin(status.async_stream());
    let mut reports = Vec::new();
    while reports.len() < 3 {
        let (s, _) = tokio::time::timeout(LIMIT, stream.next()).await.expect("no status").unwrap().unwrap();
        reports.push(s);
    }
    let during = &reports[1];
    println!("after the flood: {during:?}");
    assert!(during.commands_rejected > 0 && during.commands_rejected == during.commands_received);
    assert!(
        during.real_time_factor > 7.0,
        "the sim slowed to {}x under the flood (asked 10x)",
        during.real_time_factor
    );
    drop(stop);
    node_task.await.unwrap().unwrap();
}
