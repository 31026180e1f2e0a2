//! Lockstep mode: the sim steps only when asked, as fast as the trainer asks, and is
//! deterministic. A batched request advances many copies in one round trip.
//!
//! The copies a request names step in parallel, on the sim's own threads.
//!
//! A request is taken whole or not at all: if any index is unknown or repeated, any action row
//! is bad (see [`crate::command`]) or any listed copy's episode is over, nothing is stepped and
//! the response says why. Out-of-bounds values are clipped, as in streaming mode. A probe
//! (`env_indices` = `[PROBE]`) is refused without being counted.

use rayon::prelude::*;
use wgail_envs::{EnvError, Task};
use wgail_msgs::{ResetRequest, ResetResponse, StepRecord, StepRequest, StepResponse};

use wgail_msgs::SimStatus;

use crate::args::Mode;
use crate::copy::EnvCopy;
use wgail_control::ActionBounds;

/// A copy's share of a step request: its place in the request, and its commanded and applied
/// action rows.
struct Assigned<'a> {
    place: usize,
    commanded: &'a [f64],
    applied: Vec<f64>,
}

pub struct LockstepSim {
    copies: Vec<EnvCopy>,
    bounds: ActionBounds,
    /// Steps a request's copies; `None` steps them in the caller's thread.
    pool: Option<rayon::ThreadPool>,
    /// The counters of bad or missing input and of work done, as `<ns>/status` carries them.
    pub status: SimStatus,
}

impl LockstepSim {
    /// `num_envs` copies, stepped on `threads` threads (1: in the caller's); copy `i` starts from
    /// seed `seed + i`.
    pub fn new(task: Task, num_envs: u32, threads: usize, seed: u64) -> Result<Self, EnvError> {
        let copies =
            (0..num_envs).map(|i| EnvCopy::new(task, i, seed + u64::from(i))).collect::<Result<Vec<_>, _>>()?;
        let spec = copies[0].env().spec();
        let bounds = ActionBounds { low: spec.action_low.clone(), high: spec.action_high.clone() };
        let status = SimStatus {
            mode: Mode::Lockstep.as_str().to_owned(),
            episodes: u64::from(num_envs),
            ..SimStatus::default()
        };
        let threads = threads.clamp(1, num_envs as usize);
        let pool = (threads > 1).then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|i| format!("lockstep-{i}"))
                .build()
                .expect("building the lockstep thread pool")
        });
        Ok(LockstepSim { copies, bounds, pool, status })
    }

    pub fn copies(&self) -> &[EnvCopy] {
        &self.copies
    }

    /// The copies a request names: all when empty; each known and named once.
    fn indices(&self, requested: &[u32]) -> Result<Vec<usize>, String> {
        if requested.is_empty() {
            return Ok((0..self.copies.len()).collect());
        }
        let mut seen = vec![false; self.copies.len()];
        requested
            .iter()
            .map(|&i| {
                let index = i as usize;
                match seen.get_mut(index) {
                    None => Err(format!("env index {i} is unknown: this sim has copies 0..{}", self.copies.len())),
                    Some(true) => Err(format!("env index {i} is listed twice")),
                    Some(flag) => {
                        *flag = true;
                        Ok(index)
                    }
                }
            })
            .collect()
    }

    pub fn reset(&mut self, request: &ResetRequest) -> ResetResponse {
        if request.is_probe() {
            return ResetResponse::probe_answer();
        }
        match self.try_reset(request) {
            Ok(response) => response,
            Err(message) => {
                self.status.requests_rejected += 1;
                ResetResponse { success: false, message, ..Default::default() }
            }
        }
    }

    fn try_reset(&mut self, request: &ResetRequest) -> Result<ResetResponse, String> {
        let indices = self.indices(&request.env_indices)?;
        for (what, len) in [("seeds", request.seeds.len()), ("demo_ids", request.demo_ids.len())] {
            if len != 0 && len != indices.len() {
                return Err(format!("{len} {what} for {} copies: give one per copy, or none", indices.len()));
            }
        }
        let mut observations = Vec::new();
        for (k, &index) in indices.iter().enumerate() {
            let copy = &mut self.copies[index];
            copy.reset(request.seeds.get(k).copied(), request.demo_ids.get(k).cloned().unwrap_or_default());
            observations.extend_from_slice(copy.observation());
        }
        self.status.episodes += indices.len() as u64;
        let observation_dim = self.copies[0].observation().len() as u32;
        Ok(ResetResponse { success: true, message: String::new(), observation_dim, observations })
    }

    /// Steps the listed copies, appending one record per copy to `records`.
    pub fn step(&mut self, request: &StepRequest, records: &mut Vec<StepRecord>) -> StepResponse {
        if request.is_probe() {
            return StepResponse::probe_answer();
        }
        match self.try_step(request, records) {
            Ok(response) => response,
            Err(message) => {
                self.status.requests_rejected += 1;
                StepResponse { success: false, message, ..Default::default() }
            }
        }
    }

    fn try_step(&mut self, request: &StepRequest, records: &mut Vec<StepRecord>) -> Result<StepResponse, String> {
        let indices = self.indices(&request.env_indices)?;
        let act_dim = self.bounds.dim();
        if request.actions.len() != indices.len() * act_dim {
            return Err(format!(
                "{} action values for {} copies of action dimension {act_dim}: expected {}",
                request.actions.len(),
                indices.len(),
                indices.len() * act_dim
            ));
        }
        let mut applied = Vec::with_capacity(indices.len());
        for (&index, row) in indices.iter().zip(request.actions.chunks(act_dim)) {
            if self.copies[index].episode_over() {
                return Err(format!("env index {index}: its episode is over; reset it before stepping"));
            }
            let mut clipped_row = Vec::with_capacity(act_dim);
            let clipped =
                self.bounds.admit(row, &mut clipped_row).map_err(|r| format!("env index {index}: action has {r}"))?;
            applied.push((clipped_row, clipped));
        }
        let mut response = StepResponse {
            success: true,
            observation_dim: self.copies[0].observation().len() as u32,
            ..Default::default()
        };
        let mut work: Vec<Option<Assigned<'_>>> = (0..self.copies.len()).map(|_| None).collect();
        for (place, ((&index, commanded), (applied, clipped))) in
            indices.iter().zip(request.actions.chunks(act_dim)).zip(applied).enumerate()
        {
            self.status.commands_clipped += u64::from(clipped);
            work[index] = Some(Assigned { place, commanded, applied });
        }
        let step_one = |(copy, work): (&mut EnvCopy, Option<Assigned<'_>>)| {
            let Assigned { place, commanded, applied } = work?;
            let stepped = copy.step(commanded, &applied);
            Some((place, stepped.map(|(record, info)| (record, info, copy.observation().to_vec()))))
        };
        let mut stepped: Vec<_> = match &self.pool {
            None => self.copies.iter_mut().zip(work).filter_map(step_one).collect(),
            Some(pool) => pool.install(|| self.copies.par_iter_mut().zip(work).filter_map(step_one).collect()),
        };
        stepped.sort_by_key(|(k, _)| *k);
        for (_, result) in stepped {
            let (record, info, observation) = result.map_err(|e| e.to_string())?;
            response.observations.extend_from_slice(&observation);
            response.rewards.push(info.reward);
            response.x_positions.push(info.x_position);
            response.terminated.push(info.terminated);
            response.truncated.push(info.truncated);
            records.push(record);
        }
        self.status.steps += indices.len() as u64;
        Ok(response)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wgail_envs::Env;

    #[test]
    fn is_the_in_process_env_step_for_step() {
        let mut sim = LockstepSim::new(Task::Hopper, 2, 2, 0).unwrap();
        let reset = sim.reset(&ResetRequest { seeds: vec![10, 11], ..Default::default() });
        assert!(reset.success);
        let mut lone: Vec<Env> = (0..2).map(|_| Env::new(Task::Hopper).unwrap()).collect();
        lone[0].reset(Some(10));
        lone[1].reset(Some(11));
        let mut obs = vec![0.0; 11];
        let mut records = Vec::new();
        for t in 0..10 {
            let actions: Vec<f64> = (0..6).map(|k| ((t + k) % 5) as f64 * 0.3 - 0.6).collect();
            let response = sim.step(&StepRequest { env_indices: vec![], actions: actions.clone() }, &mut records);
            assert!(response.success, "{}", response.message);
            for (i, env) in lone.iter_mut().enumerate() {
                let info = env.step(&actions[i * 3..i * 3 + 3], &mut obs).unwrap();
                assert_eq!(response.observations[i * 11..(i + 1) * 11], obs[..]);
                assert_eq!(response.rewards[i], info.reward);
            }
        }
        assert_eq!(records.len(), 20);
    }

    #[test]
    fn copies_stepped_in_parallel_answer_in_the_request_order() {
        let mut parallel = LockstepSim::new(Task::Hopper, 3, 3, 5).unwrap();
        let mut serial = LockstepSim::new(Task::Hopper, 3, 1, 5).unwrap();
        let (mut parallel_records, mut serial_records) = (Vec::new(), Vec::new());
        for t in 0..20 {
            let actions: Vec<f64> = (0..6).map(|k| ((t * 7 + k) % 5) as f64 * 0.3 - 0.6).collect();
            let request = StepRequest { env_indices: vec![2, 0], actions };
            let (p, s) = (parallel.step(&request, &mut parallel_records), serial.step(&request, &mut serial_records));
            assert!(p.success, "{}", p.message);
            assert_eq!(p, s, "step {t}");
        }
        assert_eq!(parallel_records, serial_records);
        let order: Vec<u32> = parallel_records.iter().take(4).map(|r| r.env_index).collect();
        assert_eq!(order, [2, 0, 2, 0]);
        assert_eq!(parallel.status.steps, 40);
    }

    #[test]
    fn bad_requests_change_nothing_and_say_why() {
        let mut sim = LockstepSim::new(Task::InvertedPendulum, 2, 2, 0).unwrap();
        let mut records = Vec::new();
        let before = sim.copies()[0].observation().to_vec();
        let cases: [(StepRequest, &str); 4] = [
            (StepRequest { env_indices: vec![5], actions: vec![0.0] }, "env index 5 is unknown"),
            (StepRequest { env_indices: vec![0, 0], actions: vec![0.0, 0.0] }, "listed twice"),
            (StepRequest { env_indices: vec![], actions: vec![0.0] }, "1 action values for 2 copies"),
            (
                StepRequest { env_indices: vec![0, 1], actions: vec![0.0, f64::NAN] },
                "env index 1: action has value [0] is NaN",
            ),
        ];
        for (request, expected) in cases {
            let response = sim.step(&request, &mut records);
            assert!(!response.success && response.message.contains(expected), "{}", response.message);
        }
        assert_eq!(sim.copies()[0].observation(), &before[..]);
        assert!(records.is_empty());
        assert_eq!(sim.status.requests_rejected, 4);
        let response = sim.reset(&ResetRequest { env_indices: vec![0], seeds: vec![1, 2], ..Default::default() });
        assert!(response.message.contains("2 seeds for 1 copies"), "{}", response.message);
    }

    #[test]
    fn a_probe_is_refused_without_acting_or_being_counted() {
        let mut sim = LockstepSim::new(Task::InvertedPendulum, 2, 2, 0).unwrap();
        let mut records = Vec::new();
        let before = sim.copies()[1].observation().to_vec();
        let (episodes, steps) = (sim.status.episodes, sim.status.steps);
        let step = sim.step(&StepRequest::probe(), &mut records);
        let reset = sim.reset(&ResetRequest::probe());
        for (success, message) in [(step.success, &step.message), (reset.success, &reset.message)] {
            assert!(!success && message == wgail_msgs::PROBE_ANSWER, "{message}");
        }
        assert_eq!(sim.copies()[1].observation(), &before[..]);
        assert!(records.is_empty());
        assert_eq!((sim.status.requests_rejected, sim.status.episodes, sim.status.steps), (0, episodes, steps));
        // An unknown index beside the probe's is bad input like any other.
        let mixed = StepRequest { env_indices: vec![StepRequest::PROBE, 0], actions: vec![0.0, 0.0] };
        assert!(sim.step(&mixed, &mut records).message.contains("env index 4294967295 is unknown"));
        assert_eq!(sim.status.requests_rejected, 1);
    }

    #[test]
    fn an_ended_episode_must_be_reset_before_it_steps_again() {
        let mut sim = LockstepSim::new(Task::InvertedPendulum, 1, 1, 0).unwrap();
        let mut records = Vec::new();
        let mut ended = false;
        for _ in 0..1000 {
            let response = sim.step(&StepRequest { env_indices: vec![0], actions: vec![3.0] }, &mut records);
            if !response.success {
                assert!(response.message.contains("its episode is over"), "{}", response.message);
                ended = true;
                break;
            }
        }
        assert!(ended);
        assert!(sim.reset(&ResetRequest::default()).success);
        assert!(sim.step(&StepRequest { env_indices: vec![0], actions: vec![0.0] }, &mut records).success);
    }
}
