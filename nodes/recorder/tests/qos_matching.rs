//! The recorder matches each publisher's offered QoS, as rosbag2 does: a best-effort
//! publisher gets a best-effort subscription (a reliable one would never match it and the bag
//! would silently hold nothing), and the QoS used is written into the bag.

use std::time::Duration;

use tokio::sync::oneshot;
use wgail_bag::qos::{Durability, Reliability};
use wgail_bag::Bag;
use wgail_msgs::sensor_msgs::JointState;
use wgail_msgs::EnvSpec;
use wgail_recorder_node::RecorderArgs;
use wgail_ros::{qos, DdsArgs, DdsConfig};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn best_effort_and_transient_local_publishers_are_matched_and_recorded() {
    let domain = 79;
    let dir = tempfile::tempdir().unwrap();
    let bag_dir = dir.path().join("qos");
    let context = DdsConfig::loopback(domain).context().unwrap();
    let mut node = wgail_ros::spinning_node(&context, "/qos_test", "publisher").unwrap();
    let joints = wgail_ros::publisher::<JointState>(&mut node, "/qos/joint_states", &qos::sensor_data()).unwrap();
    let spec = wgail_ros::publisher::<EnvSpec>(&mut node, "/qos/env_spec", &qos::latched()).unwrap();
    // Published before the recorder exists: only a transient-local subscription can get it.
    spec.async_publish(EnvSpec { task: "Ant-v5".into(), ..Default::default() }).await.unwrap();

    let (stop, stopped) = oneshot::channel::<()>();
    let args = RecorderArgs {
        output: bag_dir.clone(),
        namespace: "/qos".into(),
        topics: vec![],
        max_bag_size: None,
        max_bag_duration: None,
        flush_interval: 0.2,
        discovery_timeout: 3.0,
        queue_capacity: 1000,
        dds: DdsArgs::loopback(domain),
    };
    let recorder = tokio::spawn(wgail_recorder_node::run(args, async move {
        let _ = stopped.await;
    }));
    tokio::time::sleep(Duration::from_secs(4)).await;
    for i in 0..100 {
        joints
            .async_publish(JointState { name: vec!["hip".into()], position: vec![i as f64], ..Default::default() })
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = stop.send(());
    recorder.await.unwrap().unwrap();

    let info = Bag::open(&bag_dir).unwrap().info.unwrap();
    let topic = |name: &str| {
        info.topics_with_message_count
            .iter()
            .find(|t| t.topic_metadata.name == name)
            .unwrap_or_else(|| panic!("{name} not in the bag"))
    };
    let joints = topic("/qos/joint_states");
    assert!(joints.message_count >= 90, "best effort on loopback lost too much: {}", joints.message_count);
    assert_eq!(joints.topic_metadata.offered_qos_profiles[0].reliability, Reliability::BestEffort);
    let spec = topic("/qos/env_spec");
    assert_eq!(spec.message_count, 1, "the late-joining recorder missed the latched env spec");
    assert_eq!(spec.topic_metadata.offered_qos_profiles[0].durability, Durability::TransientLocal);
}
