//! The recorder binary under signals: SIGTERM finishes the bag and exits 0; after SIGKILL,
//! `wgail bag recover` rewrites every flushed message into a bag that all three readers read;
//! after SIGSTOP and SIGCONT it finishes the bag and exits 1, saying why.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use ros2_client::Publisher;
use serde_json::Value;
use wgail_bag::{recover, Bag, Dataset, ReadMode};
use wgail_msgs::StepRecord;
use wgail_ros::{qos, DdsConfig};
use wgail_tests::python_peer;

fn spawn_recorder(output: &Path, domain: u16, namespace: &str, stderr: Stdio) -> Child {
    Command::new(env!("CARGO_BIN_EXE_wgail-recorder"))
        .args([
            "--output",
            output.to_str().unwrap(),
            "--namespace",
            namespace,
            "--domain",
            &domain.to_string(),
            "--loopback",
        ])
        .args(["--flush-interval", "0.2", "--discovery-timeout", "3"])
        .stdout(Stdio::piped())
        .stderr(stderr)
        .spawn()
        .expect("start wgail-recorder")
}

/// Publishes step records of one demonstration for `seconds`, at most 2,000 of them.
async fn publish_records(publisher: &Publisher<StepRecord>, seconds: f64) -> u64 {
    let started = Instant::now();
    let mut step = 0;
    while started.elapsed().as_secs_f64() < seconds && step < 2000 {
        let record = StepRecord {
            demo_id: "op-00000001".into(),
            step,
            observation: vec![step as f64; 4],
            action_applied: vec![0.5],
            ..Default::default()
        };
        publisher.async_publish(record).await.unwrap();
        step += 1;
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    step
}

fn wait_exit(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            panic!("the recorder did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A publisher of step records under `ns`, and a recorder into `bag_dir` that has subscribed
/// to it.
struct Recording {
    _node: ros2_client::Node,
    publisher: Publisher<StepRecord>,
    recorder: Child,
}

async fn start_recording(bag_dir: &Path, domain: u16, ns: &str, stderr: Stdio) -> Recording {
    let context = DdsConfig::loopback(domain).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, &format!("{ns}_test"), "publisher").unwrap();
    let publisher =
        wgail_ros::publisher::<StepRecord>(&mut node, &format!("{ns}/step_record"), &qos::reliable_stream(1000))
            .unwrap();
    let recorder = spawn_recorder(bag_dir, domain, ns, stderr);
    assert!(
        wgail_ros::matched_within(Duration::from_secs(30), || publisher.wait_for_subscription(&node)).await,
        "the recorder never subscribed"
    );
    Recording { _node: node, publisher, recorder }
}

fn signal(child: &Child, name: &str) {
    assert!(Command::new("kill").args([name, &child.id().to_string()]).status().unwrap().success());
}

/// The finished bag at `bag_dir` holds the `sent` records, and they read as pairs.
fn assert_bag_holds(bag_dir: &Path, sent: u64, recorder_said: &str) {
    let bag = Bag::open(bag_dir).expect("metadata.yaml written");
    assert_eq!(bag.info.unwrap().message_count, sent, "{recorder_said}");
    let dataset = Dataset::read(&[bag_dir.to_path_buf()], ReadMode::Strict).unwrap();
    assert_eq!(dataset.pairs() as u64, sent);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_finishes_the_bag_and_exits_zero() {
    let (domain, ns) = (77, "/sigterm");
    let dir = tempfile::tempdir().unwrap();
    let bag_dir = dir.path().join("bag");
    let Recording { _node, publisher, mut recorder } = start_recording(&bag_dir, domain, ns, Stdio::null()).await;
    let sent = publish_records(&publisher, 1.0).await;
    tokio::time::sleep(Duration::from_millis(500)).await;

    signal(&recorder, "-TERM");
    let status = wait_exit(&mut recorder, Duration::from_secs(20));
    assert!(status.success(), "exit status {status}");
    let summary = std::io::read_to_string(recorder.stdout.take().unwrap()).unwrap();
    assert!(summary.contains("0 dropped"), "{summary}");

    assert_bag_holds(&bag_dir, sent, &summary);
}

/// Stopped and continued (Ctrl-Z, then fg), the recorder's DDS participant ends its threads
/// (`wgail_ros::ParticipantWatch`): the recorder finishes the bag with every message it had and
/// exits 1 with an error that says what happened.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn after_sigstop_and_sigcont_the_bag_is_finished_and_the_error_says_why() {
    let (domain, ns) = (207, "/sigstop");
    let dir = tempfile::tempdir().unwrap();
    let bag_dir = dir.path().join("bag");
    let Recording { _node, publisher, mut recorder } = start_recording(&bag_dir, domain, ns, Stdio::piped()).await;
    let sent = publish_records(&publisher, 1.0).await;
    tokio::time::sleep(Duration::from_millis(500)).await;

    signal(&recorder, "-STOP");
    tokio::time::sleep(Duration::from_millis(300)).await;
    signal(&recorder, "-CONT");
    let status = wait_exit(&mut recorder, Duration::from_secs(20));
    assert_eq!(status.code(), Some(1), "exit status {status}");
    let stderr = std::io::read_to_string(recorder.stderr.take().unwrap()).unwrap();
    assert!(stderr.contains("has stopped") && stderr.contains("SIGSTOP"), "{stderr}");
    assert!(stderr.contains("was finished"), "{stderr}");

    assert_bag_holds(&bag_dir, sent, &stderr);
}

/// SIGKILL while messages are still arriving: every message delivered more than a flush interval
/// (plus a margin) before the kill is recovered, and the recovered bag reads in all three readers.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn after_sigkill_mid_recording_every_flushed_message_is_recovered() {
    let (domain, ns) = (78, "/sigkill");
    let dir = tempfile::tempdir().unwrap();
    let crashed = dir.path().join("crashed");
    let context = DdsConfig::loopback(domain).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/sigkill_test", "publisher").unwrap();
    let publisher =
        wgail_ros::publisher::<StepRecord>(&mut node, &format!("{ns}/step_record"), &qos::reliable_stream(1000))
            .unwrap();
    let mut recorder = spawn_recorder(&crashed, domain, ns, Stdio::null());
    assert!(
        wgail_ros::matched_within(Duration::from_secs(30), || publisher.wait_for_subscription(&node)).await,
        "the recorder never subscribed"
    );

    // Publish for 1.5 s, and kill the recorder at 1.0 s, in the middle of the stream.
    let publishing = tokio::spawn(async move {
        let started = Instant::now();
        let mut sent_at = Vec::new();
        let mut step = 0u64;
        while started.elapsed().as_secs_f64() < 1.5 && step < 2000 {
            let record = StepRecord {
                demo_id: "op-00000001".into(),
                step,
                observation: vec![step as f64; 4],
                action_applied: vec![0.5],
                ..Default::default()
            };
            let _ = publisher.async_publish(record).await;
            sent_at.push(started.elapsed());
            step += 1;
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
        sent_at
    });
    tokio::time::sleep(Duration::from_millis(1000)).await;
    recorder.kill().unwrap();
    let killed_at = Duration::from_millis(1000);
    let _ = recorder.wait();
    let sent_at = publishing.await.unwrap();
    assert!(!crashed.join("metadata.yaml").exists(), "a killed recorder cannot have finished the bag");
    let err = Bag::open(&crashed).unwrap_err();
    assert!(matches!(err, wgail_bag::BagError::UnfinishedRecording { .. }), "{err}");
    assert!(err.to_string().contains("wgail bag recover"), "{err}");

    let recovered = dir.path().join("recovered");
    let summary = recover(&crashed, &recovered).unwrap();
    let dataset = Dataset::read(std::slice::from_ref(&recovered), ReadMode::Strict).unwrap();
    let steps = &dataset.demonstrations[0].steps;
    assert_eq!(steps.len() as u64, summary.messages);
    // Flushed every 0.2 s: whatever was sent 0.5 s before the kill was on disk.
    let surely_flushed = sent_at.iter().filter(|t| **t + Duration::from_millis(500) < killed_at).count() as u64;
    assert!(surely_flushed > 100, "too few messages before the kill: {surely_flushed}");
    assert!(steps.len() as u64 >= surely_flushed, "recovered {} of the {surely_flushed} flushed messages", steps.len());
    assert_eq!(*steps, (0..steps.len() as u64).collect::<Vec<_>>(), "a gap in what was recovered");
    assert!((steps.len()) < sent_at.len(), "the kill should have cut the stream");

    let output = python_peer("decode_with_foreign_readers.py").arg("rosbags").arg(&recovered).output().unwrap();
    assert!(output.status.success(), "rosbags: {}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(serde_json::from_slice::<Vec<Value>>(&output.stdout).unwrap().len() as u64, summary.messages);
    let file = Bag::open(&recovered).unwrap().files[0].clone();
    let output = python_peer("decode_with_foreign_readers.py").arg("mcap").arg(&file).output().unwrap();
    assert!(output.status.success(), "mcap-ros2-support: {}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(serde_json::from_slice::<Vec<Value>>(&output.stdout).unwrap().len() as u64, summary.messages);
}
