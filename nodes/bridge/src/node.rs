//! The ROS 2 adapter: topics and services around `wgail_control::bridge::Bridge`.

use std::future::Future;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use futures::StreamExt;
use ros2_client::{Client, Node, Publisher};
use tokio::time::{timeout, MissedTickBehavior};
use wgail_control::bridge::{Bridge, Forward, Output};
use wgail_control::description::{ResetMethod, RobotDescription};
use wgail_control::WallNanos;
use wgail_msgs::builtin_interfaces::{Duration as RosDuration, Time};
use wgail_msgs::controller_manager_msgs::{SwitchController, SwitchControllerRequest, SwitchControllerResponse};
use wgail_msgs::sensor_msgs::JointState;
use wgail_msgs::std_msgs::{Bool, Float64MultiArray, Header};
use wgail_msgs::std_srvs::{Trigger, TriggerRequest, TriggerResponse};
use wgail_msgs::{EnvSpec, Observation, Reset, ResetRequest, ResetResponse, SimStatus, StepRecord};
use wgail_ros::raw::wall_nanos;
use wgail_ros::topics::{self, sim as streaming};
use wgail_ros::{qos, RateLimitedWarning};

use crate::args::BridgeArgs;
use crate::leaf;
use crate::sensors::SensorSubscriptions;

/// How the bridge resets its robot.
enum RobotReset {
    Trigger {
        service: String,
        client: Client<TriggerRequest, TriggerResponse>,
    },
    Switch {
        service: String,
        request: SwitchControllerRequest,
        client: Client<SwitchControllerRequest, SwitchControllerResponse>,
    },
    Manual,
}

impl RobotReset {
    fn new(node: &mut Node, method: &ResetMethod) -> Result<Self> {
        Ok(match method {
            ResetMethod::Trigger(service) => {
                RobotReset::Trigger { service: service.clone(), client: wgail_ros::client::<Trigger>(node, service)? }
            }
            ResetMethod::SwitchController(switch) => RobotReset::Switch {
                service: switch.service.clone(),
                request: SwitchControllerRequest {
                    activate_controllers: switch.activate.clone(),
                    deactivate_controllers: switch.deactivate.clone(),
                    strictness: SwitchControllerRequest::STRICT,
                    activate_asap: false,
                    timeout: RosDuration::default(),
                },
                client: wgail_ros::client::<SwitchController>(node, &switch.service)?,
            },
            ResetMethod::Manual => RobotReset::Manual,
        })
    }

    /// Runs the reset, waiting up to `wait` for the robot's service to appear and answer: a
    /// request sent before the service matched would be lost. An unanswered call is made again
    /// every `retry_after`.
    async fn call(&self, node: &Node, wait: Duration, retry_after: Duration) -> Result<(), String> {
        let absent = |service: &str| format!("no {service} service appeared within {:.1} s", wait.as_secs_f64());
        let deadline = Instant::now() + wait;
        match self {
            RobotReset::Trigger { service, client } => {
                if !wgail_ros::matched_within(wait, || client.wait_for_service(node)).await {
                    return Err(absent(service));
                }
                let call = || client.async_call_service(TriggerRequest::default());
                let response = answer(service, call, deadline, retry_after).await?;
                if !response.success {
                    return Err(format!("{service} refused: {}", response.message));
                }
            }
            RobotReset::Switch { service, request, client } => {
                if !wgail_ros::matched_within(wait, || client.wait_for_service(node)).await {
                    return Err(absent(service));
                }
                let response =
                    answer(service, || client.async_call_service(request.clone()), deadline, retry_after).await?;
                if !response.ok {
                    return Err(format!("{service} refused: {}", response.message));
                }
            }
            // The reset request is the operator's confirmation that the robot is in its start pose.
            RobotReset::Manual => {}
        }
        Ok(())
    }
}

/// The first answer to `call`, made again each time `retry_after` passes without one, until
/// `deadline`.
async fn answer<Response, Error: std::fmt::Debug, Call, Fut>(
    service: &str,
    call: Call,
    deadline: Instant,
    retry_after: Duration,
) -> Result<Response, String>
where
    Call: Fn() -> Fut,
    Fut: Future<Output = Result<Response, Error>>,
{
    let started = Instant::now();
    let mut calls = 0;
    while let Some(left) = deadline.checked_duration_since(Instant::now()).filter(|l| !l.is_zero()) {
        if calls > 0 {
            tracing::warn!("{service} has not answered within {:.1} s: asking again", retry_after.as_secs_f64());
        }
        calls += 1;
        if let Ok(result) = timeout(retry_after.min(left), call()).await {
            return result.map_err(|e| format!("{service}: {e:?}"));
        }
    }
    Err(format!("{service} did not answer {calls} calls within {:.1} s", started.elapsed().as_secs_f64()))
}

/// A reset whose robot side is done, waiting for the joint states that follow it.
struct PendingReset {
    id: ros2_client::RmwRequestId,
    demo_id: String,
    done_at: WallNanos,
    deadline: Instant,
}

struct Outputs {
    observation: Publisher<Observation>,
    step_record: Publisher<StepRecord>,
    robot_commands: Publisher<Float64MultiArray>,
}

impl Outputs {
    async fn publish(&self, outputs: Vec<Output>) {
        for output in outputs {
            match output {
                Output::Observation(observation) => drop(self.observation.async_publish(observation).await),
                Output::Record(record) => drop(self.step_record.async_publish(record).await),
            }
        }
    }

    /// Sends a command to the robot and records it as sent once the write returned.
    async fn send(&self, bridge: &mut Bridge, forward: Forward) {
        let _ = self.robot_commands.async_publish(Float64MultiArray::from_vec(forward.applied.clone())).await;
        bridge.sent(forward, wall_nanos());
    }
}

/// `<ns>/status`, with the real-time factor the robot's joint-state stamps show since the last.
struct StatusOut {
    publisher: Publisher<SimStatus>,
    step_record_readers: wgail_ros::MatchedReaders,
    last: (Instant, Option<Time>),
}

impl StatusOut {
    /// Publishes the bridge's counters, with the step records' matched readers (`node` made
    /// `step_record`).
    async fn publish(&mut self, bridge: &Bridge, node: &Node, step_record: &Publisher<StepRecord>) {
        let (at, stamp_then) = self.last;
        let stamp_now = bridge.latest_stamp();
        let real_time_factor = match (stamp_then, stamp_now) {
            (Some(then), Some(now)) if at.elapsed() > Duration::ZERO => {
                (now.as_nanos() - then.as_nanos()) as f64 * 1e-9 / at.elapsed().as_secs_f64()
            }
            _ => 0.0,
        };
        self.last = (Instant::now(), stamp_now);
        let header = Header { stamp: Time::now(), frame_id: String::new() };
        let step_record_readers = self.step_record_readers.count(step_record, node) as u32;
        let status = SimStatus { header, real_time_factor, step_record_readers, ..bridge.status.clone() };
        let _ = self.publisher.async_publish(status).await;
    }
}

fn env_spec(description: &RobotDescription, bridge: &Bridge) -> EnvSpec {
    EnvSpec {
        header: Header { stamp: Time::now(), frame_id: String::new() },
        task: description.task.clone(),
        mode: "streaming".into(),
        num_envs: 1,
        observation_names: bridge.observation_names(),
        action_names: description.action.joints.clone(),
        action_low: description.action.low.clone(),
        action_high: description.action.high.clone(),
        reward_term_names: Vec::new(),
        control_period_s: description.control_period_s(),
        max_episode_steps: description.max_episode_steps,
    }
}

/// The request's demo id, or why a robot cannot serve it.
fn demo_id_of(request: &ResetRequest) -> Result<String, String> {
    if !(request.env_indices.is_empty() || request.env_indices == [0]) {
        return Err(format!("env_indices {:?}: a robot bridge has one copy, index 0", request.env_indices));
    }
    if request.seeds.len() > 1 || request.demo_ids.len() > 1 {
        return Err("one robot takes at most one seed and one demo id".into());
    }
    Ok(request.demo_ids.first().cloned().unwrap_or_default())
}

fn refused(message: String) -> ResetResponse {
    ResetResponse { success: false, message, ..Default::default() }
}

/// The first message on a described sensor's topic, within `wait`.
async fn first_sample<T: serde::de::DeserializeOwned + 'static>(
    subscription: &ros2_client::Subscription<T>,
    topic: &str,
    wait: Duration,
) -> Result<(T, ros2_client::MessageInfo)> {
    timeout(wait, subscription.async_take())
        .await
        .map_err(|_| {
            anyhow::anyhow!("no samples on {topic} within {:.0} s: the description reads it", wait.as_secs_f64())
        })?
        .map_err(|e| anyhow::anyhow!("an undecodable sample on {topic}: {e:?}"))
}

/// Runs the bridge until `shutdown` completes.
pub async fn run(args: BridgeArgs, shutdown: impl Future<Output = ()>) -> Result<()> {
    args.validate().map_err(anyhow::Error::msg)?;
    let description = RobotDescription::load(&args.robot)?;
    let context = args.dds.config()?.context()?;
    let watch = wgail_ros::ParticipantWatch::new(&context);
    let shutdown = watch.or_stopped(shutdown);
    let mut node = wgail_ros::spinning_node(&context, &args.namespace, "wgail_bridge")?;
    let name = |l: &str| topics::under(&args.namespace, l);
    let joint_topic = description.joint_states_topic.clone();
    let command_topic = description.action.command_topic.clone();
    let estop_topic = description.safety.emergency_stop_topic.clone().unwrap_or_else(|| name(leaf::EMERGENCY_STOP));

    let joint_states = wgail_ros::subscription::<JointState>(&mut node, &joint_topic, &qos::reliable_stream(10))?;
    let heard = wgail_ros::subscription::<Float64MultiArray>(&mut node, &command_topic, &qos::reliable_stream(10))?;
    let commands =
        wgail_ros::subscription::<Float64MultiArray>(&mut node, &name(streaming::COMMAND), &qos::reliable_stream(10))?;
    let estop = wgail_ros::subscription::<Bool>(&mut node, &estop_topic, &qos::reliable_stream(10))?;
    let parts = &description.observation;
    let SensorSubscriptions { odometry, imu, wrenches, wrench_topics } =
        SensorSubscriptions::subscribe(&mut node, parts)?;
    let clear = wgail_ros::server::<Trigger>(&mut node, &name(leaf::CLEAR_EMERGENCY_STOP))?;
    let resets = wgail_ros::server::<Reset>(&mut node, &name(streaming::RESET))?;
    let outputs = Outputs {
        observation: wgail_ros::publisher(&mut node, &name(streaming::OBSERVATION), &qos::reliable_stream(10))?,
        step_record: wgail_ros::publisher(&mut node, &name(streaming::STEP_RECORD), &qos::reliable_stream(1000))?,
        robot_commands: wgail_ros::publisher(&mut node, &command_topic, &qos::reliable_stream(10))?,
    };
    let own_writer = ros2_client::Gid::from(outputs.robot_commands.guid());
    let mut status_out = StatusOut {
        publisher: wgail_ros::publisher(&mut node, &name(streaming::STATUS), &qos::reliable_stream(10))?,
        step_record_readers: wgail_ros::MatchedReaders::default(),
        last: (Instant::now(), None),
    };
    let env_spec_out = wgail_ros::publisher::<EnvSpec>(&mut node, &name(streaming::ENV_SPEC), &qos::latched())?;
    let robot_reset = RobotReset::new(&mut node, &description.reset)?;
    let mut bridge = Bridge::new(&description);

    let wait = Duration::from_secs_f64(args.wait_for_robot);
    let (first, _) = timeout(wait, joint_states.async_take())
        .await
        .map_err(|_| {
            anyhow::anyhow!("no joint states on {joint_topic} within {:.0} s: is the robot up?", wait.as_secs_f64())
        })?
        .map_err(|e| anyhow::anyhow!("an undecodable joint state on {joint_topic}: {e:?}"))?;
    bridge
        .layout()
        .check_names(&first.name)
        .with_context(|| format!("{} against the joint states on {joint_topic}", args.robot.display()))?;
    // The first observation needs a sample of every described sensor.
    if let (Some(odometry), Some(part)) = (&odometry, &parts.odometry) {
        let (first, _) = first_sample(odometry, &part.topic, wait).await?;
        bridge.odometry(&first, 0.0)?;
    }
    if let (Some(imu), Some(part)) = (&imu, &parts.imu) {
        let (first, _) = first_sample(imu, &part.topic, wait).await?;
        bridge.imu(&first, 0.0)?;
    }
    for (subscription, topic) in wrenches.iter().zip(&wrench_topics) {
        let (first, _) = first_sample(subscription, topic, wait).await?;
        bridge.wrench(topic, &first, 0.0)?;
    }
    let clock = Instant::now();
    // Like a sim, the bridge starts in an unnamed episode from the robot's pose now, and no
    // command is late before the first reset.
    bridge.joint_state(&first, wall_nanos(), 0.0).with_context(|| format!("the first joint state on {joint_topic}"))?;
    bridge.begin(String::new(), WallNanos::MIN, WallNanos::MIN, 0.0).map_err(anyhow::Error::msg)?;
    let _ = env_spec_out.async_publish(env_spec(&description, &bridge)).await;
    tracing::info!(
        "{} bridged on {}: joint states {joint_topic}, commands {command_topic}, emergency stop {estop_topic}",
        description.task,
        args.namespace
    );

    let mut ticks = tokio::time::interval(Duration::from_secs_f64(description.control_period_s()));
    ticks.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let mut status_ticks = tokio::time::interval(Duration::from_secs(1));
    let mut bad_input = RateLimitedWarning::new();
    let mut pending: Option<PendingReset> = None;
    let (mut joint_stream, mut heard_stream) = (Box::pin(joint_states.async_stream()), Box::pin(heard.async_stream()));
    let (mut command_stream, mut estop_stream) = (Box::pin(commands.async_stream()), Box::pin(estop.async_stream()));
    let mut odometry_stream =
        odometry.as_ref().map_or_else(|| futures::stream::pending().boxed(), |s| s.async_stream().boxed());
    let mut imu_stream = imu.as_ref().map_or_else(|| futures::stream::pending().boxed(), |s| s.async_stream().boxed());
    let mut wrench_stream = futures::stream::select_all(
        wrenches.iter().enumerate().map(|(k, s)| s.async_stream().map(move |sample| (k, sample)).boxed()),
    )
    .chain(futures::stream::pending());
    let (mut reset_stream, mut clear_stream) =
        (Box::pin(resets.receive_request_stream()), Box::pin(clear.receive_request_stream()));
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = status_ticks.tick() => status_out.publish(&bridge, &node, &outputs.step_record).await,
            _ = ticks.tick() => {
                let was_stale = bridge.stale();
                if let Some(forward) = bridge.tick(clock.elapsed().as_secs_f64()) {
                    if bridge.stale() && !was_stale {
                        tracing::warn!("no joint states on {joint_topic} for {:.2} s: sending the safe command", description.joint_state_timeout_s());
                    }
                    outputs.send(&mut bridge, forward).await;
                }
                if pending.as_ref().is_some_and(|p| Instant::now() > p.deadline) {
                    let p = pending.take().expect("checked");
                    let message = format!("no joint states on {joint_topic} came after the robot's reset");
                    let _ = resets.async_send_response(p.id, refused(message)).await;
                }
            }
            Some(sample) = joint_stream.next() => {
                let (state, info) = match sample {
                    Ok(sample) => sample,
                    Err(e) => {
                        bridge.status.joint_states_rejected += 1;
                        bad_input.warn(|| format!("dropped an undecodable joint state on {joint_topic}: {e:?}"));
                        continue;
                    }
                };
                let written_at = info.source_timestamp().map_or_else(wall_nanos, |t| t.to_nanos());
                let now = clock.elapsed().as_secs_f64();
                // Sensor samples that came before this joint state count for its period.
                let mut taken = Vec::new();
                if let Some(odometry) = &odometry {
                    while let Ok(Some((message, _))) = odometry.take() {
                        taken.push(("an odometry sample", bridge.odometry(&message, now)));
                    }
                }
                if let Some(imu) = &imu {
                    while let Ok(Some((message, _))) = imu.take() {
                        taken.push(("an IMU sample", bridge.imu(&message, now)));
                    }
                }
                for (subscription, topic) in wrenches.iter().zip(&wrench_topics) {
                    while let Ok(Some((message, _))) = subscription.take() {
                        taken.push(("a wrench sample", bridge.wrench(topic, &message, now)));
                    }
                }
                for (what, result) in taken {
                    if let Err(problem) = result {
                        bad_input.warn(|| format!("ignored {what}: {problem}"));
                    }
                }
                match bridge.joint_state(&state, written_at, now) {
                    Ok(out) => outputs.publish(out).await,
                    Err(problem) => bad_input.warn(|| format!("ignored a joint state on {joint_topic}: {problem}")),
                }
                if let Some(p) = pending.take_if(|p| bridge.latest_written_at().is_some_and(|at| at >= p.done_at)) {
                    let response = match bridge.begin(p.demo_id, p.done_at, wall_nanos(), clock.elapsed().as_secs_f64()) {
                        Ok(observation) => {
                            let values = observation.values.clone();
                            let _ = outputs.observation.async_publish(observation).await;
                            ResetResponse { success: true, message: String::new(), observation_dim: values.len() as u32, observations: values }
                        }
                        Err(message) => refused(message),
                    };
                    let _ = resets.async_send_response(p.id, response).await;
                }
            }
            Some(sample) = odometry_stream.next() => {
                let topic = parts.odometry.as_ref().map_or("", |p| p.topic.as_str());
                let taken = match sample {
                    Ok((message, _)) => bridge.odometry(&message, clock.elapsed().as_secs_f64()).map_err(|e| e.to_string()),
                    Err(e) => Err(format!("undecodable: {e:?}")),
                };
                if let Err(problem) = taken {
                    bad_input.warn(|| format!("ignored an odometry sample on {topic}: {problem}"));
                }
            }
            Some(sample) = imu_stream.next() => {
                let topic = parts.imu.as_ref().map_or("", |p| p.topic.as_str());
                let taken = match sample {
                    Ok((message, _)) => bridge.imu(&message, clock.elapsed().as_secs_f64()).map_err(|e| e.to_string()),
                    Err(e) => Err(format!("undecodable: {e:?}")),
                };
                if let Err(problem) = taken {
                    bad_input.warn(|| format!("ignored an IMU sample on {topic}: {problem}"));
                }
            }
            Some((k, sample)) = wrench_stream.next() => {
                let topic = &wrench_topics[k];
                let taken = match sample {
                    Ok((message, _)) => bridge.wrench(topic, &message, clock.elapsed().as_secs_f64()).map_err(|e| e.to_string()),
                    Err(e) => Err(format!("undecodable: {e:?}")),
                };
                if let Err(problem) = taken {
                    bad_input.warn(|| format!("ignored a wrench sample on {topic}: {problem}"));
                }
            }
            Some(sample) = heard_stream.next() => {
                if let Ok((command, info)) = sample {
                    if info.publisher_gid() != own_writer {
                        let written_at = info.source_timestamp().map_or_else(wall_nanos, |t| t.to_nanos());
                        bridge.heard_on_robot_topic(&command.data, written_at);
                    }
                }
            }
            Some(sample) = command_stream.next() => match sample {
                Ok((command, info)) => {
                    let written_at = info.source_timestamp().map(|t| t.to_nanos());
                    match bridge.command(&command.data, written_at, clock.elapsed().as_secs_f64()) {
                        Ok(Some(forward)) => outputs.send(&mut bridge, forward).await,
                        Ok(None) => {}
                        Err(rejection) => bad_input.warn(|| format!("rejected a command on {}: {rejection}", name(streaming::COMMAND))),
                    }
                }
                Err(e) => {
                    bridge.status.commands_received += 1;
                    bridge.status.commands_rejected += 1;
                    bad_input.warn(|| format!("dropped an undecodable command on {}: {e:?}", name(streaming::COMMAND)));
                }
            },
            Some(sample) = estop_stream.next() => match sample {
                Ok((stop, _)) => {
                    let latched = bridge.safety().latched();
                    if let Some(forward) = bridge.emergency_stop(stop.data) {
                        if !latched {
                            tracing::warn!("emergency stop on {estop_topic}: the safe command is latched until {} is called", name(leaf::CLEAR_EMERGENCY_STOP));
                        }
                        outputs.send(&mut bridge, forward).await;
                    }
                }
                Err(e) => bad_input.warn(|| format!("dropped an undecodable message on {estop_topic}: {e:?}")),
            },
            Some(request) = clear_stream.next() => match request {
                Ok((id, _)) => {
                    let cleared = bridge.clear_emergency_stop();
                    if cleared {
                        tracing::info!("emergency stop cleared by {}", name(leaf::CLEAR_EMERGENCY_STOP));
                    }
                    let message = if cleared { "cleared" } else { "no emergency stop was latched" };
                    let _ = clear.async_send_response(id, TriggerResponse { success: true, message: message.into() }).await;
                }
                Err(e) => bad_input.warn(|| format!("dropped an undecodable request to {}: {e:?}", name(leaf::CLEAR_EMERGENCY_STOP))),
            },
            Some(request) = reset_stream.next() => match request {
                Ok((id, request)) => {
                    if request.is_probe() {
                        let _ = resets.async_send_response(id, ResetResponse::probe_answer()).await;
                        continue;
                    }
                    let wait = Duration::from_secs_f64(args.reset_timeout);
                    let started = match demo_id_of(&request) {
                        Ok(_) if pending.is_some() => Err("a reset is already under way".to_owned()),
                        Ok(demo_id) => {
                            bridge.end_episode();
                            let retry_after = Duration::from_secs_f64(description.reset_retry_after_s);
                            robot_reset.call(&node, wait, retry_after).await.map(|()| demo_id).map_err(|m| format!("the robot's reset failed: {m}"))
                        }
                        Err(message) => Err(message),
                    };
                    match started {
                        Ok(demo_id) => pending = Some(PendingReset { id, demo_id, done_at: wall_nanos(), deadline: Instant::now() + wait }),
                        Err(message) => {
                            bridge.status.requests_rejected += 1;
                            bad_input.warn(|| format!("rejected a reset: {message}"));
                            let _ = resets.async_send_response(id, refused(message)).await;
                        }
                    }
                }
                Err(e) => {
                    bridge.status.requests_rejected += 1;
                    bad_input.warn(|| format!("dropped an undecodable reset request: {e:?}"));
                }
            },
        }
    }
    status_out.publish(&bridge, &node, &outputs.step_record).await;
    tracing::info!(
        "bridge done: {} steps in {} episodes; {} rate-limited commands, {} watchdog trips, {} emergency stops",
        bridge.status.steps,
        bridge.status.episodes,
        bridge.status.commands_rate_limited,
        bridge.status.watchdog_trips,
        bridge.status.emergency_stops
    );
    watch.check()?;
    Ok(())
}
