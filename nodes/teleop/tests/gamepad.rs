//! A person at a gamepad, over loopback DDS: a scripted `sensor_msgs/Joy` publisher plays the
//! pad. Its buttons start, end, start and abort demonstrations on the recorder, and its sticks
//! drive a streaming sim through the teleop node; the bag holds the two demonstrations, with the
//! sticks' actions.

use std::time::Duration;

use wgail_bag::{Dataset, ReadMode};
use wgail_msgs::sensor_msgs::Joy;
use wgail_msgs::MarkDemoRequest;
use wgail_recorder_node::RecorderArgs;
use wgail_ros::{qos, DdsArgs, DdsConfig};
use wgail_sim_node::SimArgs;
use wgail_teleop_node::TeleopArgs;

const DOMAIN: u16 = 155;
const NS: &str = "/pad";
const LIMIT: Duration = Duration::from_secs(20);

/// The sticks at message `k`: three axes the map reads (1, 4 and 3), small enough that the
/// hopper stays up for a while.
fn sticks(k: usize) -> Vec<f32> {
    let t = k as f32 * 0.05;
    vec![0.0, 0.1 * t.sin(), 0.0, -0.05, 0.08 * t.cos(), 0.0]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_gamepad_marks_demonstrations_and_drives_them() {
    let dir = tempfile::tempdir().unwrap();
    let bag_dir = dir.path().join("pad");
    let map = dir.path().join("pad.yaml");
    std::fs::write(
        &map,
        format!(
            "buttons: {{start: 0, end: 1, abort: 2}}\naxes:\n  - {{axis: 1}}\n  - {{axis: 4}}\n  - {{axis: 3, scale: -1.0}}\ncommand_topic: {NS}/command\n"
        ),
    )
    .unwrap();
    let domain = DOMAIN.to_string();
    let dds_words = ["--domain", domain.as_str(), "--loopback"];
    let dds: DdsArgs = wgail_ros::parse_args(dds_words).unwrap();
    let words = |node: &[&str]| -> Vec<String> { node.iter().chain(&dds_words).map(|w| w.to_string()).collect() };
    let sim: SimArgs =
        wgail_ros::parse_args(words(&["--task", "Hopper-v5", "--namespace", NS, "--real-time-factor", "2"])).unwrap();
    let bag_words = ["--output", bag_dir.to_str().unwrap(), "--namespace", NS, "--flush-interval", "0.2"];
    let recorder: RecorderArgs = wgail_ros::parse_args(words(&bag_words)).unwrap();
    let pad = ["--map", map.to_str().unwrap(), "--namespace", NS, "--operator", "alice", "--confidence", "0.7"];
    let teleop: TeleopArgs = wgail_ros::parse_args(words(&pad)).unwrap();
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    let sim_task = tokio::spawn(wgail_sim_node::run(sim, sim_stopped));
    let (stop_recorder, recorder_stopped) = wgail_ros::shutdown_trigger();
    let recorder_task = tokio::spawn(wgail_recorder_node::run(recorder, recorder_stopped));
    let (stop_teleop, teleop_stopped) = wgail_ros::shutdown_trigger();
    let teleop_task = tokio::spawn(wgail_teleop_node::run(teleop, teleop_stopped));

    let context = DdsConfig::loopback(DOMAIN).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/pad_test", "joy_node").unwrap();
    let joy = wgail_ros::publisher::<Joy>(&mut node, "/joy", &qos::reliable_stream(10)).unwrap();
    assert!(wgail_ros::matched_within(LIMIT, || joy.wait_for_subscription(&node)).await, "no teleop node reads /joy");
    // A malformed message first: too few buttons. It changes nothing.
    joy.async_publish(Joy { axes: sticks(0), buttons: vec![1], ..Default::default() }).await.unwrap();
    // 100 Hz: A at 0.3 s, B at 1.5 s, A at 2 s, X at 3 s, each held a tenth of a second.
    let pressed = |k: usize, at: usize| (at..at + 10).contains(&k);
    let mut sent = Vec::new();
    for k in 0..350 {
        let buttons = vec![
            i32::from(pressed(k, 30) || pressed(k, 200)),
            i32::from(pressed(k, 150)),
            i32::from(pressed(k, 300)),
            0,
        ];
        let axes = sticks(k);
        sent.push([f64::from(axes[1]), f64::from(axes[4]), -f64::from(axes[3])]);
        joy.async_publish(Joy { axes, buttons, ..Default::default() }).await.unwrap();
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    // The recorder answers marks in order: once the pad's abort is in, nothing is open to end.
    tokio::time::sleep(Duration::from_secs(1)).await;
    let end = MarkDemoRequest { kind: MarkDemoRequest::END, ..Default::default() };
    let refused = wgail_streaming::mark_demo(&dds, NS, end, LIMIT).await.unwrap_err();
    assert_eq!(refused.to_string(), "no demonstration is open to end");

    let _ = stop_teleop.send(());
    teleop_task.await.unwrap().unwrap();
    let _ = stop_recorder.send(());
    recorder_task.await.unwrap().unwrap();
    let _ = stop_sim.send(());
    sim_task.await.unwrap().unwrap();

    let dataset = Dataset::read(&[bag_dir], ReadMode::Strict).unwrap();
    let demos = &dataset.demonstrations;
    assert_eq!(demos.len(), 2, "{:?}", demos.iter().map(|d| &d.demo_id).collect::<Vec<_>>());
    // The dataset orders demonstrations by id: one ended, one aborted.
    let ended = demos.iter().filter(|d| d.is_complete()).count();
    let aborted = demos.iter().filter(|d| d.aborted).count();
    assert_eq!((ended, aborted), (1, 1), "one ended and one aborted");
    for demo in demos {
        assert!(demo.demo_id.starts_with("alice-") && demo.operator_name == "alice" && demo.confidence == Some(0.7));
        assert!(demo.len() > 10, "{}: {} pairs", demo.demo_id, demo.len());
        for action in demo.actions.chunks(3) {
            assert!(
                sent.iter().any(|s| s.iter().zip(action).all(|(a, b)| a == b)),
                "{}: action {action:?} is not one the sticks made",
                demo.demo_id
            );
        }
    }
}
