//! SROS2 over real RustDDS participants on loopback: secured nodes talk, an unsecured one hears
//! nothing. Keystores come from `wgail-security`, as `wgail security` makes them.

use std::path::{Path, PathBuf};
use std::time::Duration;

use wgail_msgs::std_msgs::Header;
use wgail_msgs::DemoWeights;
use wgail_ros::{qos, topics, DdsConfig};
use wgail_security::{allow_all, Keystore, Validity};

const SECURED_PAIR_DOMAIN: u16 = 190;

fn keystore(dir: &Path, domain: u16, enclaves: &[&str]) -> Vec<PathBuf> {
    let keystore = Keystore::create(dir, domain).unwrap();
    enclaves
        .iter()
        .map(|e| keystore.create_enclave(&allow_all(e), domain, &Validity::days_from_now(1)).unwrap())
        .collect()
}

fn weights(iteration: u64) -> DemoWeights {
    DemoWeights { header: Header::default(), iteration, env_steps: 7, beta: 1.0, demos: vec![] }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn secured_participants_talk_and_an_unsecured_one_hears_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dirs = keystore(tmp.path(), SECURED_PAIR_DOMAIN, &["/wgail/trainer", "/wgail/listener"]);
    let config = DdsConfig::loopback(SECURED_PAIR_DOMAIN);

    let trainer_context = config.clone().secured(&dirs[0]).context().unwrap();
    let mut trainer = wgail_ros::spinning_node(&trainer_context, "/", "trainer").unwrap();
    let publisher =
        wgail_ros::publisher::<DemoWeights>(&mut trainer, topics::DEMO_WEIGHTS, &qos::demo_weights()).unwrap();

    let listener_context = config.clone().secured(&dirs[1]).context().unwrap();
    let mut listener = wgail_ros::spinning_node(&listener_context, "/", "listener").unwrap();
    let secured_sub =
        wgail_ros::subscription::<DemoWeights>(&mut listener, topics::DEMO_WEIGHTS, &qos::demo_weights()).unwrap();

    let intruder_context = config.context().unwrap();
    let mut intruder = wgail_ros::spinning_node(&intruder_context, "/", "intruder").unwrap();
    let intruder_sub =
        wgail_ros::subscription::<DemoWeights>(&mut intruder, topics::DEMO_WEIGHTS, &qos::demo_weights()).unwrap();

    let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
    let mut got = None;
    let mut iteration = 0;
    while got.is_none() && tokio::time::Instant::now() < deadline {
        iteration += 1;
        publisher.async_publish(weights(iteration)).await.unwrap();
        got = tokio::time::timeout(Duration::from_millis(500), secured_sub.async_take()).await.ok();
    }
    let (received, _) = got.expect("the secured listener got no weights within 30 s").unwrap();
    assert!(received.iteration >= 1);
    let heard = tokio::time::timeout(Duration::from_secs(3), intruder_sub.async_take()).await;
    assert!(heard.is_err(), "an unsecured participant read the weights: {heard:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_secured_service_call_is_answered() {
    use wgail_msgs::{Reset, ResetRequest, ResetResponse};
    let domain = 192;
    let tmp = tempfile::tempdir().unwrap();
    let dirs = keystore(tmp.path(), domain, &["/wgail/sim", "/wgail/operator"]);
    let config = DdsConfig::loopback(domain);
    let sim_context = config.clone().secured(&dirs[0]).context().unwrap();
    let mut sim = wgail_ros::spinning_node(&sim_context, "/sim0", "sim").unwrap();
    let server = wgail_ros::server::<Reset>(&mut sim, "/sim0/reset").unwrap();
    tokio::spawn(async move {
        loop {
            let Ok((id, request)) = server.async_receive_request().await else { continue };
            let response = ResetResponse {
                success: true,
                message: format!("{} seeds", request.seeds.len()),
                ..Default::default()
            };
            let _ = server.async_send_response(id, response).await;
        }
    });
    let operator_context = config.secured(&dirs[1]).context().unwrap();
    let mut operator = wgail_ros::spinning_node(&operator_context, "/sim0", "operator").unwrap();
    let client = wgail_ros::client::<Reset>(&mut operator, "/sim0/reset").unwrap();
    assert!(wgail_ros::matched_within(Duration::from_secs(20), || client.wait_for_service(&operator)).await);
    let request = ResetRequest { env_indices: vec![0], seeds: vec![1, 2], demo_ids: vec!["d".into()] };
    let response = tokio::time::timeout(Duration::from_secs(20), client.async_call_service(request)).await;
    let response = response.expect("no answer within 20 s").unwrap();
    assert_eq!(response.message, "2 seeds");
}

/// A secured node could deadlock at start when its spinner made its readers on one thread while
/// the node made a topic on another (RustDDS takes its two locks in opposite orders there), so
/// `spinning_node` has the spinner make them before it returns. On a one-thread runtime that the
/// test never yields, a spinner left to a spawned task would make none: its `ros_discovery_info`
/// reader would never be seen by a peer.
#[tokio::test(flavor = "current_thread")]
async fn the_spinner_makes_its_readers_before_spinning_node_returns() {
    use rustdds::RTPSEntity as _;
    let config = DdsConfig::loopback(203);
    let peer = config.context().unwrap();
    let context = config.context().unwrap();
    let _node = wgail_ros::spinning_node(&context, "/", "early").unwrap();
    let prefix = context.domain_participant().guid().prefix;
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    let seen = loop {
        let seen = peer.domain_participant().discovered_readers().iter().any(|reader| {
            reader.reader_proxy.remote_reader_guid.prefix == prefix
                && reader.subscription_topic_data.topic_name() == "ros_discovery_info"
        });
        if seen || std::time::Instant::now() > deadline {
            break seen;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(seen, "the spinner's ros_discovery_info reader was not made by the time spinning_node returned");
}

/// RustDDS takes a secured participant's plugin lock and its participant lock in opposite
/// orders when it makes a topic and when it makes a reader or writer, so a topic and a reader
/// made at once on two threads could hang the participant for good (a recorder, which makes a
/// reader per topic, did). Endpoints made by this crate are made one at a time.
#[test]
fn topics_and_readers_made_at_once_do_not_hang_a_secured_participant() {
    // RustDDS queues at most 100 new readers for its event loop and refuses more, which a loaded
    // machine can reach; 60 stay under it. Topics have no such queue.
    const READER_THREADS: usize = 3;
    const READERS_PER_THREAD: usize = 20;
    const MAX_TOPICS: usize = 20_000;
    let domain = 213;
    let tmp = tempfile::tempdir().unwrap();
    let dirs = keystore(tmp.path(), domain, &["/wgail/recorder"]);
    let context = DdsConfig::loopback(domain).secured(&dirs[0]).context().unwrap();
    let node =
        context.new_node(ros2_client::NodeName::new("/", "many").unwrap(), ros2_client::NodeOptions::new()).unwrap();
    let readers_made = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let (done, finished) = std::sync::mpsc::channel();
    let topics = {
        let readers_made = readers_made.clone();
        std::thread::spawn(move || {
            let qos = qos::reliable_stream(10);
            let all_readers = READER_THREADS * READERS_PER_THREAD;
            let mut made = 0;
            while made < MAX_TOPICS && readers_made.load(std::sync::atomic::Ordering::Relaxed) < all_readers {
                wgail_ros::topic::<Header>(&node, &format!("/many/topic_{made}"), &qos).unwrap();
                made += 1;
            }
            made
        })
    };
    for thread in 0..READER_THREADS {
        let (context, done, readers_made) = (context.clone(), done.clone(), readers_made.clone());
        std::thread::spawn(move || {
            let qos = qos::reliable_stream(10);
            let readers: Result<Vec<_>, _> = (0..READERS_PER_THREAD)
                .map(|i| {
                    let reader = wgail_ros::raw::raw_reader(
                        &context,
                        &format!("/many/reader_{thread}_{i}"),
                        "std_msgs/msg/Header",
                        &qos,
                    );
                    readers_made.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    reader
                })
                .collect();
            let _ = done.send(readers.map(|readers| readers.len()));
        });
    }
    drop(done);
    let deadline = std::time::Instant::now() + Duration::from_secs(120);
    for _ in 0..READER_THREADS {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match finished.recv_timeout(left) {
            Ok(made) => assert_eq!(made.expect("a raw reader could not be made"), READERS_PER_THREAD),
            Err(_) => panic!(
                "{} of {} readers made within 120 s: endpoint creation hung",
                readers_made.load(std::sync::atomic::Ordering::Relaxed),
                READER_THREADS * READERS_PER_THREAD
            ),
        }
    }
    let topics = topics.join().unwrap();
    assert!(topics > 0, "no topic was made beside the readers");
}
