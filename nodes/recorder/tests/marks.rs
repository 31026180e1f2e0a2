//! A person's marks over loopback DDS, as `wgail demo` makes them: the recorder starts, ends and
//! aborts demonstrations on a streaming sim, refuses what makes no sense, and the bag segments
//! them as it segments a scripted operator's.

use std::time::Duration;

use wgail_bag::{Dataset, ReadMode};
use wgail_msgs::std_msgs::Float64MultiArray;
use wgail_msgs::MarkDemoRequest;
use wgail_recorder_node::RecorderArgs;
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsArgs, DdsConfig};
use wgail_sim_node::SimArgs;
use wgail_streaming::mark_demo;

const DOMAIN: u16 = 153;
const NS: &str = "/marks";
const WAIT: Duration = Duration::from_secs(10);

fn mark(kind: u8, operator: &str, note: &str) -> MarkDemoRequest {
    MarkDemoRequest {
        kind,
        operator_name: operator.into(),
        has_confidence: !operator.is_empty(),
        confidence: 0.8,
        note: note.into(),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_persons_marks_become_demonstrations_in_the_bag() {
    let dir = tempfile::tempdir().unwrap();
    let bag_dir = dir.path().join("person");
    let domain = DOMAIN.to_string();
    let dds_words = ["--domain", domain.as_str(), "--loopback"];
    let dds: DdsArgs = wgail_ros::parse_args(dds_words).unwrap();
    let words = |node: &[&str]| -> Vec<String> { node.iter().chain(&dds_words).map(|w| w.to_string()).collect() };
    let sim: SimArgs =
        wgail_ros::parse_args(words(&["--task", "Hopper-v5", "--namespace", NS, "--real-time-factor", "2"])).unwrap();
    let (stop_sim, sim_stopped) = wgail_ros::shutdown_trigger();
    let sim_task = tokio::spawn(wgail_sim_node::run(sim, sim_stopped));

    // Nobody records yet: the mark is refused, plainly.
    let nobody = mark_demo(&dds, NS, mark(MarkDemoRequest::START, "alice", ""), Duration::from_secs(1)).await;
    let nobody = nobody.unwrap_err().to_string();
    assert!(nobody.starts_with("no recorder answers /marks/mark_demo within 1 s"), "{nobody}");

    let bag_words = ["--output", bag_dir.to_str().unwrap(), "--namespace", NS, "--flush-interval", "0.2"];
    let recorder: RecorderArgs = wgail_ros::parse_args(words(&bag_words)).unwrap();
    let (stop_recorder, recorder_stopped) = wgail_ros::shutdown_trigger();
    let recorder_task = tokio::spawn(wgail_recorder_node::run(recorder, recorder_stopped));

    // The person's hands: a small command every 10 ms.
    let context = DdsConfig::loopback(DOMAIN).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/marks_test", "hands").unwrap();
    let commands = wgail_ros::publisher::<Float64MultiArray>(
        &mut node,
        &topics::under(NS, leaf::COMMAND),
        &qos::reliable_stream(10),
    )
    .unwrap();
    let hands = tokio::spawn(async move {
        for k in 0..3000 {
            let value = 0.1 * ((k as f64) * 0.05).sin();
            let _ = commands.async_publish(Float64MultiArray::from_vec(vec![value; 3])).await;
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    });

    let refused = mark_demo(&dds, NS, mark(MarkDemoRequest::END, "", ""), WAIT).await.unwrap_err();
    assert_eq!(refused.to_string(), "no demonstration is open to end");
    let alice = mark_demo(&dds, NS, mark(MarkDemoRequest::START, "alice", ""), WAIT).await.unwrap().demo_id;
    assert!(alice.starts_with("alice-") && alice.len() == "alice-".len() + 8, "{alice}");
    tokio::time::sleep(Duration::from_millis(500)).await;
    let busy = mark_demo(&dds, NS, mark(MarkDemoRequest::START, "bob", ""), WAIT).await.unwrap_err();
    assert_eq!(busy.to_string(), format!("demonstration {alice} is open: end or abort it first"));
    let ended = mark_demo(&dds, NS, mark(MarkDemoRequest::END, "", ""), WAIT).await.unwrap();
    assert_eq!(ended.demo_id, alice);
    let bob = mark_demo(&dds, NS, mark(MarkDemoRequest::START, "bob", ""), WAIT).await.unwrap().demo_id;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let aborted = mark_demo(&dds, NS, mark(MarkDemoRequest::ABORT, "", "dropped the cup"), WAIT).await.unwrap();
    assert_eq!(aborted.demo_id, bob);

    hands.abort();
    let _ = stop_recorder.send(());
    recorder_task.await.unwrap().unwrap();
    let _ = stop_sim.send(());
    sim_task.await.unwrap().unwrap();

    let dataset = Dataset::read(&[bag_dir], ReadMode::Strict).unwrap();
    let find = |id: &str| dataset.demonstrations.iter().find(|d| d.demo_id == id).unwrap_or_else(|| panic!("no {id}"));
    let (a, b) = (find(&alice), find(&bob));
    assert!(a.is_complete() && a.operator_name == "alice" && a.confidence == Some(0.8), "{:?}", a.operator_name);
    assert!(b.aborted && !b.is_complete() && b.operator_name == "bob");
    for demo in [a, b] {
        assert!(demo.len() > 10, "{}: {} pairs", demo.demo_id, demo.len());
        assert!(demo.steps.iter().enumerate().all(|(k, &s)| s == k as u64), "{}: whole from step 0", demo.demo_id);
    }
}
