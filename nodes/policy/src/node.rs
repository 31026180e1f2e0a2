//! The ROS 2 adapter: the sim's env spec, observations and step records in; commands out.

use std::future::Future;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use futures::{FutureExt, StreamExt};
use wgail_msgs::{EnvSpec, Observation, ResetRequest, StepRecord};
use wgail_ros::topics::sim as leaf;
use wgail_ros::RateLimitedWarning;

use wgail_rl::skill::Skill;
use wgail_streaming::{screen_sample, StreamingClient};

use crate::args::PolicyArgs;
use crate::evaluation::{EpisodeEnd, EpisodeResult, EpisodeTally, Evaluation};
use crate::guard::{CommandGuard, Freshness};

/// Drives the sim until the episodes are done or `shutdown` completes; returns the evaluation.
/// An error after some episodes still writes what was evaluated to `--out`.
pub async fn run(args: PolicyArgs, shutdown: impl Future<Output = ()>) -> Result<Evaluation> {
    args.validate().map_err(anyhow::Error::msg)?;
    let skill = Skill::load_latest(&args.checkpoint)?;
    let client = StreamingClient::new(&args.dds, &args.namespace, "wgail_policy")?;
    let watch = wgail_ros::ParticipantWatch::new(&client.context);
    let wait = Duration::from_secs_f64(args.discovery_timeout);
    let shutdown = watch.or_stopped(shutdown).fuse();
    tokio::pin!(shutdown);
    let spec = tokio::select! {
        spec = client.find_sim(wait) => spec?,
        _ = &mut shutdown => {
            watch.check()?;
            tracing::info!("shut down before the sim on {} was found", args.namespace);
            return Ok(Evaluation::empty(&skill.checkpoint, skill.task.id(), &args.namespace));
        }
    };
    skill.check_against(&spec, &args.namespace)?;
    tracing::info!(
        "driving {} ({}) with {}{}",
        args.namespace,
        spec.task,
        skill.checkpoint.display(),
        if args.episodes > 0 { format!(" for {} episode(s)", args.episodes) } else { " until shut down".into() }
    );

    let mut driver = Driver::new(&args, &skill, &client, &spec);
    let driven = driver.drive(wait, &mut shutdown).await;
    let evaluation = driver.evaluation(&spec);
    if let Some(path) = &args.out {
        write_evaluation(path, &evaluation)?;
    }
    watch.check()?;
    driven.map(|()| evaluation)
}

/// Writes an evaluation as pretty JSON.
pub fn write_evaluation(path: &Path, evaluation: &Evaluation) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let text = serde_json::to_string_pretty(evaluation)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing the evaluation to {}", path.display()))
}

/// What the driving loop keeps between samples.
struct Driver<'a> {
    args: &'a PolicyArgs,
    skill: &'a Skill,
    client: &'a StreamingClient,
    guard: CommandGuard,
    /// The episode being driven; with --episodes, the one this node reset into.
    current: Option<EpisodeTally>,
    /// The lowest step still to answer in the current episode.
    next_step: u64,
    /// The step whose observation cuts an episode (--max-steps), unless the sim truncates first.
    step_limit: Option<u64>,
    /// Set once the limit's observation came: the episode ends with the record before it.
    cutting: bool,
    /// The episode that ended last and the step of its final observation.
    ended: Option<(String, u64)>,
    /// The latest episode's terminal observation came (cleared when an episode begins).
    terminal_seen: bool,
    /// The next episode's first observation, held until the current episode's last record
    /// comes (the two topics are not ordered with each other; the sim waits for step 0).
    deferred: Option<Observation>,
    results: Vec<EpisodeResult>,
    commands: u64,
    bad_observations: u64,
    bad_input: RateLimitedWarning,
}

impl<'a> Driver<'a> {
    fn new(args: &'a PolicyArgs, skill: &'a Skill, client: &'a StreamingClient, spec: &EnvSpec) -> Driver<'a> {
        // The sim truncates by itself at its episode limit; below it this node cuts and resets.
        let episode_limit = (spec.max_episode_steps > 0).then_some(u64::from(spec.max_episode_steps));
        let step_limit = args.max_steps.filter(|&limit| episode_limit.is_none_or(|episode| limit < episode));
        Driver {
            args,
            skill,
            client,
            guard: CommandGuard::new(&spec.action_low, &spec.action_high, Duration::from_secs_f64(args.stale_timeout)),
            current: None,
            next_step: 0,
            step_limit,
            cutting: false,
            ended: None,
            terminal_seen: false,
            deferred: None,
            results: Vec::new(),
            commands: 0,
            bad_observations: 0,
            bad_input: RateLimitedWarning::new(),
        }
    }

    fn resetting(&self) -> bool {
        self.args.episodes > 0
    }

    async fn drive(&mut self, wait: Duration, shutdown: &mut (impl Future<Output = ()> + Unpin)) -> Result<()> {
        let client = self.client;
        let mut observations = Box::pin(client.observations.async_stream());
        let mut records = Box::pin(client.records.async_stream());
        loop {
            if self.resetting() && self.current.is_none() {
                let done = self.results.len();
                if done == self.args.episodes {
                    return Ok(());
                }
                tokio::select! {
                    started = self.start(done, wait) => started?,
                    _ = &mut *shutdown => return Ok(()),
                }
            }
            let deadline = self.guard.deadline();
            tokio::select! {
                _ = &mut *shutdown => {
                    let park = self.resetting();
                    self.finish_current(EpisodeEnd::Shutdown, park).await;
                    return Ok(());
                }
                Some(sample) = records.next() => match sample {
                    Ok((record, _)) => self.on_record(&record).await?,
                    Err(e) => {
                        let topic = client.name(leaf::STEP_RECORD);
                        self.bad_input.warn(|| format!("dropped an undecodable step record on {topic}: {e:?}"));
                    }
                },
                Some(sample) = observations.next() => {
                    // Act on the newest observation of the episode; older ones are moot, the sim stepped past them.
                    let waiting = std::iter::from_fn(|| client.observations.take().transpose()).take(256);
                    let screened: Vec<Observation> = std::iter::once(sample).chain(waiting).filter_map(|s| self.screen(s)).collect();
                    // The topic keeps order: what came before a terminal observation is of an ended episode.
                    let terminal = screened.iter().rposition(|o| o.terminal);
                    self.terminal_seen |= terminal.is_some();
                    let fresh = screened.into_iter().skip(terminal.map_or(0, |i| i + 1));
                    let newest = fresh.filter(|o| self.to_answer(o)).max_by_key(|o| o.step);
                    match newest {
                        // The next episode's first observation waits for the last record of this one.
                        Some(observation) if self.awaits_last_record() => self.deferred = Some(observation),
                        Some(observation) => self.act(observation).await?,
                        None => {}
                    }
                }
                _ = tokio::time::sleep_until(deadline.unwrap_or_else(Instant::now).into()), if deadline.is_some() => {
                    if let Some(Freshness::WentStale { for_ }) = self.guard.check(Instant::now()) {
                        let topic = client.name(leaf::OBSERVATION);
                        let of = self.current.as_ref().filter(|_| self.resetting()).map_or(String::new(), |t| format!(" of {}", t.demo_id()));
                        tracing::warn!("no observation{of} on {topic} for {:.1} s: stopped commanding", for_.as_secs_f64());
                        if self.resetting() {
                            self.finish_current(EpisodeEnd::Stale, false).await;
                        }
                    }
                }
            }
        }
    }

    /// Resets the sim into episode `k`, with its seed and a demo id of its own.
    async fn start(&mut self, k: usize, wait: Duration) -> Result<()> {
        let seed = self.args.seed.wrapping_add(k as u64);
        let demo_id = format!("policy-{k:04}-{seed}");
        let request = ResetRequest { env_indices: vec![], seeds: vec![seed], demo_ids: vec![demo_id.clone()] };
        self.client.call_reset(request, wait).await?;
        self.begin(demo_id, Some(seed));
        self.guard.rearm(Instant::now());
        Ok(())
    }

    fn begin(&mut self, demo_id: String, seed: Option<u64>) {
        self.current = Some(EpisodeTally::new(demo_id, seed));
        self.next_step = 0;
        self.cutting = false;
        self.terminal_seen = false;
    }

    /// Following the sim, the current episode's terminal observation came but not its last record.
    fn awaits_last_record(&self) -> bool {
        !self.resetting() && self.terminal_seen && self.current.is_some()
    }

    /// Ends the current episode, if any; `park` resets the sim out of it when the sim would
    /// otherwise step on in it.
    async fn finish_current(&mut self, end: EpisodeEnd, park: bool) {
        if self.conclude(end) && park {
            self.client.park().await;
        }
    }

    /// Ends the current episode, if any, as `end`; returns whether there was one.
    fn conclude(&mut self, end: EpisodeEnd) -> bool {
        let Some(tally) = self.current.take() else { return false };
        let result = tally.finish(end);
        tracing::info!(
            "{} ended ({:?}) after {} steps: return {:.1}, final x {:.2}",
            result.demo_id,
            result.end,
            result.steps,
            result.episode_return,
            result.final_x
        );
        self.ended = Some((result.demo_id.clone(), self.next_step.max(result.steps)));
        self.results.push(result);
        true
    }

    fn screen<E: std::fmt::Debug>(
        &mut self,
        sample: Result<(Observation, ros2_client::MessageInfo), E>,
    ) -> Option<Observation> {
        let topic = self.client.name(leaf::OBSERVATION);
        match screen_sample(sample, self.skill.policy.observation_dim(), &topic) {
            Ok(observation) => Some(observation),
            Err(problem) => {
                self.bad_observations += 1;
                self.bad_input.warn(|| problem);
                None
            }
        }
    }

    /// Whether an observation gets an answer: one of the episode driven, not yet answered, or,
    /// without resets of its own, any but those of an episode that ended. A terminal
    /// observation never does: no step follows it.
    fn to_answer(&self, observation: &Observation) -> bool {
        if self.cutting || observation.terminal {
            return false;
        }
        let current = self.current.as_ref().filter(|t| t.demo_id() == observation.demo_id);
        if self.resetting() {
            return current.is_some() && observation.step >= self.next_step;
        }
        // Before the ended episode's terminal observation, its own still come: not a new episode's.
        let stale_of_ended = self.current.is_none()
            && !self.terminal_seen
            && observation.step > 0
            && self.ended.as_ref().is_some_and(|(id, _)| *id == observation.demo_id);
        current.map_or(!stale_of_ended, |_| observation.step >= self.next_step || observation.step == 0)
    }

    /// Without resets of its own, the node follows the sim: a new demo id, or a step count that
    /// starts over, begins a new episode (and cuts the one before, if it had not ended). Here
    /// for an observation to answer: a step 0 after answers is a new episode's.
    fn follow(&mut self, demo_id: &str, step: u64) {
        let same = self.current.as_ref().is_some_and(|t| t.demo_id() == demo_id) && !(step == 0 && self.next_step > 0);
        if !self.resetting() && !same {
            self.start_following(demo_id);
        }
    }

    /// [`Driver::follow`] for a step record, which may come before its episode's first answer:
    /// a step below the ones recorded is a new episode's; the ended episode's records are not.
    fn follow_record(&mut self, record: &StepRecord) {
        let same =
            self.current.as_ref().is_some_and(|t| t.demo_id() == record.demo_id && record.step >= t.recorded_steps());
        let of_ended = self.current.is_none()
            && self.ended.as_ref().is_some_and(|(id, _)| *id == record.demo_id && record.step > 0);
        if !self.resetting() && !same && !of_ended {
            self.start_following(&record.demo_id);
        }
    }

    fn start_following(&mut self, demo_id: &str) {
        self.conclude(EpisodeEnd::CutByReset);
        self.ended = None;
        self.begin(demo_id.to_owned(), None);
    }

    async fn act(&mut self, observation: Observation) -> Result<()> {
        self.follow(&observation.demo_id, observation.step);
        if let Some(Freshness::Resumed { after }) = self.guard.observed(Instant::now()) {
            tracing::info!(
                "observations on {} resumed after {:.1} s: commanding again",
                self.client.name(leaf::OBSERVATION),
                after.as_secs_f64()
            );
        }
        if self.step_limit.is_some_and(|limit| observation.step >= limit) {
            self.cutting = true; // the record of the step before ends it
            return Ok(());
        }
        let command = self.guard.command(&self.skill.policy.mean(&observation.values));
        self.client.publish_command(command.clone()).await?;
        self.commands += 1;
        self.next_step = observation.step + 1;
        if let Some(tally) = &mut self.current {
            tally.answered(observation.step, &command);
        }
        Ok(())
    }

    async fn on_record(&mut self, record: &StepRecord) -> Result<()> {
        self.follow_record(record);
        let Some(tally) = self.current.as_mut().filter(|t| t.demo_id() == record.demo_id) else { return Ok(()) };
        if let Some(end) = tally.record(record) {
            self.conclude(end);
            if let Some(observation) = self.deferred.take() {
                self.act(observation).await?;
            }
        } else if self.step_limit.is_some_and(|limit| record.step + 1 >= limit) {
            self.finish_current(EpisodeEnd::StepLimit, true).await;
        }
        Ok(())
    }

    fn evaluation(&self, spec: &EnvSpec) -> Evaluation {
        Evaluation {
            commands: self.commands,
            clipped_commands: self.guard.clipped,
            bad_observations: self.bad_observations,
            stale_periods: self.guard.stale_periods,
            episodes: self.results.clone(),
            ..Evaluation::empty(&self.skill.checkpoint, &spec.task, &self.args.namespace)
        }
    }
}
