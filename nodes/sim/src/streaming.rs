//! Streaming mode, like a robot: the sim steps at the control rate whatever comes in, applies
//! the held command, and waits for a reset when an episode ends. The command rules, step 0's
//! wait and late answers included, are `wgail_control::command`'s.

use wgail_control::{ActionBounds, EpisodeCommands, Rejection, WallNanos};
use wgail_envs::{EnvError, Task};
use wgail_msgs::{ResetRequest, ResetResponse, SimStatus, StepRecord};

use crate::args::Mode;
use crate::copy::EnvCopy;

/// What one control tick did.
#[derive(Debug, Clone, PartialEq)]
pub enum Tick {
    Stepped(StepRecord),
    /// An episode began on its own (`--auto-reset`): publish its first observation.
    AutoReset,
    /// Step 0 waits for its command, or the ended episode for a reset.
    Waiting,
}

pub struct StreamingSim {
    copy: EnvCopy,
    commands: EpisodeCommands,
    auto_reset: bool,
    /// The counters of bad or missing input and of work done, as `<ns>/status` carries them.
    pub status: SimStatus,
}

impl StreamingSim {
    pub fn new(task: Task, seed: u64, command_timeout_s: f64, auto_reset: bool) -> Result<Self, EnvError> {
        let copy = EnvCopy::new(task, 0, seed)?;
        let spec = copy.env().spec();
        let bounds = ActionBounds { low: spec.action_low.clone(), high: spec.action_high.clone() };
        let commands = EpisodeCommands::new(bounds, command_timeout_s, spec.control_period_s);
        let status = SimStatus { mode: Mode::Streaming.as_str().to_owned(), episodes: 1, ..SimStatus::default() };
        Ok(StreamingSim { copy, commands, auto_reset, status })
    }

    pub fn copy(&self) -> &EnvCopy {
        &self.copy
    }

    /// A command from `<ns>/command`, written at `written_at` (its source timestamp, if known).
    pub fn command(&mut self, values: &[f64], written_at: Option<WallNanos>) -> Result<(), Rejection> {
        let now = self.copy.sim_time_s();
        self.commands.offer(values, written_at, now, &mut self.status)
    }

    /// A request to `<ns>/reset`, served at `now`. Streaming mode serves one copy: `env_indices`
    /// is empty or `[0]`.
    pub fn reset(&mut self, request: &ResetRequest, now: WallNanos) -> ResetResponse {
        if request.is_probe() {
            return ResetResponse::probe_answer();
        }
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
        self.begin(request.seeds.first().copied(), request.demo_ids.first().cloned().unwrap_or_default(), now);
        let observations = self.copy.observation().to_vec();
        ResetResponse {
            success: true,
            message: String::new(),
            observation_dim: observations.len() as u32,
            observations,
        }
    }

    fn begin(&mut self, seed: Option<u64>, demo_id: String, now: WallNanos) {
        self.copy.reset(seed, demo_id);
        self.commands.begin(now);
        self.status.episodes += 1;
    }

    /// One control tick at `now`.
    pub fn tick(&mut self, now: WallNanos) -> Tick {
        if self.copy.episode_over() {
            if !self.auto_reset {
                return Tick::Waiting;
            }
            self.begin(None, String::new(), now);
            return Tick::AutoReset;
        }
        if !self.commands.ready() {
            return Tick::Waiting;
        }
        let now = self.copy.sim_time_s();
        let (commanded, applied) = self.commands.action_at(now, &mut self.status);
        let (commanded, applied) = (commanded.to_vec(), applied.to_vec());
        let (record, _) =
            self.copy.step(&commanded, &applied).expect("admitted actions have the right length and are finite");
        self.status.steps += 1;
        Tick::Stepped(record)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SECOND: WallNanos = 1_000_000_000;

    fn stepped(tick: Tick) -> StepRecord {
        match tick {
            Tick::Stepped(record) => record,
            other => panic!("expected a step, got {other:?}"),
        }
    }

    fn named_reset(sim: &mut StreamingSim, demo_id: &str, now: WallNanos) {
        let request = ResetRequest { seeds: vec![3], demo_ids: vec![demo_id.into()], ..Default::default() };
        assert!(sim.reset(&request, now).success);
    }

    #[test]
    fn steps_with_the_held_command_and_waits_for_a_reset_at_the_end() {
        let mut sim = StreamingSim::new(Task::InvertedPendulum, 0, 1.0, false).unwrap();
        sim.command(&[5.0], None).unwrap();
        let record = stepped(sim.tick(0));
        assert_eq!((record.action_commanded.as_slice(), record.action_applied.as_slice()), (&[5.0][..], &[3.0][..]));
        assert_eq!(sim.status.commands_clipped, 1);
        let mut steps = 1;
        while let Tick::Stepped(_) = sim.tick(0) {
            steps += 1;
            assert!(steps < 1000);
        }
        assert!(sim.copy().observation_msg().terminal, "the last observation says the episode ended");
        assert_eq!(sim.tick(0), Tick::Waiting, "still waiting for a reset");
        named_reset(&mut sim, "op-00000001", 10 * SECOND);
        assert!(!sim.copy().observation_msg().terminal);
        sim.command(&[0.5], Some(10 * SECOND + 1)).unwrap();
        let record = stepped(sim.tick(10 * SECOND + 2));
        assert_eq!((record.demo_id.as_str(), record.step), ("op-00000001", 0));
        assert_eq!(record.action_applied, [0.5], "step 0 takes the first command after the reset");
    }

    #[test]
    fn step_0_waits_for_its_command_and_ignores_a_late_answer_to_the_last_episode() {
        let mut sim = StreamingSim::new(Task::InvertedPendulum, 0, 1.0, false).unwrap();
        named_reset(&mut sim, "op-00000001", 10 * SECOND);
        for _ in 0..5 {
            assert_eq!(sim.tick(10 * SECOND), Tick::Waiting, "no command yet: step 0 waits");
        }
        // An answer to the previous episode, written before the reset, lands now.
        sim.command(&[0.9], Some(10 * SECOND - 1)).unwrap();
        assert_eq!(sim.tick(10 * SECOND), Tick::Waiting, "the late answer is not step 0's command");
        assert_eq!(sim.status.commands_late, 1);
        sim.command(&[-0.4], Some(10 * SECOND + 5)).unwrap();
        let record = stepped(sim.tick(10 * SECOND));
        assert_eq!((record.step, record.action_applied.as_slice()), (0, &[-0.4][..]));
        assert_eq!(sim.status.command_timeouts, 0);
        // Another late answer, after step 0: still not the episode's.
        sim.command(&[0.9], Some(10 * SECOND - 2)).unwrap();
        let record = stepped(sim.tick(10 * SECOND));
        assert_eq!((record.step, record.action_applied.as_slice()), (1, &[-0.4][..]));
        assert_eq!(sim.status.commands_late, 2);
    }

    #[test]
    fn step_0_takes_the_zero_action_once_the_command_timeout_passes() {
        // InvertedPendulum's control period is 0.04 s: a 0.2 s timeout is 5 periods.
        let mut sim = StreamingSim::new(Task::InvertedPendulum, 0, 0.2, false).unwrap();
        named_reset(&mut sim, "op-00000002", SECOND);
        let mut waited = 0;
        let record = loop {
            match sim.tick(SECOND) {
                Tick::Waiting => waited += 1,
                tick => break stepped(tick),
            }
            assert!(waited < 100, "step 0 never came");
        };
        assert_eq!(waited, 5);
        assert_eq!((record.step, record.action_applied.as_slice()), (0, &[0.0][..]));
        assert_eq!(sim.status.command_timeouts, 1);
    }

    #[test]
    fn bad_resets_are_answered_and_counted() {
        let mut sim = StreamingSim::new(Task::InvertedPendulum, 0, 1.0, false).unwrap();
        let response = sim.reset(&ResetRequest { env_indices: vec![1], ..Default::default() }, 0);
        assert!(!response.success && response.message.contains("one copy, index 0"), "{}", response.message);
        assert_eq!(sim.status.requests_rejected, 1);
        let probe = sim.reset(&ResetRequest::probe(), 0);
        assert!(!probe.success && probe.message == wgail_msgs::PROBE_ANSWER, "{}", probe.message);
        assert_eq!(
            (sim.status.requests_rejected, sim.status.episodes),
            (1, 1),
            "a probe is neither bad input nor a reset"
        );
    }

    #[test]
    fn auto_reset_starts_the_next_episode_itself() {
        let mut sim = StreamingSim::new(Task::InvertedPendulum, 0, 1.0, true).unwrap();
        sim.command(&[3.0], None).unwrap();
        let mut auto_resets = 0;
        for _ in 0..200 {
            match sim.tick(0) {
                Tick::AutoReset => {
                    auto_resets += 1;
                    sim.command(&[3.0], Some(1)).unwrap();
                }
                Tick::Waiting => panic!("the command was there: nothing to wait for"),
                Tick::Stepped(_) => {}
            }
        }
        assert!(auto_resets > 0 && sim.status.episodes > 1);
    }
}
