//! The bridge over loopback DDS, in front of the sim node's ros2_control stand-in: a person's
//! teleoperation is recorded exactly, the safety rules act and are counted, and a robot whose
//! joints do not match the description is refused.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::{Context, Node};
use tokio::sync::oneshot;
use wgail_bridge_node::{leaf as bridge_leaf, BridgeArgs};
use wgail_envs::{Env, Task};
use wgail_msgs::std_msgs::{Bool, Float64MultiArray};
use wgail_msgs::std_srvs::{Trigger, TriggerRequest};
use wgail_msgs::{EnvSpec, Observation, Reset, ResetRequest, SimStatus, StepRecord};
use wgail_ros::raw::wall_nanos;
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, DdsArgs, DdsConfig};
use wgail_sim_node::{Mode, SimArgs};

const LIMIT: Duration = Duration::from_secs(30);
const NS: &str = "/robot_test";
const ROBOT_COMMANDS: &str = "/effort_controller/commands";

fn robot_description(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/robots").join(file)
}

fn hopper_description() -> PathBuf {
    robot_description("hopper.yaml")
}

/// The stand-in: a robot's topics at the root, at half real time (16 ms of wall time per
/// period, so answers land well inside a period on a loaded machine), with a command timeout
/// longer than the bridge's, as the bridge's README section asks of a robot.
fn stand_in(task: Task, domain: u16) -> SimArgs {
    SimArgs {
        task,
        mode: Mode::Ros2Control,
        namespace: "/".into(),
        num_envs: 1,
        threads: None,
        real_time_factor: 0.5,
        command_timeout: 2.0,
        controller: "effort_controller".into(),
        auto_reset: false,
        seed: 0,
        dds: DdsArgs::loopback(domain),
    }
}

fn bridge(domain: u16) -> BridgeArgs {
    BridgeArgs {
        robot: hopper_description(),
        namespace: NS.into(),
        wait_for_robot: 20.0,
        reset_timeout: 10.0,
        dds: DdsArgs::loopback(domain),
    }
}

type Running = (oneshot::Sender<()>, tokio::task::JoinHandle<anyhow::Result<()>>);

fn start_stand_in(args: SimArgs) -> Running {
    let (stop, stopped) = oneshot::channel::<()>();
    (stop, tokio::spawn(wgail_sim_node::run(args, async move { drop(stopped.await) })))
}

fn start_bridge(args: BridgeArgs) -> Running {
    let (stop, stopped) = oneshot::channel::<()>();
    (stop, tokio::spawn(wgail_bridge_node::run(args, async move { drop(stopped.await) })))
}

async fn stop(running: Running) {
    let _ = running.0.send(());
    tokio::time::timeout(LIMIT, running.1).await.expect("the node stops").unwrap().unwrap();
}

fn client(domain: u16) -> (Context, Node) {
    let context = DdsConfig::loopback(domain).context().unwrap();
    let node = wgail_ros::spinning_node(&context, "/bridge_test", "client").unwrap();
    (context, node)
}

fn name(leaf: &str) -> String {
    topics::under(NS, leaf)
}

/// A person's command for step `k`: smooth, and past the bounds now and then.
fn person_of(k: u64, dim: usize) -> Vec<f64> {
    (0..dim).map(|j| 1.2 * ((k as f64) * 0.15 + j as f64).sin()).collect()
}

/// The first observation of the stand-in's first episode: seeded 0 at start, then reset once.
fn first_reset_state(task: Task) -> Env {
    let mut env = Env::new(task).unwrap();
    env.reset(Some(0));
    env.reset(None);
    env
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_persons_teleoperation_on_the_robots_topic_is_recorded_exactly_through_the_bridge() {
    recorded_exactly(Task::Hopper, "hopper.yaml", 141).await;
}

/// Ant's free root joint comes through odometry and its contact forces through one wrench topic
/// per body, and its records are as exact as a planar robot's.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_floating_base_robots_teleoperation_is_recorded_exactly_through_the_bridge() {
    recorded_exactly(Task::Ant, "ant.yaml", 202).await;
}

async fn recorded_exactly(task: Task, description: &str, domain: u16) {
    let robot = start_stand_in(stand_in(task, domain));
    let bridge = start_bridge(BridgeArgs { robot: robot_description(description), ..bridge(domain) });
    let (_context, mut node) = client(domain);
    let env_spec = wgail_ros::subscription::<EnvSpec>(&mut node, &name(leaf::ENV_SPEC), &qos::latched()).unwrap();
    let observations =
        wgail_ros::subscription::<Observation>(&mut node, &name(leaf::OBSERVATION), &qos::reliable_stream(10)).unwrap();
    let records =
        wgail_ros::subscription::<StepRecord>(&mut node, &name(leaf::STEP_RECORD), &qos::reliable_stream(1000))
            .unwrap();
    let commands =
        wgail_ros::publisher::<Float64MultiArray>(&mut node, ROBOT_COMMANDS, &qos::reliable_stream(10)).unwrap();
    let reset = wgail_ros::client::<Reset>(&mut node, &name(leaf::RESET)).unwrap();

    let (spec, _) = tokio::time::timeout(LIMIT, env_spec.async_take()).await.expect("an env spec").unwrap();
    let sim = Env::new(task).unwrap();
    let sim_names = &sim.spec().observation_names;
    assert_eq!((spec.task.as_str(), spec.observation_names.len()), (task.id(), sim_names.len()));
    // Named as the sim names them, but a contact wrench's, which has its topic's name.
    let named_alike = spec.observation_names.iter().zip(sim_names).filter(|(a, b)| a == b).count();
    assert_eq!(named_alike, sim_names.iter().filter(|n| !n.contains(":cfrc_ext")).count());
    let period = sim.spec().control_period_s;
    assert_eq!((spec.action_low.as_slice(), spec.control_period_s), (&sim.spec().action_low[..], period));
    let (action_dim, observation_dim) = (sim.spec().action_dim(), sim.spec().observation_dim());
    let person = |k: u64| person_of(k, action_dim);
    assert!(wgail_ros::matched_within(LIMIT, || reset.wait_for_service(&node)).await, "no reset service");
    assert!(wgail_ros::matched_within(LIMIT, || commands.wait_for_subscription(&node)).await);

    let request = ResetRequest { demo_ids: vec!["person-0001".into()], ..Default::default() };
    let response = tokio::time::timeout(LIMIT, reset.async_call_service(request)).await.unwrap().unwrap();
    assert!(response.success, "{}", response.message);
    let mut replay = first_reset_state(task);
    let mut expected = vec![0.0; observation_dim];
    replay.observe(&mut expected).unwrap();
    let off = |observed: &[f64], expected: &[f64]| {
        observed.iter().zip(expected).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
    };
    assert_eq!(response.observations.len(), observation_dim);
    let worst = off(&response.observations, &expected);
    assert!(worst <= 1e-12, "the first observation is {worst} off the stand-in's reset state");

    // The person answers every observation of the episode on the robot's own topic.
    const STEPS: usize = 60;
    let (mut observation_stream, mut record_stream) =
        (Box::pin(observations.async_stream()), Box::pin(records.async_stream()));
    let mut gathered: Vec<StepRecord> = Vec::new();
    let started = Instant::now();
    while gathered.len() < STEPS {
        assert!(started.elapsed() < LIMIT, "{} of {STEPS} step records came", gathered.len());
        tokio::select! {
            Some(Ok((observation, _))) = observation_stream.next() => {
                if observation.demo_id == "person-0001" && !observation.terminal {
                    commands.async_publish(Float64MultiArray::from_vec(person(observation.step))).await.unwrap();
                }
            }
            Some(Ok((record, _))) = record_stream.next() => gathered.push(record),
            _ = tokio::time::sleep(Duration::from_millis(100)) => {}
        }
    }

    // The records are the stand-in's own steps: replaying their applied actions from its reset
    // state gives every recorded observation to 1e-12. An answer that reached the stand-in after
    // its step shows as the person's command with the previous one applied.
    let clipped = |j: u64| -> Vec<f64> { person(j).iter().map(|a| a.clamp(-1.0, 1.0)).collect() };
    let mut on_time = 0;
    for (k, record) in gathered.iter().enumerate() {
        let k = k as u64;
        assert_eq!((record.step, record.demo_id.as_str()), (k, "person-0001"));
        let answered = (k.saturating_sub(3)..=k).rev().find(|&j| record.action_commanded == person(j));
        let answered = answered.unwrap_or_else(|| panic!("step {k} commanded {:?}", record.action_commanded));
        assert!((0..=answered).any(|j| record.action_applied == clipped(j)), "step {k}: {record:?}");
        on_time += u32::from(answered == k && record.action_applied == clipped(k));
        replay.observe(&mut expected).unwrap();
        let worst = off(&record.observation, &expected);
        assert!(worst <= 1e-12, "step {k}: the recorded observation is {worst} off the stand-in's state");
        replay.step_physics(&record.action_applied).unwrap();
        assert_eq!(record.x_position, replay.qpos()[0], "step {k}: x after the step");
    }
    assert!(on_time > 0, "no answer of the person's was on time");
    stop(bridge).await;
    stop(robot).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_safety_rules_act_over_dds_and_every_intervention_is_counted() {
    let domain = 142;
    let robot = start_stand_in(stand_in(Task::Hopper, domain));
    let bridge = start_bridge(bridge(domain));
    let (_context, mut node) = client(domain);
    let status =
        wgail_ros::subscription::<SimStatus>(&mut node, &name(leaf::STATUS), &qos::reliable_stream(10)).unwrap();
    let records =
        wgail_ros::subscription::<StepRecord>(&mut node, &name(leaf::STEP_RECORD), &qos::reliable_stream(1000))
            .unwrap();
    let commands =
        wgail_ros::publisher::<Float64MultiArray>(&mut node, &name(leaf::COMMAND), &qos::reliable_stream(10)).unwrap();
    let estop =
        wgail_ros::publisher::<Bool>(&mut node, &name(bridge_leaf::EMERGENCY_STOP), &qos::reliable_stream(10)).unwrap();
    let clear = wgail_ros::client::<Trigger>(&mut node, &name(bridge_leaf::CLEAR_EMERGENCY_STOP)).unwrap();
    let reset = wgail_ros::client::<Reset>(&mut node, &name(leaf::RESET)).unwrap();
    assert!(wgail_ros::matched_within(LIMIT, || reset.wait_for_service(&node)).await, "no reset service");
    assert!(wgail_ros::matched_within(LIMIT, || clear.wait_for_service(&node)).await, "no clear service");
    assert!(wgail_ros::matched_within(LIMIT, || commands.wait_for_subscription(&node)).await);
    assert!(wgail_ros::matched_within(LIMIT, || estop.wait_for_subscription(&node)).await);
    let probe = tokio::time::timeout(LIMIT, reset.async_call_service(ResetRequest::probe())).await.unwrap().unwrap();
    assert_eq!((probe.success, probe.message.as_str()), (false, wgail_msgs::PROBE_ANSWER));
    let request = ResetRequest { demo_ids: vec!["policy-0001".into()], ..Default::default() };
    let response = tokio::time::timeout(LIMIT, reset.async_call_service(request)).await.unwrap().unwrap();
    assert!(response.success, "{}", response.message);

    let mut record_stream = Box::pin(records.async_stream());
    let mut next_record =
        async || tokio::time::timeout(LIMIT, record_stream.next()).await.expect("a step record").unwrap().unwrap().0;
    // A full swing from zero is held to a quarter of the range per period, and then clipped.
    commands.async_publish(Float64MultiArray::from_vec(vec![3.0, -3.0, 0.0])).await.unwrap();
    let first = next_record().await;
    assert_eq!((first.step, first.action_commanded.as_slice()), (0, &[3.0, -3.0, 0.0][..]));
    assert_eq!(first.action_applied, [0.5, -0.5, 0.0]);

    estop.async_publish(Bool { data: true }).await.unwrap();
    estop.async_publish(Bool { data: false }).await.unwrap();
    let latched = wait_for_status(&status, |s| s.emergency_stop_latched).await;
    assert_eq!(latched.emergency_stops, 1);
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(wait_for_status(&status, |_| true).await.emergency_stop_latched, "a published false does not clear it");
    commands.async_publish(Float64MultiArray::from_vec(vec![0.9, 0.9, 0.9])).await.unwrap();
    tokio::time::sleep(Duration::from_millis(200)).await;
    let stopped = record_after(&mut record_stream, wall_nanos()).await;
    assert_eq!(stopped.action_applied, [0.0; 3], "the safe command (zero) holds, whatever is commanded");
    let cleared =
        tokio::time::timeout(LIMIT, clear.async_call_service(TriggerRequest::default())).await.unwrap().unwrap();
    assert_eq!((cleared.success, cleared.message.as_str()), (true, "cleared"));
    commands.async_publish(Float64MultiArray::from_vec(vec![0.25, 0.25, 0.25])).await.unwrap();
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(record_after(&mut record_stream, wall_nanos()).await.action_applied, [0.25; 3], "commands pass again");

    // The robot goes silent: the watchdog sends the safe command, period after period.
    stop(robot).await;
    let tripped = wait_for_status(&status, |s| s.watchdog_trips > 0).await;
    assert!(tripped.commands_rate_limited >= 1 && tripped.commands_clipped >= 1, "{tripped:?}");
    assert_eq!(tripped.requests_rejected, 0, "the probe is not bad input");
    stop(bridge).await;
}

/// The first step record written after wall time `after`.
async fn record_after(
    records: &mut (impl futures::Stream<Item = ros2_client::ReadResult<(StepRecord, ros2_client::MessageInfo)>> + Unpin),
    after: i64,
) -> StepRecord {
    loop {
        let (record, info) =
            tokio::time::timeout(LIMIT, records.next()).await.expect("a step record").unwrap().unwrap();
        if info.source_timestamp().is_some_and(|t| t.to_nanos() > after) {
            return record;
        }
    }
}

async fn wait_for_status(
    status: &ros2_client::Subscription<SimStatus>,
    condition: impl Fn(&SimStatus) -> bool,
) -> SimStatus {
    let started = Instant::now();
    loop {
        let (message, _) = tokio::time::timeout(LIMIT, status.async_take()).await.expect("a status").unwrap();
        if condition(&message) {
            return message;
        }
        assert!(started.elapsed() < LIMIT, "the status never showed it: {message:?}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_whose_joints_do_not_match_the_description_is_refused() {
    let domain = 143;
    let robot = start_stand_in(stand_in(Task::HalfCheetah, domain));
    let (_, bridge) = start_bridge(bridge(domain));
    let error = tokio::time::timeout(LIMIT, bridge).await.expect("the bridge gives up").unwrap().unwrap_err();
    let error = format!("{error:#}");
    assert!(error.contains("hopper.yaml against the joint states on /joint_states"), "{error}");
    assert!(error.contains(r#"missing ["foot_joint", "leg_joint", "thigh_joint"]"#), "{error}");
    stop(robot).await;
}

/// A robot with an IMU beside its joint states: its angular velocity follows the joints' values
/// in every observation, a bad sample is counted, and when the IMU goes quiet while the joint
/// states keep coming, the watchdog sends the safe command.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_imu_beside_the_joint_states_enters_the_observation_and_its_silence_trips_the_watchdog() {
    use wgail_msgs::geometry_msgs::Vector3;
    use wgail_msgs::sensor_msgs::Imu;
    let domain = 149;
    let dir = tempfile::tempdir().unwrap();
    let description = dir.path().join("hopper_imu.yaml");
    let text = std::fs::read_to_string(hopper_description()).unwrap();
    let with_imu =
        text.replace("  velocity_limit: 10", "  velocity_limit: 10\n  imu: {topic: /imu, fields: [angular_velocity]}");
    assert_ne!(with_imu, text);
    std::fs::write(&description, with_imu).unwrap();
    let (_context, mut node) = client(domain);
    let imu = wgail_ros::publisher::<Imu>(&mut node, "/imu", &qos::reliable_stream(10)).unwrap();
    let status =
        wgail_ros::subscription::<SimStatus>(&mut node, &name(leaf::STATUS), &qos::reliable_stream(10)).unwrap();
    let observations =
        wgail_ros::subscription::<Observation>(&mut node, &name(leaf::OBSERVATION), &qos::reliable_stream(10)).unwrap();
    let sample = |k: u32| Imu { angular_velocity: Vector3 { x: f64::from(k), y: 0.5, z: -0.5 }, ..Default::default() };
    // The IMU publishes at 200 Hz from the start: the bridge waits for its first sample.
    let publishing = tokio::spawn(async move {
        for k in 0..400 {
            let broken = Imu { angular_velocity: Vector3 { x: f64::NAN, ..Default::default() }, ..Default::default() };
            let message = if k == 200 { broken } else { sample(k) };
            let _ = imu.async_publish(message).await;
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    });
    let robot = start_stand_in(stand_in(Task::Hopper, domain));
    let bridge = start_bridge(BridgeArgs { robot: description, ..bridge(domain) });

    let spec = wgail_ros::subscription::<EnvSpec>(&mut node, &name(leaf::ENV_SPEC), &qos::latched()).unwrap();
    let (spec, _) = tokio::time::timeout(LIMIT, spec.async_take()).await.expect("an env spec").unwrap();
    let names = spec.observation_names;
    assert_eq!(names.len(), 14);
    assert_eq!(&names[11..], ["imu:wx", "imu:wy", "imu:wz"]);
    let mut seen = 0;
    while seen < 20 {
        let (observation, _) =
            tokio::time::timeout(LIMIT, observations.async_take()).await.expect("an observation").unwrap();
        let tail = &observation.values[11..];
        assert!(tail[0].fract() == 0.0 && tail[1..] == [0.5, -0.5], "the IMU's values: {tail:?}");
        seen += 1;
    }
    publishing.await.unwrap();
    let tripped = wait_for_status(&status, |s| s.watchdog_trips > 0).await;
    assert!(tripped.joint_states_rejected >= 1, "the broken sample, and the periods without a fresh one: {tripped:?}");
    stop(bridge).await;
    stop(robot).await;
}

/// A robot reset through `controller_manager/srv/SwitchController`: the bridge asks for the
/// described switch, strictly, asks again when no answer comes (a lost reply), and a refusal
/// comes back as the reset's, with the reason.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_switch_controller_reset_asks_for_the_described_switch_and_passes_on_a_refusal() {
    use wgail_msgs::controller_manager_msgs::{SwitchController, SwitchControllerRequest, SwitchControllerResponse};
    let domain = 140;
    let dir = tempfile::tempdir().unwrap();
    let description = dir.path().join("hopper_switch.yaml");
    let text = std::fs::read_to_string(hopper_description()).unwrap();
    let switch = "reset:\n  switch_controller: {activate: [effort_controller], deactivate: [hold_controller]}\nreset_retry_after_s: 1.0";
    let with_switch = text.replace("reset:\n  trigger: /stand_in/reset", switch);
    assert_ne!(with_switch, text);
    std::fs::write(&description, with_switch).unwrap();
    let (_context, mut node) = client(domain);
    let manager = wgail_ros::server::<SwitchController>(&mut node, "/controller_manager/switch_controller").unwrap();
    let reset = wgail_ros::client::<Reset>(&mut node, &name(leaf::RESET)).unwrap();
    // The controller manager's first answer is lost; then it refuses until the test has seen the
    // refusal, then switches. It answers every call, as a real one does: under load a reply can
    // still go missing, and the bridge's next call must get one.
    let (asked, mut requests) = tokio::sync::mpsc::unbounded_channel::<SwitchControllerRequest>();
    let switching = Arc::new(AtomicBool::new(false));
    let serving = tokio::spawn({
        let switching = switching.clone();
        async move {
            let mut stream = Box::pin(manager.receive_request_stream());
            let mut first = true;
            while let Some(Ok((id, request))) = stream.next().await {
                let _ = asked.send(request);
                if std::mem::take(&mut first) {
                    continue;
                }
                let ok = switching.load(Ordering::SeqCst);
                let message = if ok { String::new() } else { "hold_controller is busy".to_owned() };
                manager.async_send_response(id, SwitchControllerResponse { ok, message }).await.unwrap();
            }
        }
    });
    let robot = start_stand_in(stand_in(Task::Hopper, domain));
    let bridge = start_bridge(BridgeArgs { robot: description, ..bridge(domain) });
    assert!(wgail_ros::matched_within(LIMIT, || reset.wait_for_service(&node)).await, "no reset service");

    let request = ResetRequest { demo_ids: vec!["alice-0001".into()], ..Default::default() };
    let refused = tokio::time::timeout(LIMIT, reset.async_call_service(request.clone())).await.unwrap().unwrap();
    assert!(!refused.success);
    assert!(
        refused.message.ends_with("/controller_manager/switch_controller refused: hold_controller is busy"),
        "{}",
        refused.message
    );
    switching.store(true, Ordering::SeqCst);
    let done = tokio::time::timeout(LIMIT, reset.async_call_service(request)).await.unwrap().unwrap();
    assert!(done.success, "{}", done.message);
    for _ in 0..3 {
        let asked = requests.recv().await.unwrap();
        assert_eq!(
            (asked.activate_controllers, asked.deactivate_controllers),
            (vec!["effort_controller".to_owned()], vec!["hold_controller".to_owned()])
        );
        assert_eq!(asked.strictness, SwitchControllerRequest::STRICT);
    }
    serving.abort();
    stop(bridge).await;
    stop(robot).await;
}
