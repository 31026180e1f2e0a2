//! Rollouts on streaming sims or robot bridges: a [`VectorEnv`] whose copies step at their own
//! control rate (`msgs/README.md`, "Streaming mode"), one copy per namespace. A step publishes
//! each copy's command, then waits for that step's record (reward, terminated, truncated) and
//! the observation after it. Ended episodes are reset through `<ns>/reset`, so the trainer sees
//! the same same-step auto-reset as in process.
//!
//! A streaming sim does not wait for the learner. Where it stepped on without us, the step
//! records say what was applied:
//! - when a command comes a little late (the copy is up to 4 steps past the observation it was
//!   chosen from), it lands on the step after the newest observation, and the rewards of the
//!   steps between are added to that step's. A transition is *late* when any of its steps was
//!   ([`LateSteps`]), as one that lands after its observation always is: the rollout's unit is
//!   the transition, so late transitions are counted, not late steps;
//! - when the copy is further on (it was left alone, as during a PPO update), the transition
//!   cannot be completed: the episode is cut there, reported as truncated with reward 0 and
//!   the held observation as its final one (PPO bootstraps its value), and the copy is reset.
//!   These are *resyncs*; a rollout after an update starts with one per copy, so with rollouts
//!   shorter than the task's episodes the training-episode figures are of cut episodes (the
//!   evaluations, in process, are not affected);
//! - step 0 waits for its command (`msgs/README.md`), so an episode starts for the learner at
//!   the observation the reset returned.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use futures::future::try_join_all;
use tokio::time::timeout;
use wgail_envs::{Env, EnvSpec, StepInfo, Task, VecEnvSnapshot, VecStep};
use wgail_msgs::{Observation, ResetRequest, StepRecord};
use wgail_rl::vector_env::{StepError, VectorEnv};
use wgail_ros::DdsConfig;
use wgail_streaming::{LateSteps, StreamingClient};

use crate::sims::{check_action_count, check_spec, remote};

/// How long a copy may take to step once before the rollout fails.
const STEP_TIMEOUT: Duration = Duration::from_secs(20);
/// A copy this many steps past the observation held has been left alone (a PPO update): its
/// episode is cut and reset. Fewer are late steps, whose rewards are added to the next.
const MAX_LAG_STEPS: u64 = 4;

/// What the streaming env counts, for the metrics and the tests.
#[derive(Debug, Default)]
pub struct StreamingCounters {
    pub steps: AtomicU64,
    /// Transitions with a late step.
    pub late: AtomicU64,
    pub resyncs: AtomicU64,
}

struct Copy {
    client: StreamingClient,
    /// The episode being stepped: its demo id and the step of the observation held.
    demo_id: String,
    step: u64,
    episodes: u64,
    observation: Vec<f64>,
    /// Observations of this episode past the held one, taken off the topic early.
    seen: Vec<Observation>,
    /// x of the root after the latest step, for an episode cut to resync.
    x_position: f64,
}

pub struct StreamingEnv {
    copies: Vec<Copy>,
    spec: EnvSpec,
    runtime: tokio::runtime::Handle,
    last: VecStep,
    pub counters: Arc<StreamingCounters>,
}

/// What one copy's step gave: the next observation, the final one if the episode ended, and
/// the step's figures.
struct CopyStep {
    next: Vec<f64>,
    final_observation: Option<Vec<f64>>,
    info: StepInfo,
    late: bool,
    resynced: bool,
}

impl Copy {
    fn namespace(&self) -> &str {
        &self.client.namespace
    }

    /// Resets into a new named episode; `seed` as the reset's, else the copy's noise stream goes on.
    async fn reset(&mut self, index: usize, seed: Option<u64>) -> Result<(), StepError> {
        self.episodes += 1;
        let demo_id = format!("rollout-{index}-{}", self.episodes);
        let request =
            ResetRequest { env_indices: vec![], seeds: seed.into_iter().collect(), demo_ids: vec![demo_id.clone()] };
        let response = self.client.call_reset(request, STEP_TIMEOUT).await.map_err(|e| remote(self.namespace(), e))?;
        if response.observations.len() != self.observation.len() {
            return Err(remote(
                self.namespace(),
                format!(
                    "reset gave {} observation values, not {}",
                    response.observations.len(),
                    self.observation.len()
                ),
            ));
        }
        self.observation = response.observations;
        self.demo_id = demo_id;
        self.step = 0;
        self.seen.clear();
        // Step 0 waits for our command (`msgs/README.md`), so the episode starts here.
        Ok(())
    }

    /// Takes the observations waiting on the topic into `seen` (this episode's, newest kept per
    /// step) and returns the newest step seen: past the held one when the copy stepped on.
    fn newest_step(&mut self) -> u64 {
        while let Ok(Some((observation, _))) = self.client.observations.take() {
            if observation.demo_id == self.demo_id && observation.step > self.step {
                self.seen.push(observation);
            }
        }
        self.seen.iter().map(|o| o.step).max().unwrap_or(self.step)
    }

    async fn record_of(&self, step: u64) -> Result<StepRecord, StepError> {
        loop {
            match timeout(STEP_TIMEOUT, self.client.records.async_take()).await {
                Err(_) => {
                    return Err(remote(
                        self.namespace(),
                        format!("no step record for step {step} within {} s", STEP_TIMEOUT.as_secs()),
                    ))
                }
                Ok(Err(e)) => tracing::warn!("sim {}: dropped an undecodable step record: {e:?}", self.namespace()),
                Ok(Ok((record, _))) if record.demo_id == self.demo_id && record.step == step => return Ok(record),
                Ok(Ok(_)) => {} // another episode's, or a step already past
            }
        }
    }

    /// The observation of `step` of this episode: taken earlier, or the next to come.
    async fn observation_of(&mut self, step: u64) -> Result<Observation, StepError> {
        let observation = match self.seen.iter().position(|o| o.step == step) {
            Some(i) => self.seen.swap_remove(i),
            None => loop {
                match timeout(STEP_TIMEOUT, self.client.observations.async_take()).await {
                    Err(_) => {
                        return Err(remote(
                            self.namespace(),
                            format!("no observation of step {step} within {} s", STEP_TIMEOUT.as_secs()),
                        ))
                    }
                    Ok(Err(e)) => tracing::warn!("sim {}: dropped an undecodable observation: {e:?}", self.namespace()),
                    Ok(Ok((observation, _))) if observation.demo_id == self.demo_id && observation.step == step => {
                        break observation
                    }
                    Ok(Ok(_)) => {}
                }
            },
        };
        self.seen.retain(|o| o.step > step);
        if observation.values.len() != self.observation.len() || observation.values.iter().any(|v| !v.is_finite()) {
            return Err(remote(
                self.namespace(),
                format!("observation of step {step} is malformed: {} values", observation.values.len()),
            ));
        }
        Ok(observation)
    }

    /// One learner step: `action` goes out, and the step it lands on (the one after the newest
    /// observation) comes back, with the rewards of any steps the copy took on its own before.
    async fn step(&mut self, index: usize, action: &[f64]) -> Result<CopyStep, StepError> {
        let empty = StepInfo::default();
        let target = self.newest_step();
        if target - self.step > MAX_LAG_STEPS {
            let (held, x_position) = (self.observation.clone(), self.x_position);
            self.reset(index, None).await?;
            let info = StepInfo { truncated: true, x_position, ..empty };
            return Ok(CopyStep {
                next: self.observation.clone(),
                final_observation: Some(held),
                info,
                late: false,
                resynced: true,
            });
        }
        self.client.publish_command(action.to_vec()).await.map_err(|e| remote(self.namespace(), e))?;
        let mut info = empty;
        // This transition answers the held observation alone.
        let mut late = LateSteps::default();
        late.answered(self.step, action);
        for step in self.step..=target {
            let record = self.record_of(step).await?;
            late.recorded(step, &record.action_commanded);
            info = StepInfo {
                reward: info.reward + record.reward,
                x_position: record.x_position,
                terminated: record.terminated,
                truncated: record.truncated,
                ..empty
            };
            self.x_position = record.x_position;
            self.step = step;
            if info.done() {
                break;
            }
        }
        late.finish();
        let late = late.count() > 0;
        let after = self.observation_of(self.step + 1).await?;
        if info.done() {
            self.reset(index, None).await?;
            return Ok(CopyStep {
                next: self.observation.clone(),
                final_observation: Some(after.values),
                info,
                late,
                resynced: false,
            });
        }
        self.observation = after.values;
        self.step += 1;
        Ok(CopyStep { next: self.observation.clone(), final_observation: None, info, late, resynced: false })
    }
}

impl StreamingEnv {
    /// Finds each namespace's streaming sim (or bridge) by its env spec and services, waiting up
    /// to `discovery`, and checks they all run `task`. Each copy gets a DDS participant of its
    /// own on `dds`: in one participant, RustDDS 0.15.1 stalls a second node's service discovery.
    pub async fn connect(
        dds: &DdsConfig,
        namespaces: &[String],
        task: Task,
        discovery: Duration,
    ) -> anyhow::Result<StreamingEnv> {
        let local = Env::new(task)?.spec().clone();
        let mut copies = Vec::new();
        for (index, namespace) in namespaces.iter().enumerate() {
            let client = StreamingClient::on(&dds.context()?, namespace, &format!("trainer_rollouts_{index}"))?;
            let spec = client.find_sim(discovery).await?;
            check_spec(namespace, &spec, task, "streaming", &local)?;
            copies.push(Copy {
                client,
                demo_id: String::new(),
                step: 0,
                episodes: 0,
                observation: vec![0.0; local.observation_dim()],
                seen: Vec::new(),
                x_position: 0.0,
            });
        }
        let rows = copies.len() * local.observation_dim();
        Ok(StreamingEnv {
            last: VecStep {
                observations: vec![0.0; rows],
                final_observations: vec![0.0; rows],
                infos: vec![StepInfo::default(); copies.len()],
            },
            copies,
            spec: local,
            runtime: tokio::runtime::Handle::current(),
            counters: Arc::default(),
        })
    }
}

impl VectorEnv for StreamingEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn num_envs(&self) -> usize {
        self.copies.len()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<&[f64], StepError> {
        let resets = self.copies.iter_mut().enumerate().map(|(i, copy)| copy.reset(i, seed.map(|s| s + i as u64)));
        self.runtime.block_on(try_join_all(resets))?;
        let od = self.spec.observation_dim();
        for (i, copy) in self.copies.iter().enumerate() {
            self.last.observations[i * od..(i + 1) * od].copy_from_slice(&copy.observation);
        }
        Ok(&self.last.observations)
    }

    fn observations(&self) -> &[f64] {
        &self.last.observations
    }

    fn step(&mut self, actions: &[f64]) -> Result<&VecStep, StepError> {
        let (od, ad) = (self.spec.observation_dim(), self.spec.action_dim());
        check_action_count(actions, self.num_envs(), &self.spec)?;
        let steps = self.copies.iter_mut().enumerate().map(|(i, copy)| copy.step(i, &actions[i * ad..(i + 1) * ad]));
        let results = self.runtime.block_on(try_join_all(steps))?;
        for (i, result) in results.into_iter().enumerate() {
            self.last.observations[i * od..(i + 1) * od].copy_from_slice(&result.next);
            if let Some(last) = &result.final_observation {
                self.last.final_observations[i * od..(i + 1) * od].copy_from_slice(last);
            }
            self.last.infos[i] = result.info;
            self.counters.steps.fetch_add(1, Ordering::Relaxed);
            self.counters.late.fetch_add(u64::from(result.late), Ordering::Relaxed);
            self.counters.resyncs.fetch_add(u64::from(result.resynced), Ordering::Relaxed);
        }
        Ok(&self.last)
    }

    fn snapshot(&self) -> Option<VecEnvSnapshot> {
        None
    }

    fn restore(&mut self, _snapshot: &VecEnvSnapshot) -> Result<(), StepError> {
        Err(StepError::Remote("the state of streaming sims cannot be restored; resuming starts new episodes".into()))
    }
}
