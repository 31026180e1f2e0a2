//! The streaming interface's conformance checks (`msgs/README.md`, "Streaming mode"), run
//! against anything that serves it: the sim node's streaming mode, and a robot bridge in front
//! of the ros2_control stand-in. Each check drives the subject over loopback DDS as any client
//! would, bad input included.

use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::{Context, Node, Publisher, Subscription};
use wgail_msgs::std_msgs::Float64MultiArray;
use wgail_msgs::{EnvSpec, Reset, ResetRequest, SimStatus, StepRecord};
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsConfig};

const LIMIT: Duration = Duration::from_secs(30);

/// What serves the streaming interface, and what it should say of itself.
#[derive(Debug, Clone)]
pub struct Subject {
    pub domain: u16,
    pub namespace: String,
    pub task: &'static str,
    pub observation_dim: usize,
    pub action_dim: usize,
    pub control_period_s: f64,
    /// The real-time factor it was asked to run at.
    pub real_time_factor: f64,
}

impl Subject {
    fn name(&self, leaf: &str) -> String {
        topics::under(&self.namespace, leaf)
    }

    fn client(&self) -> (Context, Node) {
        let context = DdsConfig::loopback(self.domain).context().unwrap();
        let node = wgail_ros::spinning_node(&context, "/conformance", "client").unwrap();
        (context, node)
    }

    /// A subscription to the subject's status, and a command publisher it has matched.
    async fn status_and_commands(&self, node: &mut Node) -> (Subscription<SimStatus>, Publisher<Float64MultiArray>) {
        let status =
            wgail_ros::subscription::<SimStatus>(node, &self.name(leaf::STATUS), &qos::reliable_stream(10)).unwrap();
        let commands =
            wgail_ros::publisher::<Float64MultiArray>(node, &self.name(leaf::COMMAND), &qos::reliable_stream(10))
                .unwrap();
        assert!(
            wgail_ros::matched_within(LIMIT, || commands.wait_for_subscription(node)).await,
            "nothing subscribed to the commands"
        );
        (status, commands)
    }
}

/// Its env spec; a reset with a seed and a demo id; a valid command, one of the wrong length,
/// a NaN one and one out of bounds, which must show up clipped; the bad ones counted on the
/// status; and the real-time factor it keeps.
pub async fn takes_commands_and_counts_bad_ones(subject: &Subject) {
    let (_context, mut node) = subject.client();
    let spec = wgail_ros::subscription::<EnvSpec>(&mut node, &subject.name(leaf::ENV_SPEC), &qos::latched()).unwrap();
    let records =
        wgail_ros::subscription::<StepRecord>(&mut node, &subject.name(leaf::STEP_RECORD), &qos::reliable_stream(1000))
            .unwrap();
    let reset = wgail_ros::client::<Reset>(&mut node, &subject.name(leaf::RESET)).unwrap();

    let (spec, _) = tokio::time::timeout(LIMIT, spec.async_take()).await.expect("no env spec").unwrap();
    assert_eq!((spec.task.as_str(), spec.mode.as_str(), spec.num_envs), (subject.task, "streaming", 1));
    assert_eq!((spec.observation_names.len(), spec.action_names.len()), (subject.observation_dim, subject.action_dim));
    assert!((spec.control_period_s - subject.control_period_s).abs() < 1e-12, "{}", spec.control_period_s);
    assert!(spec.action_low.iter().chain(&spec.action_high).all(|b| b.abs() == 1.0), "the checks assume bounds of ±1");

    assert!(wgail_ros::matched_within(LIMIT, || reset.wait_for_service(&node)).await, "reset service never appeared");
    let request = ResetRequest { seeds: vec![1], demo_ids: vec!["tester-0000beef".into()], ..Default::default() };
    let response =
        tokio::time::timeout(LIMIT, reset.async_call_service(request)).await.expect("no reset answer").unwrap();
    assert!(response.success, "{}", response.message);
    assert_eq!(response.observations.len(), subject.observation_dim);

    let (status, commands) = subject.status_and_commands(&mut node).await;
    let dim = subject.action_dim;
    let mut out_of_bounds = vec![0.0_f64; dim];
    (out_of_bounds[0], out_of_bounds[dim - 1]) = (2.0, -3.0);
    let clipped_expected: Vec<f64> = out_of_bounds.iter().map(|a| a.clamp(-1.0, 1.0)).collect();
    for data in [vec![0.1; dim], vec![0.0; dim + 2], vec![f64::NAN; dim], out_of_bounds.clone()] {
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
    assert_eq!(clipped.action_applied, clipped_expected);
    assert_eq!(clipped.observation.len(), subject.observation_dim);

    let mut status_stream = Box::pin(status.async_stream());
    let counted = loop {
        let (s, _) = tokio::time::timeout(LIMIT, status_stream.next()).await.expect("no status").unwrap().unwrap();
        if s.commands_received >= 4 && s.real_time_factor > 0.0 {
            break s;
        }
    };
    assert_eq!((counted.commands_rejected, counted.commands_clipped), (2, 1), "{counted:?}");
    assert!(counted.steps > 0 && counted.mode == "streaming");
    let least = subject.real_time_factor / 4.0;
    assert!(
        counted.real_time_factor > least,
        "ran at {}x, asked for {}x",
        counted.real_time_factor,
        subject.real_time_factor
    );
}

/// A bounded flood of bad commands (2,000 NaN commands, sent as fast as DDS takes them, for 10 s
/// at most) does not slow the subject: it keeps 70% of the real-time factor it had just before,
/// on the same machine under the same load, and counts what it rejects.
pub async fn a_flood_of_bad_commands_does_not_stall_it(subject: &Subject) {
    let (_context, mut node) = subject.client();
    let (status, commands) = subject.status_and_commands(&mut node).await;
    let mut stream = Box::pin(status.async_stream());
    let mut next_status =
        async || tokio::time::timeout(LIMIT, stream.next()).await.expect("no status").unwrap().unwrap().0;
    // The rate before: the second status that measured one (the first may span the start).
    let mut measured = 0;
    let before = loop {
        let s = next_status().await;
        measured += u32::from(s.real_time_factor > 0.0);
        if measured == 2 {
            break s;
        }
    };
    let flood_started = Instant::now();
    for _ in 0..2000 {
        let _ = commands.async_publish(Float64MultiArray::from_vec(vec![f64::NAN; subject.action_dim])).await;
        if flood_started.elapsed() > Duration::from_secs(10) {
            break;
        }
    }
    // The first status published wholly after the flood shows the rate kept meanwhile.
    next_status().await;
    let during = next_status().await;
    println!("before the flood: {before:?}\nafter the flood: {during:?}");
    assert!(during.commands_rejected > 0 && during.commands_rejected == during.commands_received, "{during:?}");
    assert!(
        during.real_time_factor > 0.7 * before.real_time_factor,
        "slowed from {}x to {}x under the flood (asked {}x)",
        before.real_time_factor,
        during.real_time_factor,
        subject.real_time_factor
    );
}
