//! Interop with a foreign ROS 2 middleware: Eclipse Cyclone DDS (PyPI `cyclonedds`), the
//! default middleware of several ROS 2 distributions. All traffic stays on loopback.

use std::time::Duration;

use ros2_client::{Context, Node};
use wgail_msgs::builtin_interfaces::Time;
use wgail_msgs::sensor_msgs::JointState;
use wgail_msgs::std_msgs::Header;
use wgail_msgs::{DemoWeight, DemoWeights};
use wgail_ros::{qos, topics, DdsConfig};
use wgail_tests::{cyclone_peer, BoundedChild};

/// Distinct per test: tests run in parallel.
const WEIGHTS_DOMAIN: u16 = 61;
const JOINT_STATE_DOMAIN: u16 = 62;

fn spinning_node(context: &Context, name: &str) -> Node {
    wgail_ros::spinning_node(context, "/wgail_tests", name).unwrap()
}

fn demo_weights(iteration: u64) -> DemoWeights {
    DemoWeights {
        header: Header { stamp: Time { sec: 1_765_000_000, nanosec: 987_654_321 }, frame_id: "wgail".into() },
        iteration,
        env_steps: u64::MAX - 7, // beyond 2^53, to catch a lossy path
        beta: 1.0,
        demos: vec![
            DemoWeight {
                demo_id: "ckpt3-0a1b2c3d".into(),
                operator_name: "ckpt3".into(),
                steps: 1000,
                mean_weight: 1.234_567_890_123_456_7,
                min_weight: 0.1,
                max_weight: 5e-300,
            },
            DemoWeight {
                demo_id: "opérateur-ü-ffffffff".into(),
                operator_name: "ckpt1-noisy".into(),
                steps: 0,
                mean_weight: -0.0,
                min_weight: f64::MIN_POSITIVE,
                max_weight: f64::MAX,
            },
        ],
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_late_cyclone_subscriber_gets_the_latest_demo_weights_with_every_field() {
    let context = DdsConfig::loopback(WEIGHTS_DOMAIN).context().unwrap();
    let mut node = spinning_node(&context, "weights_publisher");
    let publisher = wgail_ros::publisher::<DemoWeights>(&mut node, topics::DEMO_WEIGHTS, &qos::demo_weights()).unwrap();
    publisher.async_publish(demo_weights(1)).await.unwrap();
    let latest = demo_weights(2);
    publisher.async_publish(latest.clone()).await.unwrap();

    // The peer starts only now, so it can get the message only through transient-local.
    let mut peer = cyclone_peer("cyclone_peer.py");
    peer.args(["echo-demo-weights", "--domain", &WEIGHTS_DOMAIN.to_string(), "--timeout", "30"]);
    let finished = tokio::task::spawn_blocking(move || {
        BoundedChild::spawn(peer, "Cyclone DemoWeights subscriber").wait(Duration::from_secs(45))
    })
    .await
    .unwrap();
    assert!(finished.success, "Cyclone peer failed:\n{}", finished.stderr);

    let received: DemoWeights = serde_json::from_str(finished.stdout.trim())
        .unwrap_or_else(|e| panic!("peer printed no DemoWeights ({e}):\n{}", finished.stdout));
    assert_eq!(received, latest, "Cyclone decoded different values than were sent");
    assert!(received.demos[1].mean_weight.is_sign_negative(), "-0.0 lost its sign");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cyclone_joint_state_reaches_a_rust_subscriber_intact() {
    let context = DdsConfig::loopback(JOINT_STATE_DOMAIN).context().unwrap();
    let mut node = spinning_node(&context, "joint_state_listener");
    let subscription =
        wgail_ros::subscription::<JointState>(&mut node, "/joint_states", &qos::reliable_stream(10)).unwrap();

    let mut peer = cyclone_peer("cyclone_peer.py");
    peer.args(["publish-joint-state", "--domain", &JOINT_STATE_DOMAIN.to_string(), "--timeout", "30"]);
    let _peer = BoundedChild::spawn(peer, "Cyclone JointState publisher");

    let (received, _info) = tokio::time::timeout(Duration::from_secs(40), subscription.async_take())
        .await
        .expect("no JointState from Cyclone within 40 s")
        .unwrap();
    let expected = JointState {
        header: Header { stamp: Time { sec: 1_700_000_000, nanosec: 123_456_789 }, frame_id: "cyclone_base".into() },
        name: vec!["bthigh".into(), "bshin".into(), "bfoot".into()],
        position: vec![0.125, -1.5, 3.0e-7],
        velocity: vec![1.0, 2.0, -3.25],
        effort: vec![],
    };
    assert_eq!(received, expected);
}
