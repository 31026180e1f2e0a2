//! The bookkeeping of demonstrations, without ROS: what the operator sent for each step, and
//! what the sim's step records say it applied, so the summary shows whether the operator kept up.

use wgail_streaming::LateSteps;

use crate::imperfection::OperatorAction;

/// How a demonstration ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DemoOutcome {
    /// The environment terminated the episode (the robot fell, say).
    Terminated,
    /// The environment's time limit truncated it.
    Truncated,
    /// The operator stopped at its step limit (`--max-steps`).
    StepLimit,
    /// Stopped early; the note says why, as the ABORT event does.
    Aborted(String),
}

impl std::fmt::Display for DemoOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DemoOutcome::Terminated => f.write_str("terminated"),
            DemoOutcome::Truncated => f.write_str("truncated"),
            DemoOutcome::StepLimit => f.write_str("step limit"),
            DemoOutcome::Aborted(note) => write!(f, "aborted: {note}"),
        }
    }
}

/// One demonstration, as the operator saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoSummary {
    pub demo_id: String,
    /// The reset seed; with the operator's settings it reproduces the demonstration.
    pub seed: u64,
    /// `None` while it runs.
    pub outcome: Option<DemoOutcome>,
    /// Commands published.
    pub commands: u64,
    /// Step records of this demonstration seen on `<ns>/step_record`: its (s, a) pairs.
    pub steps: u64,
    /// Steps whose commanded action was not the operator's answer to that step's observation,
    /// sent or drawn and left unsent when superseded ([`LateSteps`]): a held mistake the sim
    /// applied before its answer was logged is not late.
    pub late_steps: u64,
    /// Step records at or past the step limit: the sim stepped on before the reset reached it.
    pub overrun_steps: u64,
    /// Commands that were mistakes rather than the (noisy) intended action.
    pub mistake_steps: u64,
    /// Steps whose observation was not answered, a newer one having come first (or it never came).
    pub superseded_observations: u64,
}

/// The running record of one demonstration.
#[derive(Debug, Clone)]
pub struct DemoLog {
    pub summary: DemoSummary,
    step_limit: u64,
    /// The answers, sent or superseded, against the records of the steps below the limit.
    late: LateSteps,
    last_record_step: Option<u64>,
}

impl DemoLog {
    pub fn new(demo_id: String, seed: u64, step_limit: u64) -> Self {
        let summary = DemoSummary {
            demo_id,
            seed,
            outcome: None,
            commands: 0,
            steps: 0,
            late_steps: 0,
            overrun_steps: 0,
            mistake_steps: 0,
            superseded_observations: 0,
        };
        DemoLog { summary, step_limit, late: LateSteps::default(), last_record_step: None }
    }

    pub fn demo_id(&self) -> &str {
        &self.summary.demo_id
    }

    /// The operator published `action` for the observation of `step`.
    pub fn commanded(&mut self, step: u64, action: &OperatorAction) {
        self.answer(step, action);
        self.summary.commands += 1;
        self.summary.mistake_steps += u64::from(action.mistake.is_some());
    }

    /// The observation of `step` was skipped for a newer one; `action` is what the model drew
    /// for it, unsent. (A held mistake repeats it, so the sim may apply it all the same.)
    pub fn superseded(&mut self, step: u64, action: &OperatorAction) {
        self.answer(step, action);
        self.summary.superseded_observations += 1;
    }

    fn answer(&mut self, step: u64, action: &OperatorAction) {
        self.late.answered(step, &action.values);
        self.summary.late_steps = self.late.count();
    }

    /// A step record of this demonstration arrived.
    pub fn recorded(&mut self, step: u64, action_commanded: &[f64]) {
        self.summary.steps += 1;
        self.last_record_step = Some(self.last_record_step.map_or(step, |last| last.max(step)));
        if step >= self.step_limit {
            self.summary.overrun_steps += 1;
        } else {
            self.late.recorded(step, action_commanded);
            self.summary.late_steps = self.late.count();
        }
    }

    /// The pairs the finished demonstration holds: at a step limit, every step below it, even
    /// where some records are still on their way; none when it was aborted (not a whole one).
    pub fn pairs(&self) -> u64 {
        match &self.summary.outcome {
            Some(DemoOutcome::StepLimit) => self.step_limit,
            Some(DemoOutcome::Aborted(_)) => 0,
            _ => self.summary.steps,
        }
    }

    /// Ends the demonstration: steps it recorded but never answered were late.
    pub fn finish(&mut self, outcome: DemoOutcome) {
        self.summary.outcome = Some(outcome);
        self.late.finish();
        self.summary.late_steps = self.late.count();
    }

    /// Whether every step record the demonstration can have has arrived: the ending record, or
    /// the one just before the step limit. Records come in order on their one topic.
    pub fn complete(&self) -> bool {
        match &self.summary.outcome {
            None => false,
            Some(DemoOutcome::StepLimit) => self.last_record_step.is_some_and(|s| s + 1 >= self.step_limit),
            Some(_) => true,
        }
    }
}

/// What an operator run did.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatorSummary {
    pub operator_name: String,
    pub demos: Vec<DemoSummary>,
    /// Observations skipped as bad input: undecodable, of the wrong length, or not finite.
    pub bad_observations: u64,
}

impl OperatorSummary {
    pub fn steps(&self) -> u64 {
        self.demos.iter().map(|d| d.steps).sum()
    }

    pub fn late_steps(&self) -> u64 {
        self.demos.iter().map(|d| d.late_steps).sum()
    }

    pub fn overrun_steps(&self) -> u64 {
        self.demos.iter().map(|d| d.overrun_steps).sum()
    }

    pub fn aborted(&self) -> usize {
        self.demos.iter().filter(|d| matches!(d.outcome, Some(DemoOutcome::Aborted(_)))).count()
    }
}

impl std::fmt::Display for OperatorSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} demonstration(s) ({} aborted), {} steps; {} late, {} past the step limit; {} bad observation(s) skipped",
            self.operator_name,
            self.demos.len(),
            self.aborted(),
            self.steps(),
            self.late_steps(),
            self.overrun_steps(),
            self.bad_observations
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sent(values: &[f64]) -> OperatorAction {
        OperatorAction { values: values.to_vec(), mistake: None }
    }

    #[test]
    fn a_step_is_late_when_the_sim_applied_another_command_than_the_one_for_its_observation() {
        let mut log = DemoLog::new("op-00000001".into(), 3, 4);
        log.commanded(0, &sent(&[0.3]));
        log.recorded(0, &[0.3]); // step 0 waited for its command
        log.commanded(1, &sent(&[0.5]));
        log.recorded(1, &[0.5]);
        log.commanded(2, &sent(&[0.7]));
        log.recorded(2, &[0.5]); // the sim still held step 1's command
        log.recorded(3, &[0.7]); // step 3's observation was never acted on
        assert!(!log.complete(), "still running");
        log.finish(DemoOutcome::StepLimit);
        assert!(log.complete());
        log.recorded(4, &[0.7]);
        let s = &log.summary;
        assert_eq!((s.steps, s.commands, s.late_steps, s.overrun_steps), (5, 3, 2, 1));
    }

    #[test]
    fn a_superseded_step_whose_held_answer_the_sim_applied_is_not_late() {
        let mut log = DemoLog::new("op-00000004".into(), 0, 10);
        let held = OperatorAction { values: vec![0.4], mistake: Some(crate::MistakeKind::Hold) };
        log.commanded(1, &held);
        log.recorded(1, &[0.4]);
        log.superseded(2, &held); // drawn, unsent: the sim still held step 1's command, the same
        log.recorded(2, &[0.4]);
        log.superseded(3, &sent(&[0.9]));
        log.recorded(3, &[0.4]);
        let s = &log.summary;
        assert_eq!((s.commands, s.superseded_observations, s.late_steps, s.mistake_steps), (1, 2, 1, 1));
    }

    #[test]
    fn a_record_that_comes_before_its_answer_is_judged_when_the_answer_is_logged() {
        let mut log = DemoLog::new("op-00000005".into(), 0, 10);
        let held = OperatorAction { values: vec![0.4], mistake: Some(crate::MistakeKind::Hold) };
        log.commanded(1, &held);
        log.recorded(1, &[0.4]);
        log.recorded(2, &[0.4]); // a stall: the sim stepped on before the operator answered
        log.recorded(3, &[0.4]);
        assert_eq!(log.summary.late_steps, 0, "not judged yet");
        log.superseded(2, &held); // the held mistake: what the sim applied all the same
        log.commanded(3, &sent(&[0.9]));
        log.recorded(4, &[0.9]); // never answered: late once the demonstration ends
        assert_eq!(log.summary.late_steps, 1, "step 3 applied the held command, not its answer");
        log.finish(DemoOutcome::StepLimit);
        assert_eq!(log.summary.late_steps, 2);
        log.recorded(5, &[0.9]); // after the end, at once
        assert_eq!(log.summary.late_steps, 3);
    }

    #[test]
    fn a_demo_cut_at_its_step_limit_is_complete_once_its_last_record_arrives() {
        let mut log = DemoLog::new("op-00000002".into(), 0, 3);
        log.recorded(0, &[0.0]);
        log.recorded(1, &[0.0]);
        log.finish(DemoOutcome::StepLimit);
        assert!(!log.complete(), "step 2's record is still on its way");
        log.recorded(2, &[0.0]);
        assert!(log.complete());

        let mut ended = DemoLog::new("op-00000003".into(), 0, 1000);
        ended.recorded(0, &[0.0]);
        ended.finish(DemoOutcome::Terminated);
        assert!(ended.complete(), "the ending record is the last");
    }

    #[test]
    fn the_summary_adds_up_its_demonstrations() {
        let mut a = DemoLog::new("op-a".into(), 0, 10);
        a.commanded(1, &OperatorAction { values: vec![1.0], mistake: Some(crate::MistakeKind::Hold) });
        a.recorded(1, &[0.0]);
        a.finish(DemoOutcome::Aborted("shut down".into()));
        let mut b = DemoLog::new("op-b".into(), 1, 10);
        b.commanded(0, &OperatorAction { values: vec![0.0], mistake: None });
        b.recorded(0, &[0.0]);
        b.finish(DemoOutcome::Truncated);
        let summary =
            OperatorSummary { operator_name: "op".into(), demos: vec![a.summary, b.summary], bad_observations: 2 };
        assert_eq!((summary.steps(), summary.late_steps(), summary.aborted()), (2, 1, 1));
        assert_eq!(summary.demos[0].mistake_steps, 1);
        assert_eq!(
            summary.to_string(),
            "op: 2 demonstration(s) (1 aborted), 2 steps; 1 late, 0 past the step limit; 2 bad observation(s) skipped"
        );
    }
}
