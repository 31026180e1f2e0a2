//! The recorder on loopback DDS, recording a streaming sim node driven by a scripted client:
//! the bag reads back into demonstrations, and rosbags reads every message of it.

use std::time::Duration;

use serde_json::Value;
use wgail_bag::{Dataset, ReadMode};
use wgail_envs::Task;
use wgail_msgs::std_msgs::Float64MultiArray;
use wgail_msgs::{EpisodeEvent, RecorderStatus, Reset, ResetRequest};
use wgail_recorder_node::RecorderArgs;
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsArgs, DdsConfig};
use wgail_sim_node::{Mode, SimArgs};
use wgail_tests::python_peer;

const DOMAIN: u16 = 76;
const NS: &str = "/rec_sim";
const LIMIT: Duration = Duration::from_secs(30);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recorded_demonstration_reads_back_and_rosbags_reads_the_bag() {
    let dir = tempfile::tempdir().unwrap();
    let bag_dir = dir.path().join("demo");
    let dds = DdsArgs::loopback(DOMAIN);
    let sim = SimArgs {
        task: Task::InvertedPendulum,
        mode: Mode::Streaming,
        namespace: NS.into(),
        num_envs: 1,
        threads: None,
        real_time_factor: 10.0,
        command_timeout: 0.5,
        auto_reset: false,
        controller: "effort_controller".into(),
        seed: 0,
        dds: dds.clone(),
    };
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    let sim_task = tokio::spawn(wgail_sim_node::run(sim, sim_stopped));

    let context = DdsConfig::loopback(DOMAIN).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/rec_test", "operator").unwrap();
    let events = wgail_ros::publisher::<EpisodeEvent>(
        &mut node,
        &topics::under(NS, leaf::EPISODE_EVENTS),
        &qos::reliable_stream(100),
    )
    .unwrap();
    let commands = wgail_ros::publisher::<Float64MultiArray>(
        &mut node,
        &topics::under(NS, leaf::COMMAND),
        &qos::reliable_stream(10),
    )
    .unwrap();
    let reset = wgail_ros::client::<Reset>(&mut node, &topics::under(NS, leaf::RESET)).unwrap();
    let status =
        wgail_ros::subscription::<RecorderStatus>(&mut node, topics::RECORDER_STATUS, &qos::reliable_stream(10))
            .unwrap();

    let recorder = RecorderArgs {
        output: bag_dir.clone(),
        namespace: NS.into(),
        topics: vec![],
        max_bag_size: None,
        max_bag_duration: None,
        flush_interval: 0.2,
        discovery_timeout: 3.0,
        queue_capacity: 10_000,
        dds,
    };
    let (stop_recorder, recorder_stopped) = wgail_ros::shutdown_trigger();
    let recorder_task = tokio::spawn(wgail_recorder_node::run(recorder, recorder_stopped));
    // Let the recorder discover the publishers and match their QoS.
    tokio::time::sleep(Duration::from_secs(4)).await;

    assert!(
        wgail_ros::matched_within(LIMIT, || reset.wait_for_service(&node)).await,
        "the sim's reset service never appeared"
    );
    let demo_id = "steady-0000abcd";
    let start = EpisodeEvent {
        kind: EpisodeEvent::START,
        demo_id: demo_id.into(),
        operator_name: "steady".into(),
        has_confidence: true,
        confidence: 0.9,
        ..Default::default()
    };
    events.async_publish(start.clone()).await.unwrap();
    let reply = reset
        .async_call_service(ResetRequest { seeds: vec![1], demo_ids: vec![demo_id.into()], ..Default::default() })
        .await
        .unwrap();
    assert!(reply.success);
    for _ in 0..50 {
        commands.async_publish(Float64MultiArray::from_vec(vec![0.0])).await.unwrap();
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    events.async_publish(EpisodeEvent { kind: EpisodeEvent::END, ..start }).await.unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    // The status topic shows the recording's progress, drops included.
    let progress = loop {
        let (s, _) = tokio::time::timeout(LIMIT, status.async_take()).await.expect("no recorder status").unwrap();
        if s.messages_written > 50 {
            break s;
        }
    };
    assert_eq!((progress.topics, progress.messages_dropped), (6, 0), "{progress:?}");
    assert!(progress.bag.ends_with("demo"));

    let _ = stop_recorder.send(());
    let summary = recorder_task.await.unwrap().unwrap();
    let _ = stop_sim.send(());
    sim_task.await.unwrap().unwrap();
    assert_eq!(summary.dropped, 0);
    assert!(summary.written > 50, "{summary:?}");

    let dataset = Dataset::read(std::slice::from_ref(&bag_dir), ReadMode::Strict).unwrap();
    let demo =
        dataset.demonstrations.iter().find(|d| d.demo_id == demo_id).expect("the demonstration was not recorded");
    assert_eq!((demo.operator_name.as_str(), demo.confidence, demo.aborted), ("steady", Some(0.9), false));
    assert!(demo.len() > 10, "only {} pairs", demo.len());
    assert_eq!(demo.steps, (0..demo.len() as u64).collect::<Vec<_>>(), "pairs are missing or out of order");
    assert_eq!(dataset.observation_dim, 4);

    let output = python_peer("decode_with_foreign_readers.py").arg("rosbags").arg(&bag_dir).output().unwrap();
    assert!(output.status.success(), "rosbags failed:\n{}", String::from_utf8_lossy(&output.stderr));
    let rows: Vec<Value> = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(rows.len() as u64, summary.written, "rosbags read a different number of messages");
    assert!(rows
        .iter()
        .any(|r| r["topic"] == format!("{NS}/env_spec") && r["message"]["task"] == "InvertedPendulum-v5"));

    // mcap-ros2-support (on Python mcap) decodes every message of every file, with the values
    // the dataset read: the demonstration's step records, in order.
    let mut decoded = Vec::new();
    for file in wgail_bag::Bag::open(&bag_dir).unwrap().files {
        let output = python_peer("decode_with_foreign_readers.py").arg("mcap").arg(&file).output().unwrap();
        assert!(output.status.success(), "mcap-ros2-support failed:\n{}", String::from_utf8_lossy(&output.stderr));
        decoded.extend(serde_json::from_slice::<Vec<Value>>(&output.stdout).unwrap());
    }
    assert_eq!(decoded.len() as u64, summary.written);
    let observations: Vec<Vec<f64>> = decoded
        .iter()
        .filter(|r| r["topic"] == format!("{NS}/step_record") && r["message"]["demo_id"] == demo_id)
        .map(|r| r["message"]["observation"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect())
        .collect();
    assert_eq!(
        observations.concat(),
        demo.observations,
        "mcap-ros2-support decoded other values than the dataset holds"
    );
}
