//! Rollouts over ROS 2: a [`VectorEnv`] whose copies live in sim nodes (or any sim or bridge
//! serving the lockstep `<ns>/reset` and `<ns>/step` services), several nodes at once, possibly
//! on other hosts. One step is one `step` request per sim node, sent concurrently; copies whose
//! episodes ended are then reset in one `reset` request per node, so the trainer sees the same
//! same-step auto-reset as in process. Seeds follow the in-process rule (copy `i` gets
//! `seed + i`, counting across nodes), so training over ROS equals training in process.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use futures::future::try_join_all;
use futures::StreamExt;
use ros2_client::{Client, Context, Node};
use wgail_envs::{Env, EnvSpec, StepInfo, Task, VecEnvSnapshot, VecStep};
use wgail_msgs::{EnvSpec as EnvSpecMessage, Reset, ResetRequest, ResetResponse, Step, StepRequest, StepResponse};
use wgail_rl::vector_env::{StepError, VectorEnv};
use wgail_ros::{qos, topics};

use crate::sims::{check_action_count, check_spec, remote};

/// How long a sim may take to answer one request before the step fails, by default: a vanished
/// sim host (killed, or its link down) is noticed this soon.
pub const DEFAULT_REPLY_TIMEOUT: Duration = Duration::from_secs(6);

struct Sim {
    namespace: String,
    copies: usize,
    reset: Client<ResetRequest, ResetResponse>,
    step: Client<StepRequest, StepResponse>,
}

pub struct LockstepEnv {
    sims: Vec<Sim>,
    spec: EnvSpec,
    runtime: tokio::runtime::Handle,
    last: VecStep,
    /// Service round trips so far (step and reset requests), for the throughput report.
    pub round_trips: Arc<AtomicU64>,
    reply_timeout: Duration,
    _node: Node,
}

async fn call<Q, R>(
    client: &Client<Q, R>,
    namespace: &str,
    what: &str,
    request: Q,
    timeout: Duration,
) -> Result<R, StepError>
where
    Q: ros2_client::Message + 'static,
    R: ros2_client::Message + 'static,
{
    match tokio::time::timeout(timeout, client.async_call_service(request)).await {
        Err(_) => Err(remote(
            namespace,
            format!("no reply to {what} within {:.1} s (has its host gone, or its link?)", timeout.as_secs_f64()),
        )),
        Ok(Err(e)) => Err(remote(namespace, format!("{what} failed: {e:?}"))),
        Ok(Ok(response)) => Ok(response),
    }
}

/// Whether `request`, sent again every two seconds, is answered within `within`.
async fn answered_within<Q, R>(client: &Client<Q, R>, request: Q, within: Duration) -> bool
where
    Q: ros2_client::Message + Clone + 'static,
    R: ros2_client::Message + 'static,
{
    let deadline = tokio::time::Instant::now() + within;
    while tokio::time::Instant::now() < deadline {
        let attempt = tokio::time::timeout(Duration::from_secs(2), client.async_call_service(request.clone()));
        if let Ok(Ok(_)) = attempt.await {
            return true;
        }
    }
    false
}

impl LockstepEnv {
    /// Finds each namespace's sim by its latched `<ns>/env_spec` (waiting up to `discovery`),
    /// checks they all run `task` in lockstep mode, and connects to their services.
    pub async fn connect(
        context: &Context,
        namespaces: &[String],
        task: Task,
        discovery: Duration,
    ) -> anyhow::Result<LockstepEnv> {
        use anyhow::bail;
        let mut node = wgail_ros::spinning_node(context, "/wgail", "trainer_rollouts")?;
        let local = Env::new(task)?.spec().clone();
        let mut sims = Vec::new();
        for namespace in namespaces {
            let specs = wgail_ros::subscription::<EnvSpecMessage>(
                &mut node,
                &topics::under(namespace, topics::sim::ENV_SPEC),
                &qos::latched(),
            )?;
            let stream = specs.async_stream();
            futures::pin_mut!(stream);
            let spec = match tokio::time::timeout(discovery, stream.next()).await {
                Ok(Some(Ok((spec, _)))) => spec,
                Ok(Some(Err(e))) => bail!("sim {namespace}: its env spec could not be read: {e:?}"),
                _ => bail!(
                    "sim {namespace}: no env spec within {} s (is a sim node running there, on this domain?)",
                    discovery.as_secs()
                ),
            };
            check_spec(namespace, &spec, task, "lockstep", &local)?;
            let reset = wgail_ros::client::<Reset>(&mut node, &topics::under(namespace, topics::sim::RESET))?;
            let step = wgail_ros::client::<Step>(&mut node, &topics::under(namespace, topics::sim::STEP))?;
            let missing = |name: &str| format!("sim {namespace}: no {name} service within {} s", discovery.as_secs());
            if !wgail_ros::matched_within(discovery, || reset.wait_for_service(&node)).await {
                bail!(missing("reset"));
            }
            if !wgail_ros::matched_within(discovery, || step.wait_for_service(&node)).await {
                bail!(missing("step"));
            }
            // A new client's first replies can be lost while its endpoints are still being matched
            // (under SROS2 each pair also exchanges keys), so each service is asked, with probes
            // the sim refuses without acting, until it answers.
            if !answered_within(&reset, ResetRequest::probe(), discovery).await {
                bail!("sim {namespace}: its reset service never answered within {} s", discovery.as_secs());
            }
            if !answered_within(&step, StepRequest::probe(), discovery).await {
                bail!("sim {namespace}: its step service never answered within {} s", discovery.as_secs());
            }
            sims.push(Sim { namespace: namespace.clone(), copies: spec.num_envs as usize, reset, step });
        }
        let copies: usize = sims.iter().map(|s| s.copies).sum();
        let od = local.observation_dim();
        Ok(LockstepEnv {
            sims,
            spec: local,
            runtime: tokio::runtime::Handle::current(),
            last: VecStep {
                observations: vec![0.0; copies * od],
                final_observations: vec![0.0; copies * od],
                infos: vec![StepInfo::default(); copies],
            },
            round_trips: Arc::default(),
            reply_timeout: DEFAULT_REPLY_TIMEOUT,
            _node: node,
        })
    }

    /// Fails a step or reset that a sim has not answered within `timeout`.
    pub fn with_reply_timeout(self, timeout: Duration) -> Self {
        LockstepEnv { reply_timeout: timeout, ..self }
    }

    fn offsets(&self) -> Vec<usize> {
        self.sims
            .iter()
            .scan(0, |start, sim| {
                let here = *start;
                *start += sim.copies;
                Some(here)
            })
            .collect()
    }

    /// Resets the listed copies of each sim (global indices), with seeds when given.
    fn reset_copies(&mut self, ended: &[Vec<u32>], seeds: Option<u64>) -> Result<(), StepError> {
        let od = self.spec.observation_dim();
        let offsets = self.offsets();
        let requests = self.sims.iter().zip(ended).zip(&offsets).filter(|((_, e), _)| !e.is_empty()).map(
            |((sim, local), &offset)| {
                let seeds =
                    seeds.map_or(vec![], |seed| local.iter().map(|&i| seed + offset as u64 + i as u64).collect());
                let request = ResetRequest { env_indices: local.clone(), seeds, demo_ids: vec![] };
                let timeout = self.reply_timeout;
                async move {
                    let response = call(&sim.reset, &sim.namespace, "reset", request, timeout).await?;
                    if !response.success || response.observations.len() != local.len() * od {
                        return Err(remote(&sim.namespace, format!("reset refused: {}", response.message)));
                    }
                    Ok((offset, local.clone(), response.observations))
                }
            },
        );
        let results = self.runtime.block_on(try_join_all(requests))?;
        self.round_trips.fetch_add(results.len() as u64, Ordering::Relaxed);
        for (offset, local, observations) in results {
            for (row, &i) in observations.chunks(od).zip(&local) {
                let global = offset + i as usize;
                self.last.observations[global * od..(global + 1) * od].copy_from_slice(row);
            }
        }
        Ok(())
    }
}

impl VectorEnv for LockstepEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn num_envs(&self) -> usize {
        self.last.infos.len()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<&[f64], StepError> {
        let all: Vec<Vec<u32>> = self.sims.iter().map(|s| (0..s.copies as u32).collect()).collect();
        self.reset_copies(&all, seed)?;
        Ok(&self.last.observations)
    }

    fn observations(&self) -> &[f64] {
        &self.last.observations
    }

    fn step(&mut self, actions: &[f64]) -> Result<&VecStep, StepError> {
        let (od, ad) = (self.spec.observation_dim(), self.spec.action_dim());
        check_action_count(actions, self.num_envs(), &self.spec)?;
        let offsets = self.offsets();
        let requests = self.sims.iter().zip(&offsets).map(|(sim, &offset)| {
            let request =
                StepRequest { env_indices: vec![], actions: actions[offset * ad..(offset + sim.copies) * ad].to_vec() };
            let timeout = self.reply_timeout;
            async move {
                let response = call(&sim.step, &sim.namespace, "step", request, timeout).await?;
                let rows = sim.copies;
                if !response.success
                    || response.observations.len() != rows * od
                    || [
                        response.rewards.len(),
                        response.x_positions.len(),
                        response.terminated.len(),
                        response.truncated.len(),
                    ] != [rows; 4]
                {
                    return Err(remote(&sim.namespace, format!("step refused: {}", response.message)));
                }
                Ok((offset, response))
            }
        });
        let responses = self.runtime.block_on(try_join_all(requests))?;
        self.round_trips.fetch_add(responses.len() as u64, Ordering::Relaxed);
        let mut ended: Vec<Vec<u32>> = vec![vec![]; self.sims.len()];
        for (sim_index, (offset, response)) in responses.into_iter().enumerate() {
            for i in 0..self.sims[sim_index].copies {
                let global = offset + i;
                let row = &response.observations[i * od..(i + 1) * od];
                self.last.observations[global * od..(global + 1) * od].copy_from_slice(row);
                let info = StepInfo {
                    reward: response.rewards[i],
                    x_position: response.x_positions[i],
                    terminated: response.terminated[i],
                    truncated: response.truncated[i],
                    ..StepInfo::default()
                };
                if info.done() {
                    self.last.final_observations[global * od..(global + 1) * od].copy_from_slice(row);
                    ended[sim_index].push(i as u32);
                }
                self.last.infos[global] = info;
            }
        }
        if ended.iter().any(|e| !e.is_empty()) {
            self.reset_copies(&ended, None)?;
        }
        Ok(&self.last)
    }

    fn snapshot(&self) -> Option<VecEnvSnapshot> {
        None
    }

    fn restore(&mut self, _snapshot: &VecEnvSnapshot) -> Result<(), StepError> {
        Err(StepError::Remote("the state of remote sims cannot be restored; resuming starts new episodes".into()))
    }
}
