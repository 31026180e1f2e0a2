//! Streaming mode, like a robot: the sim steps at the control rate whatever comes in, applies
//! the held command (see [`crate::command`]), and waits for a reset when an episode ends.

use wgail_envs::{EnvError, Task};
use wgail_msgs::{ResetRequest, ResetResponse, StepRecord};

use wgail_msgs::SimStatus;

use crate::args::Mode;
use crate::command::{ActionBounds, CommandHold, Rejection};
use crate::copy::EnvCopy;

pub struct StreamingSim {
    copy: EnvCopy,
    hold: CommandHold,
    auto_reset: bool,
    /// The counters of bad or missing input and of work done, as `<ns>/status` carries them.
    pub status: SimStatus,
}

impl StreamingSim {
    pub fn new(task: Task, seed: u64, command_timeout_s: f64, auto_reset: bool) -> Result<Self, EnvError> {
        let copy = EnvCopy::new(task, 0, seed)?;
        let spec = copy.env().spec();
        let bounds = ActionBounds { low: spec.action_low.clone(), high: spec.action_high.clone() };
        let status = SimStatus { mode: Mode::Streaming.as_str().to_owned(), episodes: 1, ..SimStatus::default() };
        Ok(StreamingSim { copy, hold: CommandHold::new(bounds, command_timeout_s), auto_reset, status })
    }

    pub fn copy(&self) -> &EnvCopy {
        &self.copy
    }

    /// A command from `<ns>/command`.
    pub fn command(&mut self, values: &[f64]) -> Result<(), Rejection> {
        let now = self.copy.sim_time_s();
        self.hold.offer(values, now, &mut self.status)
    }

    /// A request to `<ns>/reset`. Streaming mode serves one copy: `env_indices` is empty or `[0]`.
    pub fn reset(&mut self, request: &ResetRequest) -> ResetResponse {
        let rejected = |status: &mut SimStatus, message: String| {
            status.requests_rejected += 1;
            ResetResponse { success: false, message, ..Default::default() }
        };
        if !(request.env_indices.is_empty() || request.env_indices == [0]) {
            return rejected(
                &mut self.status,
                format!("env_indices {:?}: a streaming sim has one copy, index 0", request.env_indices),
            );
        }
        if request.seeds.len() > 1 || request.demo_ids.len() > 1 {
            return rejected(&mut self.status, "one copy takes at most one seed and one demo id".into());
        }
        self.copy.reset(request.seeds.first().copied(), request.demo_ids.first().cloned().unwrap_or_default());
        self.hold.clear();
        self.status.episodes += 1;
        let observations = self.copy.observation().to_vec();
        ResetResponse {
            success: true,
            message: String::new(),
            observation_dim: observations.len() as u32,
            observations,
        }
    }

    /// One control step, or `None` while the ended episode waits for a reset.
    pub fn tick(&mut self) -> Option<StepRecord> {
        if self.copy.episode_over() {
            if !self.auto_reset {
                return None;
            }
            self.copy.reset(None, String::new());
            self.hold.clear();
            self.status.episodes += 1;
        }
        let now = self.copy.sim_time_s();
        let (commanded, applied) = self.hold.action_at(now, &mut self.status);
        let (commanded, applied) = (commanded.to_vec(), applied.to_vec());
        let (record, _) =
            self.copy.step(&commanded, &applied).expect("admitted actions have the right length and are finite");
        self.status.steps += 1;
        Some(record)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_with_the_held_command_and_waits_for_a_reset_at_the_end() {
        let mut sim = StreamingSim::new(Task::InvertedPendulum, 0, 1.0, false).unwrap();
        sim.command(&[5.0]).unwrap();
        let record = sim.tick().unwrap();
        assert_eq!((record.action_commanded.as_slice(), record.action_applied.as_slice()), (&[5.0][..], &[3.0][..]));
        assert_eq!(sim.status.commands_clipped, 1);
        let mut steps = 1;
        while sim.tick().is_some() {
            steps += 1;
            assert!(steps < 1000);
        }
        assert!(sim.tick().is_none(), "still waiting for a reset");
        let response =
            sim.reset(&ResetRequest { seeds: vec![3], demo_ids: vec!["op-00000001".into()], ..Default::default() });
        assert!(response.success);
        let record = sim.tick().unwrap();
        assert_eq!((record.demo_id.as_str(), record.step), ("op-00000001", 0));
        assert_eq!(record.action_applied, [0.0], "the command does not outlive its episode");
    }

    #[test]
    fn bad_resets_are_answered_and_counted() {
        let mut sim = StreamingSim::new(Task::InvertedPendulum, 0, 1.0, false).unwrap();
        let response = sim.reset(&ResetRequest { env_indices: vec![1], ..Default::default() });
        assert!(!response.success && response.message.contains("one copy, index 0"), "{}", response.message);
        assert_eq!(sim.status.requests_rejected, 1);
    }

    #[test]
    fn auto_reset_starts_the_next_episode_itself() {
        let mut sim = StreamingSim::new(Task::InvertedPendulum, 0, 1.0, true).unwrap();
        sim.command(&[3.0]).unwrap();
        for _ in 0..200 {
            assert!(sim.tick().is_some());
        }
        assert!(sim.status.episodes > 1);
    }
}
