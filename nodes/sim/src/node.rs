//! The ROS 2 adapter: topics and services around the streaming and lockstep sims.

use std::future::Future;
use std::time::{Duration, Instant};

use anyhow::Result;
use ros2_client::{Context, Node, Publisher};
use tokio::time::MissedTickBehavior;
use wgail_msgs::builtin_interfaces::Time;
use wgail_msgs::geometry_msgs::WrenchStamped;
use wgail_msgs::nav_msgs::Odometry;
use wgail_msgs::rosgraph_msgs::Clock;
use wgail_msgs::sensor_msgs::JointState;
use wgail_msgs::std_msgs::{Float64MultiArray, Header};
use wgail_msgs::std_srvs::{Trigger, TriggerResponse};
use wgail_msgs::{EnvSpec, Observation, Reset, SimStatus, Step, StepRecord};
use wgail_ros::raw::wall_nanos;
use wgail_ros::topics::{self, sim as leaf};
use wgail_ros::{qos, RateLimitedWarning};

use crate::args::{Mode, SimArgs};
use crate::lockstep::LockstepSim;
use crate::stand_in::{self, StandIn};
use crate::streaming::{StreamingSim, Tick};

struct Outputs {
    step_record: Publisher<StepRecord>,
    step_record_readers: wgail_ros::MatchedReaders,
    status: Publisher<SimStatus>,
    last_status: (Instant, f64),
}

impl Outputs {
    async fn publish_records(&self, records: Vec<StepRecord>) {
        for record in records {
            let _ = self.step_record.async_publish(record).await;
        }
    }

    /// Publishes the counters, with the real-time factor achieved since the last status and the
    /// step records' matched readers (`node` made the publishers).
    async fn publish_status(&mut self, node: &Node, status: &SimStatus, sim_time_s: f64) {
        let (at, sim_then) = self.last_status;
        let wall = at.elapsed().as_secs_f64();
        let real_time_factor = if wall > 0.0 { (sim_time_s - sim_then) / wall } else { 0.0 };
        self.last_status = (Instant::now(), sim_time_s);
        let header = Header { stamp: Time::now(), frame_id: String::new() };
        let step_record_readers = self.step_record_readers.count(&self.step_record, node) as u32;
        let status = SimStatus { header, real_time_factor, step_record_readers, ..status.clone() };
        let _ = self.status.async_publish(status).await;
    }
}

/// The `<ns>/env_spec` message of an environment served in `mode` with `num_envs` copies.
pub fn env_spec_message(spec: &wgail_envs::EnvSpec, mode: Mode, num_envs: u32) -> EnvSpec {
    EnvSpec {
        header: Header { stamp: Time::now(), frame_id: String::new() },
        task: spec.task.id().to_owned(),
        mode: mode.as_str().to_owned(),
        num_envs,
        observation_names: spec.observation_names.clone(),
        action_names: spec.action_names.clone(),
        action_low: spec.action_low.clone(),
        action_high: spec.action_high.clone(),
        reward_term_names: spec.reward_term_names.clone(),
        control_period_s: spec.control_period_s,
        max_episode_steps: spec.max_episode_steps,
    }
}

/// Runs the sim node until `shutdown` completes.
pub async fn run(args: SimArgs, shutdown: impl Future<Output = ()>) -> Result<()> {
    args.validate().map_err(anyhow::Error::msg)?;
    let context = args.dds.config()?.context()?;
    let watch = wgail_ros::ParticipantWatch::new(&context);
    let served = serve(args, &context, watch.or_stopped(shutdown)).await;
    watch.check()?;
    served
}

async fn serve(args: SimArgs, context: &Context, shutdown: impl Future<Output = ()>) -> Result<()> {
    let mut node = wgail_ros::spinning_node(context, &args.namespace, "wgail_sim")?;
    if args.mode == Mode::Ros2Control {
        let robot = StandIn::new(args.task, args.seed, args.command_timeout)?;
        tracing::info!(
            "{} as a ros2_control stand-in on {} at {}x real time",
            args.task,
            args.namespace,
            args.real_time_factor
        );
        return run_stand_in(robot, &args, &mut node, shutdown).await;
    }
    let name = |l: &str| topics::under(&args.namespace, l);
    let outputs = Outputs {
        step_record: wgail_ros::publisher(&mut node, &name(leaf::STEP_RECORD), &qos::reliable_stream(1000))?,
        step_record_readers: wgail_ros::MatchedReaders::default(),
        status: wgail_ros::publisher(&mut node, &name(leaf::STATUS), &qos::reliable_stream(10))?,
        last_status: (Instant::now(), 0.0),
    };
    let env_spec = wgail_ros::publisher::<EnvSpec>(&mut node, &name(leaf::ENV_SPEC), &qos::latched())?;
    match args.mode {
        Mode::Streaming => {
            let sim = StreamingSim::new(args.task, args.seed, args.command_timeout, args.auto_reset)?;
            let _ = env_spec.async_publish(env_spec_message(sim.copy().env().spec(), args.mode, args.num_envs)).await;
            tracing::info!("{} streaming on {} at {}x real time", args.task, args.namespace, args.real_time_factor);
            run_streaming(sim, &args, &mut node, outputs, shutdown).await
        }
        Mode::Ros2Control => unreachable!("served above"),
        Mode::Lockstep => {
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            let sim = LockstepSim::new(args.task, args.num_envs, args.threads.unwrap_or(cores), args.seed)?;
            let _ =
                env_spec.async_publish(env_spec_message(sim.copies()[0].env().spec(), args.mode, args.num_envs)).await;
            tracing::info!("{} in lockstep on {} with {} copies", args.task, args.namespace, args.num_envs);
            run_lockstep(sim, &args, &mut node, outputs, shutdown).await
        }
    }
}

/// Commands and reset requests waiting at one tick are taken at most this many at a time, so a
/// flood cannot stall the control loop.
const MAX_INPUTS_PER_TICK: usize = 256;

async fn run_streaming(
    mut sim: StreamingSim,
    args: &SimArgs,
    node: &mut Node,
    mut outputs: Outputs,
    shutdown: impl Future<Output = ()>,
) -> Result<()> {
    let name = |l: &str| topics::under(&args.namespace, l);
    let commands = wgail_ros::subscription::<Float64MultiArray>(node, &name(leaf::COMMAND), &qos::reliable_stream(10))?;
    let resets = wgail_ros::server::<Reset>(node, &name(leaf::RESET))?;
    let observation = wgail_ros::publisher::<Observation>(node, &name(leaf::OBSERVATION), &qos::reliable_stream(10))?;
    let joint_states = wgail_ros::publisher::<JointState>(node, &name(leaf::JOINT_STATES), &qos::reliable_stream(10))?;
    let clock = wgail_ros::publisher::<Clock>(node, topics::CLOCK, &qos::reliable_stream(10))?;

    let period = sim.copy().env().spec().control_period_s / args.real_time_factor;
    let mut ticks = tokio::time::interval(Duration::from_secs_f64(period));
    ticks.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let mut status_ticks = tokio::time::interval(Duration::from_secs(1));
    let mut bad_input = RateLimitedWarning::new();
    tokio::pin!(shutdown);
    let _ = observation.async_publish(sim.copy().observation_msg()).await;
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = status_ticks.tick() => outputs.publish_status(node, &sim.status, sim.copy().sim_time_s()).await,
            _ = ticks.tick() => {
                for _ in 0..MAX_INPUTS_PER_TICK {
                    match commands.take() {
                        Ok(Some((command, info))) => {
                            let written_at = info.source_timestamp().map(|t| t.to_nanos());
                            if let Err(rejection) = sim.command(&command.data, written_at) {
                                bad_input.warn(|| format!("rejected a command on {}: {rejection}", name(leaf::COMMAND)));
                            }
                        }
                        Ok(None) => break,
                        Err(e) => {
                            sim.status.commands_received += 1;
                            sim.status.commands_rejected += 1;
                            bad_input.warn(|| format!("dropped an undecodable command on {}: {e:?}", name(leaf::COMMAND)));
                        }
                    }
                }
                for _ in 0..MAX_INPUTS_PER_TICK {
                    match resets.receive_request() {
                        Ok(Some((id, request))) => {
                            let response = sim.reset(&request, wall_nanos());
                            if !response.success && !request.is_probe() {
                                bad_input.warn(|| format!("rejected a reset: {}", response.message));
                            }
                            let _ = resets.async_send_response(id, response).await;
                            let _ = observation.async_publish(sim.copy().observation_msg()).await;
                        }
                        Ok(None) => break,
                        Err(e) => {
                            sim.status.requests_rejected += 1;
                            bad_input.warn(|| format!("dropped an undecodable reset request: {e:?}"));
                        }
                    }
                }
                match sim.tick(wall_nanos()) {
                    Tick::Stepped(record) => {
                        outputs.publish_records(vec![record]).await;
                        let copy = sim.copy();
                        let _ = observation.async_publish(copy.observation_msg()).await;
                        let _ = joint_states.async_publish(copy.joint_state_msg()).await;
                        let now = Time::from_nanos((copy.sim_time_s() * 1e9).round() as u64);
                        let _ = clock.async_publish(Clock { clock: now }).await;
                    }
                    Tick::AutoReset => {
                        let _ = observation.async_publish(sim.copy().observation_msg()).await;
                    }
                    Tick::Waiting => {}
                }
            }
        }
    }
    outputs.publish_status(node, &sim.status, sim.copy().sim_time_s()).await;
    Ok(())
}

async fn run_stand_in(
    mut robot: StandIn,
    args: &SimArgs,
    node: &mut Node,
    shutdown: impl Future<Output = ()>,
) -> Result<()> {
    let name = |l: &str| topics::under(&args.namespace, l);
    let command_topic = name(&stand_in::command_leaf(&args.controller));
    let commands = wgail_ros::subscription::<Float64MultiArray>(node, &command_topic, &qos::reliable_stream(10))?;
    let resets = wgail_ros::server::<Trigger>(node, &name(stand_in::RESET))?;
    let joint_states =
        wgail_ros::publisher::<JointState>(node, &name(stand_in::JOINT_STATES), &qos::reliable_stream(10))?;
    let clock = wgail_ros::publisher::<Clock>(node, topics::CLOCK, &qos::reliable_stream(10))?;
    let odometry = match robot.odometry() {
        Some(_) => Some(wgail_ros::publisher::<Odometry>(node, &name(stand_in::ODOMETRY), &qos::sensor_data())?),
        None => None,
    };
    let wrenches = robot
        .contact_wrenches()
        .iter()
        .map(|(body, _)| {
            let topic = name(&stand_in::contact_wrench_leaf(body));
            wgail_ros::publisher::<WrenchStamped>(node, &topic, &qos::sensor_data())
        })
        .collect::<Result<Vec<_>, _>>()?;

    let period = robot.env().spec().control_period_s / args.real_time_factor;
    let mut ticks = tokio::time::interval(Duration::from_secs_f64(period));
    ticks.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let mut bad_input = RateLimitedWarning::new();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = ticks.tick() => {
                for _ in 0..MAX_INPUTS_PER_TICK {
                    match commands.take() {
                        Ok(Some((command, info))) => {
                            let written_at = info.source_timestamp().map(|t| t.to_nanos());
                            if let Err(rejection) = robot.command(&command.data, written_at) {
                                bad_input.warn(|| format!("rejected a command on {command_topic}: {rejection}"));
                            }
                        }
                        Ok(None) => break,
                        Err(e) => bad_input.warn(|| format!("dropped an undecodable command on {command_topic}: {e:?}")),
                    }
                }
                for _ in 0..MAX_INPUTS_PER_TICK {
                    match resets.receive_request() {
                        Ok(Some((id, _))) => {
                            robot.reset(wall_nanos());
                            let response = TriggerResponse { success: true, message: String::new() };
                            let _ = resets.async_send_response(id, response).await;
                        }
                        Ok(None) => break,
                        Err(e) => bad_input.warn(|| format!("dropped an undecodable reset request: {e:?}")),
                    }
                }
                // Joint states go out every period, as a joint_state_broadcaster's do; while step 0
                // waits for its command they repeat the same stamp.
                if robot.tick() {
                    let now = Time::from_nanos((robot.joint_state().header.stamp.as_nanos()) as u64);
                    let _ = clock.async_publish(Clock { clock: now }).await;
                }
                // The period's other sensors first, so a bridge has them when its joint state comes.
                if let (Some(publisher), Some(message)) = (&odometry, robot.odometry()) {
                    let _ = publisher.async_publish(message).await;
                }
                for (publisher, (_, message)) in wrenches.iter().zip(robot.contact_wrenches()) {
                    let _ = publisher.async_publish(message).await;
                }
                let _ = joint_states.async_publish(robot.joint_state()).await;
            }
        }
    }
    tracing::info!(
        "stand-in done: {} steps, {} commands ({} rejected, {} clipped, {} late, {} timeouts)",
        robot.status.steps,
        robot.status.commands_received,
        robot.status.commands_rejected,
        robot.status.commands_clipped,
        robot.status.commands_late,
        robot.status.command_timeouts
    );
    Ok(())
}

async fn run_lockstep(
    mut sim: LockstepSim,
    args: &SimArgs,
    node: &mut Node,
    mut outputs: Outputs,
    shutdown: impl Future<Output = ()>,
) -> Result<()> {
    let name = |l: &str| topics::under(&args.namespace, l);
    let resets = wgail_ros::server::<Reset>(node, &name(leaf::RESET))?;
    let steps = wgail_ros::server::<Step>(node, &name(leaf::STEP))?;
    let mut status_ticks = tokio::time::interval(Duration::from_secs(1));
    let mut bad_input = RateLimitedWarning::new();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = status_ticks.tick() => outputs.publish_status(node, &sim.status, sim.copies()[0].sim_time_s()).await,
            request = resets.async_receive_request() => match request {
                Ok((id, request)) => {
                    let response = sim.reset(&request);
                    if !response.success && !request.is_probe() {
                        bad_input.warn(|| format!("rejected a reset: {}", response.message));
                    }
                    let _ = resets.async_send_response(id, response).await;
                }
                Err(e) => {
                    sim.status.requests_rejected += 1;
                    bad_input.warn(|| format!("dropped an undecodable reset request: {e:?}"));
                }
            },
            request = steps.async_receive_request() => match request {
                Ok((id, request)) => {
                    let mut records = Vec::with_capacity(sim.copies().len());
                    let response = sim.step(&request, &mut records);
                    if !response.success && !request.is_probe() {
                        bad_input.warn(|| format!("rejected a step: {}", response.message));
                    }
                    let _ = steps.async_send_response(id, response).await;
                    outputs.publish_records(records).await;
                }
                Err(e) => {
                    sim.status.requests_rejected += 1;
                    bad_input.warn(|| format!("dropped an undecodable step request: {e:?}"));
                }
            },
        }
    }
    outputs.publish_status(node, &sim.status, sim.copies()[0].sim_time_s()).await;
    Ok(())
}
