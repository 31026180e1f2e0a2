//! Late steps. A step is *late* when the command the sim applied at it (its step record's
//! `action_commanded`) is not the driver's answer to that step's observation: the answer came
//! after the sim had stepped, or never. The step records are the source of truth for what was
//! applied. A step's record and its answer may come in either order (after a stall the record
//! comes first), so a step is judged by value once both are there, and a step recorded but never
//! answered is late when the episode ends.
//!
//! Step 0 is judged like any other: the sim waits for its command (`msgs/README.md`), and takes
//! the zero action only when none came within the command timeout.
//!
//! The drivers differ in what counts as an answer, on purpose:
//! - the policy node answers with the commands it sends;
//! - the operator node also counts the action its imperfection model drew for an observation it
//!   skipped for a newer one: a held mistake repeats it, so the sim may apply it all the same;
//! - a streaming rollout answers one observation per transition, judged on its own, so the steps
//!   a copy took on its own before the command landed are late; it counts late transitions.

use std::collections::HashMap;

/// The late steps of one episode.
#[derive(Debug, Clone, Default)]
pub struct LateSteps {
    /// Answers whose step has no record yet.
    answers: HashMap<u64, Vec<f64>>,
    /// Records (step, command applied) whose step has no answer yet.
    unanswered: HashMap<u64, Vec<f64>>,
    finished: bool,
    late: u64,
}

impl LateSteps {
    /// The driver's answer to the observation of `step`.
    pub fn answered(&mut self, step: u64, action: &[f64]) {
        match self.unanswered.remove(&step) {
            Some(commanded) => self.judge(Some(action), &commanded),
            None => {
                self.answers.insert(step, action.to_vec());
            }
        }
    }

    /// The step record of `step`: the sim applied `commanded`.
    pub fn recorded(&mut self, step: u64, commanded: &[f64]) {
        match self.answers.remove(&step) {
            Some(answer) => self.judge(Some(&answer), commanded),
            None if self.finished => self.judge(None, commanded),
            None => {
                self.unanswered.insert(step, commanded.to_vec());
            }
        }
    }

    /// The episode is over: the steps recorded but never answered were late, and so is any
    /// recorded from now on.
    pub fn finish(&mut self) {
        self.finished = true;
        for commanded in std::mem::take(&mut self.unanswered).into_values() {
            self.judge(None, &commanded);
        }
    }

    /// The steps judged late so far.
    pub fn count(&self) -> u64 {
        self.late
    }

    fn judge(&mut self, answer: Option<&[f64]>, commanded: &[f64]) {
        if answer != Some(commanded) {
            self.late += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_late_when_the_sim_applied_another_command_than_its_answer() {
        let mut late = LateSteps::default();
        late.answered(0, &[0.2]);
        late.recorded(0, &[0.2]); // step 0 waited for its answer
        late.answered(1, &[0.5]);
        late.recorded(1, &[0.5]);
        late.answered(2, &[0.7]);
        late.recorded(2, &[0.5]); // the sim still held step 1's command
        assert_eq!(late.count(), 1);
    }

    #[test]
    fn a_record_before_its_answer_is_judged_when_the_answer_comes() {
        let mut late = LateSteps::default();
        late.recorded(1, &[0.4]);
        late.recorded(2, &[0.4]);
        assert_eq!(late.count(), 0, "not judged yet");
        late.answered(1, &[0.4]);
        late.answered(2, &[0.9]);
        assert_eq!(late.count(), 1, "step 2 applied step 1's command");
    }

    #[test]
    fn steps_never_answered_are_late_at_the_end_and_after_it() {
        let mut late = LateSteps::default();
        late.recorded(0, &[0.0]); // the command timeout passed: step 0 took the zero action
        late.recorded(3, &[0.1]);
        assert_eq!(late.count(), 0);
        late.finish();
        assert_eq!(late.count(), 2);
        late.recorded(4, &[0.1]);
        assert_eq!(late.count(), 3, "a record after the end is judged at once");
        late.answered(5, &[0.2]);
        late.recorded(5, &[0.2]);
        assert_eq!(late.count(), 3, "an answer that was there in time is not late");
    }

    #[test]
    fn a_transition_whose_command_landed_after_its_observation_is_late() {
        // A rollout answered the observation of step 5, but the copy had stepped 5 with the
        // command before, and the answer landed on step 6.
        let mut late = LateSteps::default();
        late.answered(5, &[0.3]);
        late.recorded(5, &[0.1]);
        late.recorded(6, &[0.3]);
        late.finish();
        assert_eq!(late.count(), 2);
        let mut on_time = LateSteps::default();
        on_time.answered(7, &[0.3]);
        on_time.recorded(7, &[0.3]);
        on_time.finish();
        assert_eq!(on_time.count(), 0);
    }
}
