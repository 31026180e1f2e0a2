//! Recording throughput. Offline: wgail-bag's writer beside the Python mcap writer, writing the
//! same JointState-sized messages. Live: the recorder binary on loopback DDS, recording
//! JointState, observation and command topics at 1 kHz each, with its CPU use and bag size.
//!
//!   cargo bench -p wgail-recorder-node --bench recording -- [--seconds S]

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use wgail_bag::qos::{Durability, History, Reliability};
use wgail_bag::{BagWriter, QosProfile, SplitPolicy, Stamps};
use wgail_msgs::sensor_msgs::JointState;
use wgail_msgs::std_msgs::{Float64MultiArray, Header};
use wgail_msgs::{cdr, definitions, Observation};
use wgail_ros::{qos, DdsConfig};

fn joint_state() -> JointState {
    let names = ["bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot", "rootx", "rootz", "rooty"];
    JointState {
        header: Header { frame_id: "base".into(), ..Default::default() },
        name: names.iter().map(|n| n.to_string()).collect(),
        position: (0..9).map(|i| i as f64 * 0.1).collect(),
        velocity: (0..9).map(|i| i as f64 * -0.2).collect(),
        effort: (0..9).map(|i| i as f64 * 0.3).collect(),
    }
}

fn offline(count: u64) {
    let dir = tempfile::tempdir().unwrap();
    let payload = cdr::encode(&joint_state()).unwrap();
    let qos = [QosProfile::new(Reliability::Reliable, Durability::Volatile, History::KeepLast, 10)];
    let started = Instant::now();
    let mut bag = BagWriter::create(dir.path().join("bench"), SplitPolicy::default()).unwrap();
    let topic = bag.add_topic::<JointState>("/joint_states", &qos).unwrap();
    for i in 0..count {
        bag.write_serialized(topic, Stamps { log_time: i * 1000, publish_time: i * 1000 }, &payload).unwrap();
    }
    bag.finish().unwrap();
    let rust_s = started.elapsed().as_secs_f64();

    let schema = dir.path().join("schema.msg");
    std::fs::write(&schema, definitions::schema_text("sensor_msgs/msg/JointState").unwrap()).unwrap();
    let hex: String = payload.iter().map(|b| format!("{b:02x}")).collect();
    let output = wgail_tests::python_peer("mcap_writer_throughput.py")
        .arg(dir.path().join("python.mcap"))
        .arg(count.to_string())
        .arg(hex)
        .arg(&schema)
        .output()
        .unwrap();
    let python: serde_json::Value = serde_json::from_slice(&output.stdout).expect("python benchmark output");
    let rust_rate = count as f64 / rust_s;
    println!(
        "| offline, {} B JointState | wgail-bag (Rust) | {rust_rate:.0} msg/s | {:.1} MB/s |",
        payload.len(),
        rust_rate * payload.len() as f64 / 1e6
    );
    println!(
        "| offline, {} B JointState | Python mcap 1.6.0 | {:.0} msg/s | {:.1} MB/s |",
        payload.len(),
        python["messages_per_s"].as_f64().unwrap(),
        python["mb_per_s"].as_f64().unwrap()
    );
}

fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let fields: Vec<&str> = stat.rsplit(") ").next().unwrap_or("").split_whitespace().collect();
    let ticks: f64 = fields.get(11).and_then(|u| u.parse::<f64>().ok()).unwrap_or(0.0)
        + fields.get(12).and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
    ticks / 100.0
}

async fn live(seconds: f64) {
    let domain = 91;
    let dir = tempfile::tempdir().unwrap();
    let bag_dir = dir.path().join("live");
    let context = DdsConfig::loopback(domain).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/bench", "load").unwrap();
    let joints =
        wgail_ros::publisher::<JointState>(&mut node, "/bench/joint_states", &qos::reliable_stream(100)).unwrap();
    let observations =
        wgail_ros::publisher::<Observation>(&mut node, "/bench/observation", &qos::reliable_stream(100)).unwrap();
    let commands =
        wgail_ros::publisher::<Float64MultiArray>(&mut node, "/bench/command", &qos::reliable_stream(100)).unwrap();
    let recorder = Command::new(env!("CARGO_BIN_EXE_wgail-recorder"))
        .args([
            "--output",
            bag_dir.to_str().unwrap(),
            "--namespace",
            "/bench",
            "--domain",
            &domain.to_string(),
            "--loopback",
        ])
        .args(["--discovery-timeout", "3"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    joints.wait_for_subscription(&node).await;
    observations.wait_for_subscription(&node).await;
    commands.wait_for_subscription(&node).await;
    tokio::time::sleep(Duration::from_millis(500)).await;

    let cpu_before = cpu_seconds(recorder.id());
    let mut ticks = tokio::time::interval(Duration::from_millis(1));
    let (started, mut sent) = (Instant::now(), 0u64);
    let observation = Observation { values: vec![0.5; 17], ..Default::default() };
    let command = Float64MultiArray::from_vec(vec![0.1; 6]);
    let joint_state = joint_state();
    while started.elapsed().as_secs_f64() < seconds {
        ticks.tick().await;
        joints.async_publish(joint_state.clone()).await.unwrap();
        observations.async_publish(observation.clone()).await.unwrap();
        commands.async_publish(command.clone()).await.unwrap();
        sent += 3;
    }
    let elapsed = started.elapsed().as_secs_f64();
    tokio::time::sleep(Duration::from_millis(500)).await;
    let cpu = cpu_seconds(recorder.id()) - cpu_before;
    Command::new("kill").args(["-TERM", &recorder.id().to_string()]).status().unwrap();
    let output = recorder.wait_with_output().unwrap();
    let summary = String::from_utf8_lossy(&output.stdout);
    let bytes: u64 = std::fs::read_dir(&bag_dir).unwrap().map(|e| e.unwrap().metadata().unwrap().len()).sum();
    println!(
        "| live, 3 topics, {:.0} msg/s offered for {elapsed:.0} s | recorder over loopback DDS | {} | CPU {:.0}% of one core, {:.2} GB per hour |",
        sent as f64 / elapsed,
        summary.trim(),
        cpu / elapsed * 100.0,
        bytes as f64 / elapsed * 3600.0 / 1e9
    );
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds = args.iter().position(|a| a == "--seconds").map_or(10.0, |i| args[i + 1].parse().unwrap());
    println!("| load | writer | throughput | notes |");
    println!("|---|---|---|---|");
    offline(200_000);
    live(seconds).await;
}
