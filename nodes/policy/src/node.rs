//! The ROS 2 adapter: the sim's env spec, observations and step records in; commands out.

use std::future::Future;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use futures::{FutureExt, StreamExt};
use wgail_msgs::{Observation, ResetRequest};
use wgail_ros::topics::sim as leaf;
use wgail_ros::RateLimitedWarning;

use crate::args::PolicyArgs;
use crate::client::{screen_sample, StreamingClient};
use crate::evaluation::{EpisodeEnd, EpisodeResult, EpisodeTally, Evaluation};
use crate::guard::{CommandGuard, Freshness};
use crate::skill::Skill;

/// Drives the sim until the episodes are done or `shutdown` completes; returns the evaluation.
pub async fn run(args: PolicyArgs, shutdown: impl Future<Output = ()>) -> Result<Evaluation> {
    args.validate().map_err(anyhow::Error::msg)?;
    let skill = Skill::load_latest(&args.checkpoint)?;
    let client = StreamingClient::new(&args.dds, &args.namespace, "wgail_policy")?;
    let wait = Duration::from_secs_f64(args.discovery_timeout);
    let spec = client.find_sim(wait).await?;
    skill.check_against(&spec, &args.namespace)?;
    tracing::info!(
        "driving {} ({}) with {}{}",
        args.namespace,
        spec.task,
        skill.checkpoint.display(),
        if args.episodes > 0 { format!(" for {} episode(s)", args.episodes) } else { " until shut down".into() }
    );

    let stale_after = Duration::from_secs_f64(args.stale_timeout);
    let mut driver = Driver {
        args: &args,
        skill: &skill,
        client: &client,
        guard: CommandGuard::new(&spec.action_low, &spec.action_high, stale_after, Instant::now()),
        current: None,
        next_step: 0,
        results: Vec::new(),
        commands: 0,
        bad_observations: 0,
        bad_input: RateLimitedWarning::new(),
    };
    let mut observations = Box::pin(client.observations.async_stream());
    let mut records = Box::pin(client.records.async_stream());
    let shutdown = shutdown.fuse();
    tokio::pin!(shutdown);
    let resetting = args.episodes > 0;
    if resetting {
        driver.start(0, wait).await?;
    }

    loop {
        let deadline = driver.guard.deadline();
        tokio::select! {
            _ = &mut shutdown => {
                driver.finish_current(EpisodeEnd::Shutdown, resetting).await;
                break;
            }
            Some(sample) = records.next() => match sample {
                Ok((record, _)) => driver.on_record(&record),
                Err(e) => {
                    let topic = client.name(leaf::STEP_RECORD);
                    driver.bad_input.warn(|| format!("dropped an undecodable step record on {topic}: {e:?}"));
                }
            },
            Some(sample) = observations.next() => {
                // Act on the newest observation; older waiting ones are moot, the sim stepped past them.
                let waiting = std::iter::from_fn(|| client.observations.take().transpose()).take(256);
                let newest = std::iter::once(sample).chain(waiting).filter_map(|s| driver.screen(s)).max_by_key(|o| o.step);
                if let Some(observation) = newest {
                    driver.act(observation).await?;
                }
            }
            _ = tokio::time::sleep_until(deadline.into()), if driver.guard.may_command() => {
                if let Some(Freshness::WentStale { for_ }) = driver.guard.check(Instant::now()) {
                    tracing::warn!("no observation on {} for {:.1} s: stopped commanding", client.name(leaf::OBSERVATION), for_.as_secs_f64());
                    if resetting {
                        driver.finish_current(EpisodeEnd::Stale, false).await;
                    }
                }
            }
        }
        if resetting && driver.current.is_none() {
            let done = driver.results.len();
            if done == args.episodes {
                break;
            }
            driver.start(done, wait).await?;
        }
    }

    let evaluation = Evaluation {
        checkpoint: skill.checkpoint.clone(),
        task: spec.task.clone(),
        namespace: args.namespace.clone(),
        commands: driver.commands,
        clipped_commands: driver.guard.clipped,
        bad_observations: driver.bad_observations,
        stale_periods: driver.guard.stale_periods,
        episodes: driver.results,
    };
    if let Some(path) = &args.out {
        write_evaluation(path, &evaluation)?;
    }
    Ok(evaluation)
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
    results: Vec<EpisodeResult>,
    commands: u64,
    bad_observations: u64,
    bad_input: RateLimitedWarning,
}

impl Driver<'_> {
    /// Resets the sim into episode `k`, with its seed and a demo id of its own.
    async fn start(&mut self, k: usize, wait: Duration) -> Result<()> {
        let seed = self.args.seed.wrapping_add(k as u64);
        let demo_id = format!("policy-{k:04}-{seed}");
        let request = ResetRequest { env_indices: vec![], seeds: vec![seed], demo_ids: vec![demo_id.clone()] };
        self.client.call_reset(request, wait).await?;
        self.current = Some(EpisodeTally::new(demo_id, Some(seed)));
        self.next_step = 0;
        self.guard.rearm(Instant::now());
        Ok(())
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
        self.results.push(result);
        true
    }

    fn screen<E: std::fmt::Debug>(&mut self, sample: Result<(Observation, ros2_client::MessageInfo), E>) -> Option<Observation> {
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

    /// Whether an observation belongs to the episode being driven. Without resets of its own,
    /// the node follows the sim: a new demo id, or a step count that starts over, is a new episode.
    fn follow(&mut self, observation: &Observation) -> bool {
        if self.args.episodes > 0 {
            return self.current.as_ref().is_some_and(|t| t.demo_id() == observation.demo_id) && observation.step >= self.next_step;
        }
        let same = self.current.as_ref().is_some_and(|t| t.demo_id() == observation.demo_id && observation.step >= self.next_step);
        if !same {
            self.conclude(EpisodeEnd::CutByReset);
            self.current = Some(EpisodeTally::new(observation.demo_id.clone(), None));
        }
        true
    }

    async fn act(&mut self, observation: Observation) -> Result<()> {
        if !self.follow(&observation) {
            return Ok(());
        }
        if let Some(Freshness::Resumed { after }) = self.guard.observed(Instant::now()) {
            tracing::info!("observations on {} resumed after {:.1} s: commanding again", self.client.name(leaf::OBSERVATION), after.as_secs_f64());
        }
        if self.args.max_steps.is_some_and(|limit| observation.step >= limit) {
            self.finish_current(EpisodeEnd::StepLimit, true).await;
            return Ok(());
        }
        let command = self.guard.command(&self.skill.policy.mean(&observation.values));
        self.client.publish_command(command.clone()).await?;
        self.commands += 1;
        self.next_step = observation.step + 1;
        if let Some(tally) = &mut self.current {
            tally.answered(observation.step, command);
        }
        Ok(())
    }

    fn on_record(&mut self, record: &wgail_msgs::StepRecord) {
        let Some(tally) = self.current.as_mut().filter(|t| t.demo_id() == record.demo_id) else { return };
        if let Some(end) = tally.record(record) {
            self.conclude(end);
        }
    }
}
