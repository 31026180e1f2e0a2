//! The ROS 2 adapter: the sim's env spec, reset service, observations and step records in;
//! commands and episode events out.

use std::collections::HashMap;
use std::future::Future;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Result};
use futures::{FutureExt, StreamExt};
use rand::RngExt;
use ros2_client::{MessageInfo, Publisher, Subscription};
use wgail_msgs::builtin_interfaces::Time;
use wgail_msgs::std_msgs::Header;
use wgail_msgs::{EpisodeEvent, Observation, ResetRequest, SimStatus, StepRecord};
use wgail_rl::skill::Skill;
use wgail_ros::topics::sim as leaf;
use wgail_ros::{qos, RateLimitedWarning};
use wgail_streaming::{screen_sample, StreamingClient};

use crate::args::OperatorArgs;
use crate::demo::{DemoLog, DemoOutcome, DemoSummary, OperatorSummary};
use crate::imperfection::ImperfectOperator;

/// What [`run_with_progress`] reports as it goes.
#[derive(Debug)]
pub enum Progress<'a> {
    /// A command went out for `step` of demonstration `demo` (counted from 0).
    Acted { demo: usize, step: u64 },
    /// Demonstration `demo` ended.
    Ended { demo: usize, summary: &'a DemoSummary },
}

/// The operator's side of the sim's interface (`msgs/README.md`): a driver's, plus the
/// episode events that mark its demonstrations and the sim's status.
struct Graph {
    sim: StreamingClient,
    events: Publisher<EpisodeEvent>,
    status: Subscription<SimStatus>,
}

impl Graph {
    fn new(args: &OperatorArgs) -> Result<Graph> {
        let mut sim = StreamingClient::new(&args.dds, &args.namespace, "wgail_operator")?;
        if let Some(topic) = &args.command_topic {
            sim = sim.commanding_on(topic)?;
        }
        let events_topic = sim.name(leaf::EPISODE_EVENTS);
        let events = wgail_ros::publisher(&mut sim.node, &events_topic, &qos::reliable_stream(100))?;
        let status_topic = sim.name(leaf::STATUS);
        let status = wgail_ros::subscription(&mut sim.node, &status_topic, &qos::reliable_stream(10))?;
        Ok(Graph { sim, events, status })
    }

    fn name(&self, leaf: &str) -> String {
        self.sim.name(leaf)
    }

    /// Waits until a recorder (anything) subscribes to the episode events and the step records,
    /// and the sim has matched those readers of its step records as well.
    async fn find_recorder(&self, wait: Duration) -> Result<()> {
        let started = Instant::now();
        let (events, records) = (self.name(leaf::EPISODE_EVENTS), self.name(leaf::STEP_RECORD));
        let missing = || {
            anyhow!("no recorder: nothing subscribed to {events} and {records} within {wait:?} (start `wgail record`, or leave out --wait-for-recorder)")
        };
        if !wgail_ros::matched_within(wait, || self.events.wait_for_subscription(&self.sim.node)).await {
            return Err(missing());
        }
        if !self.sim.wait_for_reader(&records, wait.saturating_sub(started.elapsed())).await {
            return Err(missing());
        }
        let left = wait.saturating_sub(started.elapsed());
        // Its own reader of the step records counts too.
        Ok(wgail_streaming::wait_for_sim_to_match_readers(
            &self.sim.context,
            &self.status,
            &self.sim.namespace,
            1,
            left,
        )
        .await?)
    }
}

/// How long an operator stays after its last episode event, so a late-matched recorder gets it.
/// Acknowledgments would end the wait exactly, but ros2-client's `Publisher` does not expose them.
const EVENT_DELIVERY_GRACE: Duration = Duration::from_secs(5);

/// How often an operator that waited for a recorder checks that one still listens.
const RECORDER_CHECK_PERIOD: Duration = Duration::from_millis(500);

/// Why a demonstration's loop stopped.
enum Ending {
    Episode(DemoOutcome),
    StepLimit,
    Stale,
    Shutdown,
    /// Nothing subscribes to the episode events any more (with --wait-for-recorder).
    RecorderGone,
}

/// A demonstration whose reset the sim has taken.
struct Started {
    demo_id: String,
    seed: u64,
}

/// Runs the operator until its demonstrations are given or `shutdown` completes.
pub async fn run(args: OperatorArgs, shutdown: impl Future<Output = ()>) -> Result<OperatorSummary> {
    run_with_progress(args, shutdown, &mut |_| {}).await
}

/// [`run`], reporting each command and each finished demonstration to `on_progress`.
pub async fn run_with_progress(
    args: OperatorArgs,
    shutdown: impl Future<Output = ()>,
    on_progress: &mut (dyn FnMut(Progress<'_>) + Send),
) -> Result<OperatorSummary> {
    args.validate().map_err(anyhow::Error::msg)?;
    let skill = Skill::load(&args.checkpoint)?;
    let graph = Graph::new(&args)?;
    let watch = wgail_ros::ParticipantWatch::new(&graph.sim.context);
    let shutdown = watch.or_stopped(shutdown);
    let wait = Duration::from_secs_f64(args.discovery_timeout);
    let spec = graph.sim.find_sim(wait).await?;
    skill.check_against(&spec, &args.namespace)?;
    if args.wait_for_recorder {
        graph.find_recorder(wait).await?;
    }
    // The sim truncates by itself at its episode limit; below it the operator cuts and resets.
    let episode_limit = (spec.max_episode_steps > 0).then_some(u64::from(spec.max_episode_steps));
    let step_limit = args.max_steps.or(episode_limit).unwrap_or(u64::MAX);
    let sim_stops_at_limit = episode_limit.is_some_and(|limit| step_limit >= limit);
    let until_pairs = args.min_pairs.map_or(String::new(), |pairs| format!(", and on until they hold {pairs} pairs"));
    tracing::info!(
        "{} drives {} ({}) with {}: {} demonstration(s) of at most {} steps{until_pairs}",
        args.operator_name,
        args.namespace,
        spec.task,
        args.checkpoint.display(),
        args.demos,
        step_limit
    );

    let mut state = OperatorState {
        args: &args,
        skill: &skill,
        graph: &graph,
        logs: Vec::new(),
        index_of: HashMap::new(),
        bad_observations: 0,
        bad_input: RateLimitedWarning::new(),
        last_stamp: Time::default(),
    };
    let mut observation_stream = Box::pin(graph.sim.observations.async_stream());
    let mut record_stream = Box::pin(graph.sim.records.async_stream());
    let shutdown = shutdown.fuse();
    tokio::pin!(shutdown);
    let stale = Duration::from_secs_f64(args.stale_timeout);
    let mut prepared: Option<Started> = None;
    let events_topic = graph.name(leaf::EPISODE_EVENTS);
    let mut recorder_check = tokio::time::interval(RECORDER_CHECK_PERIOD);
    recorder_check.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);

    // Pairs of the demonstrations given so far, as their step records count them.
    let mut pairs_given = 0u64;
    let mut demo = 0usize;
    'demos: while args.wants_another(demo, pairs_given) {
        let started = match prepared.take() {
            Some(started) => started,
            None => tokio::select! {
                started = state.start(demo, wait) => started?,
                _ = &mut shutdown => break 'demos,
            },
        };
        state.publish_event(EpisodeEvent::START, &started.demo_id, format!("seed {}", started.seed)).await?;
        let current = state.logs.len();
        state.index_of.insert(started.demo_id.clone(), current);
        state.logs.push(DemoLog::new(started.demo_id.clone(), started.seed, step_limit));
        let mut hand =
            ImperfectOperator::new(args.imperfection.model(), &spec.action_low, &spec.action_high, started.seed)?;
        if !args.imperfection.mean_action {
            hand = hand.sampling_skill(&skill.action_std());
        }
        let mut next_step = 0u64;
        let mut last_progress = Instant::now();

        let ending = loop {
            tokio::select! {
                _ = &mut shutdown => break Ending::Shutdown,
                Some(sample) = record_stream.next() => {
                    if let Some((index, record)) = state.attribute(sample) {
                        if index == current {
                            last_progress = Instant::now();
                            if record.terminated {
                                break Ending::Episode(DemoOutcome::Terminated);
                            }
                            if record.truncated {
                                break Ending::Episode(DemoOutcome::Truncated);
                            }
                        }
                    }
                }
                Some(sample) = observation_stream.next() => {
                    // Act on the newest observation of this demonstration; older ones are moot, and
                    // a terminal one takes no command (its step record ends the demonstration).
                    let waiting = std::iter::from_fn(|| graph.sim.observations.take().transpose()).take(256);
                    let mut batch: Vec<Observation> = std::iter::once(sample)
                        .chain(waiting)
                        .filter_map(|sample| state.screen(sample))
                        .filter(|o| o.demo_id == started.demo_id && o.step >= next_step && !o.terminal)
                        .collect();
                    batch.sort_by_key(|o| o.step);
                    let Some(observation) = batch.pop() else { continue };
                    last_progress = Instant::now();
                    let intended = skill.intended_action(&observation.values);
                    // The model draws once per step below the limit, acted on or not, each with
                    // its own observation where it came, so the demonstration follows from its seed.
                    while next_step < observation.step.min(step_limit) {
                        let unsent = match batch.iter().find(|o| o.step == next_step) {
                            Some(skipped) => hand.act(&skill.intended_action(&skipped.values)),
                            None => hand.act(&intended),
                        };
                        state.logs[current].superseded(next_step, &unsent);
                        next_step += 1;
                    }
                    if observation.step >= step_limit {
                        if sim_stops_at_limit {
                            continue; // the truncating step record ends it
                        }
                        break Ending::StepLimit;
                    }
                    let action = hand.act(&intended);
                    graph.sim.publish_command(action.values.clone()).await?;
                    state.logs[current].commanded(observation.step, &action);
                    next_step = observation.step + 1;
                    on_progress(Progress::Acted { demo, step: observation.step });
                }
                _ = tokio::time::sleep_until((last_progress + stale).into()) => break Ending::Stale,
                _ = recorder_check.tick(), if args.wait_for_recorder => {
                    if graph.sim.remote_readers(&events_topic) == 0 {
                        break Ending::RecorderGone;
                    }
                }
            }
        };

        let demo_id = started.demo_id.clone();
        match ending {
            Ending::Episode(outcome) => {
                state.logs[current].finish(outcome);
                state.publish_event(EpisodeEvent::END, &demo_id, String::new()).await?;
            }
            Ending::StepLimit => {
                state.logs[current].finish(DemoOutcome::StepLimit);
                // The sim steps on until a reset reaches it, so reset before anything else.
                if args.wants_another(demo + 1, pairs_given + step_limit) {
                    prepared = Some(tokio::select! {
                        started = state.start(demo + 1, wait) => started?,
                        _ = &mut shutdown => {
                            state.park().await;
                            state.publish_event(EpisodeEvent::END, &demo_id, String::new()).await?;
                            on_progress(Progress::Ended { demo, summary: &state.logs[current].summary });
                            break 'demos;
                        }
                    });
                } else {
                    state.park().await;
                }
                state.publish_event(EpisodeEvent::END, &demo_id, String::new()).await?;
            }
            Ending::Stale => {
                let note = format!("no observation for {} s", args.stale_timeout);
                tracing::warn!("aborting {demo_id}: {note}");
                state.logs[current].finish(DemoOutcome::Aborted(note.clone()));
                state.publish_event(EpisodeEvent::ABORT, &demo_id, note).await?;
            }
            Ending::RecorderGone => {
                let note = format!("the recorder went away: nothing subscribes to {events_topic} any more");
                state.logs[current].finish(DemoOutcome::Aborted(note.clone()));
                state.park().await;
                on_progress(Progress::Ended { demo, summary: &state.logs[current].summary });
                return Err(anyhow!(
                    "{note}; stopped in {demo_id}, demonstration {} of {}, so that no more go unrecorded",
                    demo + 1,
                    args.demos
                ));
            }
            Ending::Shutdown => {
                let note = "the operator was shut down".to_owned();
                state.logs[current].finish(DemoOutcome::Aborted(note.clone()));
                state.park().await;
                state.publish_event(EpisodeEvent::ABORT, &demo_id, note).await?;
                on_progress(Progress::Ended { demo, summary: &state.logs[current].summary });
                break 'demos;
            }
        }
        let summary = &state.logs[current].summary;
        tracing::info!(
            "{demo_id} (seed {}) ended: {}, after {} commands ({} mistakes)",
            summary.seed,
            summary.outcome.as_ref().map_or("running".into(), ToString::to_string),
            summary.commands,
            summary.mistake_steps
        );
        on_progress(Progress::Ended { demo, summary });
        pairs_given += state.logs[current].pairs();
        demo += 1;
    }

    // The last step records may still be on their way; wait for them, briefly. And stay a
    // while for the last event: a recorder whose side of the match came after ours fetches it
    // from our writer only while this participant lives (ros2-client shows no acknowledgments).
    let ended = Instant::now();
    let deadline = ended + EVENT_DELIVERY_GRACE + Duration::from_secs(1);
    let mut last_record = ended;
    while Instant::now() < deadline {
        let quiet = last_record.elapsed() > Duration::from_millis(200);
        let delivered = state.logs.is_empty() || ended.elapsed() >= EVENT_DELIVERY_GRACE;
        if quiet && delivered && state.logs.iter().all(DemoLog::complete) {
            break;
        }
        tokio::select! {
            Some(sample) = record_stream.next() => {
                if state.attribute(sample).is_some() {
                    last_record = Instant::now();
                }
            }
            _ = tokio::time::sleep(Duration::from_millis(50)) => {}
        }
    }
    let summary = OperatorSummary {
        operator_name: args.operator_name.clone(),
        demos: state.logs.into_iter().map(|log| log.summary).collect(),
        bad_observations: state.bad_observations,
    };
    tracing::info!("{summary}");
    watch.check()?;
    Ok(summary)
}

/// What the demonstrations loop keeps between samples.
struct OperatorState<'a> {
    args: &'a OperatorArgs,
    skill: &'a Skill,
    graph: &'a Graph,
    logs: Vec<DemoLog>,
    index_of: HashMap<String, usize>,
    bad_observations: u64,
    bad_input: RateLimitedWarning,
    /// Sim time of the latest observation, for the episode events' stamps.
    last_stamp: Time,
}

impl OperatorState<'_> {
    /// Resets the sim into demonstration `demo`, with its seed and a fresh demo id.
    async fn start(&self, demo: usize, wait: Duration) -> Result<Started> {
        let seed = self.args.seed.wrapping_add(demo as u64);
        let demo_id = format!("{}-{:08x}", self.args.operator_name, rand::rng().random::<u32>());
        let request = ResetRequest { env_indices: vec![], seeds: vec![seed], demo_ids: vec![demo_id.clone()] };
        self.graph.sim.call_reset(request, wait).await?;
        Ok(Started { demo_id, seed })
    }

    /// Resets the sim out of the demonstration just ended (see [`StreamingClient::park`]).
    async fn park(&self) {
        self.graph.sim.park().await;
    }

    async fn publish_event(&self, kind: u8, demo_id: &str, note: String) -> Result<()> {
        let event = EpisodeEvent {
            header: Header { stamp: self.last_stamp, frame_id: String::new() },
            kind,
            demo_id: demo_id.to_owned(),
            operator_name: self.args.operator_name.clone(),
            has_confidence: self.args.confidence.is_some(),
            confidence: self.args.confidence.unwrap_or(0.0),
            note,
        };
        self.graph
            .events
            .async_publish(event)
            .await
            .map_err(|e| anyhow!("publishing on {}: {e:?}", self.graph.name(leaf::EPISODE_EVENTS)))
    }

    /// An observation that can be acted on, or `None` for bad input (counted, and logged at
    /// most once a second).
    fn screen<E: std::fmt::Debug>(&mut self, sample: Result<(Observation, MessageInfo), E>) -> Option<Observation> {
        let topic = self.graph.name(leaf::OBSERVATION);
        match screen_sample(sample, self.skill.policy.observation_dim(), &topic) {
            Ok(observation) => {
                self.last_stamp = observation.header.stamp;
                Some(observation)
            }
            Err(problem) => {
                self.bad_observations += 1;
                self.bad_input.warn(|| problem);
                None
            }
        }
    }

    /// Counts a step record against the demonstration it names; returns it with its index
    /// when it is one of ours.
    fn attribute<E: std::fmt::Debug>(
        &mut self,
        sample: Result<(StepRecord, MessageInfo), E>,
    ) -> Option<(usize, StepRecord)> {
        match sample {
            Ok((record, _)) => {
                let index = *self.index_of.get(&record.demo_id)?;
                self.logs[index].recorded(record.step, &record.action_commanded);
                Some((index, record))
            }
            Err(e) => {
                let topic = self.graph.name(leaf::STEP_RECORD);
                self.bad_input.warn(|| format!("dropped an undecodable step record on {topic}: {e:?}"));
                None
            }
        }
    }
}
