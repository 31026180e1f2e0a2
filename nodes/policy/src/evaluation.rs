//! What the policy achieved, from the sim's step records (the source of truth for what was
//! applied and what it earned), without ROS.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use wgail_msgs::StepRecord;
use wgail_streaming::LateSteps;

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeEnd {
    Terminated,
    Truncated,
    /// The node's `--max-steps` cut it.
    StepLimit,
    /// Observations went stale, so the node gave it up.
    Stale,
    /// The node was shut down during it.
    Shutdown,
    /// Something else reset the sim during it (without --episodes the node only follows).
    CutByReset,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    pub demo_id: String,
    /// The reset's seed, when the node reset the sim itself.
    pub seed: Option<u64>,
    pub steps: u64,
    #[serde(rename = "return")]
    pub episode_return: f64,
    /// x of the agent's root body after the last step.
    pub final_x: f64,
    pub end: EpisodeEnd,
    /// Steps whose commanded action was not the node's answer to that step's observation
    /// ([`LateSteps`]).
    pub late_steps: u64,
}

/// Sums one episode's step records.
#[derive(Debug, Clone)]
pub struct EpisodeTally {
    result: EpisodeResult,
    late: LateSteps,
}

impl EpisodeTally {
    pub fn new(demo_id: String, seed: Option<u64>) -> EpisodeTally {
        let result = EpisodeResult {
            demo_id,
            seed,
            steps: 0,
            episode_return: 0.0,
            final_x: 0.0,
            end: EpisodeEnd::Shutdown,
            late_steps: 0,
        };
        EpisodeTally { result, late: LateSteps::default() }
    }

    pub fn demo_id(&self) -> &str {
        &self.result.demo_id
    }

    /// Step records counted so far.
    pub fn recorded_steps(&self) -> u64 {
        self.result.steps
    }

    /// The node sent `command` for the observation of `step`.
    pub fn answered(&mut self, step: u64, command: &[f64]) {
        self.late.answered(step, command);
    }

    /// A step record of this episode; returns how the episode ended, if it did.
    pub fn record(&mut self, record: &StepRecord) -> Option<EpisodeEnd> {
        self.late.recorded(record.step, &record.action_commanded);
        self.result.steps += 1;
        self.result.episode_return += record.reward;
        self.result.final_x = record.x_position;
        if record.terminated {
            Some(EpisodeEnd::Terminated)
        } else if record.truncated {
            Some(EpisodeEnd::Truncated)
        } else {
            None
        }
    }

    pub fn finish(mut self, end: EpisodeEnd) -> EpisodeResult {
        self.late.finish();
        EpisodeResult { end, late_steps: self.late.count(), ..self.result }
    }
}

/// A policy node's run: every episode, and its counters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub checkpoint: PathBuf,
    pub task: String,
    pub namespace: String,
    pub episodes: Vec<EpisodeResult>,
    pub commands: u64,
    pub clipped_commands: u64,
    pub bad_observations: u64,
    pub stale_periods: u64,
}

/// Mean and standard deviation (population), or `None` for no values.
pub fn mean_std(values: &[f64]) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let variance = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    Some((mean, variance.sqrt()))
}

impl Evaluation {
    /// No episodes yet.
    pub fn empty(checkpoint: &std::path::Path, task: &str, namespace: &str) -> Evaluation {
        Evaluation {
            checkpoint: checkpoint.to_owned(),
            task: task.to_owned(),
            namespace: namespace.to_owned(),
            episodes: Vec::new(),
            commands: 0,
            clipped_commands: 0,
            bad_observations: 0,
            stale_periods: 0,
        }
    }

    /// Episodes that ran to the env's own end (terminated or truncated): the ones that count.
    pub fn complete(&self) -> impl Iterator<Item = &EpisodeResult> {
        self.episodes.iter().filter(|e| matches!(e.end, EpisodeEnd::Terminated | EpisodeEnd::Truncated))
    }

    pub fn return_mean_std(&self) -> Option<(f64, f64)> {
        mean_std(&self.complete().map(|e| e.episode_return).collect::<Vec<_>>())
    }

    pub fn final_x_mean_std(&self) -> Option<(f64, f64)> {
        mean_std(&self.complete().map(|e| e.final_x).collect::<Vec<_>>())
    }
}

impl std::fmt::Display for Evaluation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let complete = self.complete().count();
        write!(
            f,
            "{} on {} ({}): {complete} complete episode(s) of {}",
            self.checkpoint.display(),
            self.namespace,
            self.task,
            self.episodes.len()
        )?;
        if let (Some((r, r_std)), Some((x, x_std))) = (self.return_mean_std(), self.final_x_mean_std()) {
            write!(f, ", return {r:.1} ± {r_std:.1}, final x {x:.2} ± {x_std:.2}")?;
        }
        let steps: u64 = self.episodes.iter().map(|e| e.steps).sum();
        let late: u64 = self.episodes.iter().map(|e| e.late_steps).sum();
        write!(
            f,
            "; {late} late step(s) of {steps}, {} command(s) clipped of {}, {} bad observation(s), {} stale period(s)",
            self.clipped_commands, self.commands, self.bad_observations, self.stale_periods
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(step: u64, commanded: f64, reward: f64, x: f64, terminated: bool) -> StepRecord {
        StepRecord { step, action_commanded: vec![commanded], reward, x_position: x, terminated, ..Default::default() }
    }

    #[test]
    fn an_episode_sums_its_records_and_counts_late_answers() {
        let mut tally = EpisodeTally::new("policy-1".into(), Some(7));
        tally.answered(0, &[0.0]);
        tally.answered(1, &[0.5]);
        tally.answered(2, &[0.25]);
        assert_eq!(tally.record(&record(0, 0.0, 1.0, 0.1, false)), None);
        assert_eq!(tally.record(&record(1, 0.5, 2.0, 0.2, false)), None);
        // The answer to step 2 came too late: the sim still held step 1's.
        assert_eq!(tally.record(&record(2, 0.5, 3.0, 0.3, true)), Some(EpisodeEnd::Terminated));
        let result = tally.finish(EpisodeEnd::Terminated);
        assert_eq!((result.steps, result.episode_return, result.final_x, result.late_steps), (3, 6.0, 0.3, 1));
        assert_eq!(result.seed, Some(7));
    }

    #[test]
    fn a_record_before_its_answer_waits_for_it() {
        let mut tally = EpisodeTally::new("policy-2".into(), None);
        assert_eq!(tally.record(&record(1, 0.5, 1.0, 0.1, false)), None); // the record first, after a stall
        tally.answered(1, &[0.5]);
        assert_eq!(tally.record(&record(2, 0.5, 1.0, 0.2, true)), Some(EpisodeEnd::Terminated)); // never answered
        assert_eq!(tally.finish(EpisodeEnd::Terminated).late_steps, 1);
    }

    #[test]
    fn figures_count_complete_episodes_only() {
        let episode = |episode_return: f64, end| EpisodeResult {
            demo_id: String::new(),
            seed: None,
            steps: 10,
            episode_return,
            final_x: episode_return / 10.0,
            end,
            late_steps: 0,
        };
        let evaluation = Evaluation {
            checkpoint: "ckpt".into(),
            task: "Hopper-v5".into(),
            namespace: "/sim0".into(),
            episodes: vec![
                episode(10.0, EpisodeEnd::Truncated),
                episode(30.0, EpisodeEnd::Terminated),
                episode(1000.0, EpisodeEnd::Stale),
            ],
            commands: 20,
            clipped_commands: 2,
            bad_observations: 1,
            stale_periods: 1,
        };
        assert_eq!(evaluation.return_mean_std(), Some((20.0, 10.0)));
        assert_eq!(evaluation.final_x_mean_std(), Some((2.0, 1.0)));
        let text = evaluation.to_string();
        assert!(text.contains("2 complete episode(s) of 3, return 20.0 ± 10.0, final x 2.00 ± 1.00"), "{text}");
        let json = serde_json::to_value(&evaluation).unwrap();
        assert_eq!(json["episodes"][1]["return"], 30.0);
        assert_eq!(json["episodes"][2]["end"], "stale");
    }
}
