//! Training data by bag replay: demonstration bags, as the recorder wrote them, into the pairs
//! the discriminator and BC train on.

use std::collections::BTreeSet;
use std::path::PathBuf;

use wgail_bag::weights::{bag_sha256, BagRef};
use wgail_bag::{Dataset, ReadMode};
use wgail_envs::Task;
use wgail_rl::gail::{DemoInfo, Demonstrations};

use crate::error::{ExperimentError, Result};

/// The demonstrations of some bags, with where each pair came from.
pub struct BagDemonstrations {
    pub demos: Demonstrations,
    /// For each pair: its bag and its step within the demonstration.
    pub origin: Vec<(String, u64)>,
    /// The bags with their content hashes, for provenance.
    pub bags: Vec<BagRef>,
    /// The tasks the bags were recorded on, as their env specs name them.
    pub tasks: BTreeSet<String>,
    pub warnings: Vec<String>,
}

/// The task to train on: the configured one if the user `named` it, else the one the bags were
/// recorded on; with a note for the log whenever the two are not simply the same.
pub fn task_for_bags(configured: Task, named: bool, recorded: &BTreeSet<String>) -> Result<(Task, Option<String>)> {
    let listed = || recorded.iter().map(String::as_str).collect::<Vec<_>>().join(", ");
    if recorded.is_empty() || (recorded.len() == 1 && recorded.contains(configured.id())) {
        return Ok((configured, None));
    }
    if named {
        return Ok((
            configured,
            Some(format!("the bags were recorded on {}; training on {configured}, as asked", listed())),
        ));
    }
    let (Some(id), 1) = (recorded.first(), recorded.len()) else {
        let several =
            format!("the bags were recorded on several tasks ({}); name the one to train on with --task", listed());
        return Err(ExperimentError::Refused(several));
    };
    Ok(match id.parse::<Task>() {
        Ok(task) => (task, Some(format!("training on {task}, the task the bags were recorded on"))),
        Err(_) => (configured, Some(format!("the bags were recorded on '{id}', which is not a task here; training on {configured} (choose with --task)"))),
    })
}

/// Reads every bag strictly (a damaged bag is an error, not a silent partial dataset).
/// Aborted demonstrations are left out, and said so in the warnings.
pub fn load(bags: &[PathBuf]) -> Result<BagDemonstrations> {
    if bags.is_empty() {
        return Err(ExperimentError::Refused("no demonstration bags given".into()));
    }
    let dataset = Dataset::read(bags, ReadMode::Strict)?;
    let mut warnings = dataset.warnings.clone();
    let mut demos = Demonstrations {
        observation_dim: dataset.observation_dim,
        action_dim: dataset.action_dim,
        observations: vec![],
        actions: vec![],
        demo_of_pair: vec![],
        demos: vec![],
    };
    let mut origin = vec![];
    for demo in &dataset.demonstrations {
        if !demo.is_complete() {
            let why =
                if demo.aborted { "was aborted" } else { "never ended (the recording stopped while it was open)" };
            warnings.push(format!("{}: demonstration {} {why}; left out", demo.source_bag.display(), demo.demo_id));
            continue;
        }
        let index = demos.demos.len() as u32;
        demos.demos.push(DemoInfo {
            demo_id: demo.demo_id.clone(),
            operator_name: demo.operator_name.clone(),
            confidence: demo.confidence,
        });
        demos.observations.extend(demo.observations.iter().map(|&x| x as f32));
        demos.actions.extend(demo.actions.iter().map(|&a| a as f32));
        demos.demo_of_pair.extend(std::iter::repeat_n(index, demo.len()));
        let bag = demo.source_bag.display().to_string();
        origin.extend(demo.steps.iter().map(|&step| (bag.clone(), step)));
    }
    if demos.is_empty() {
        let listed = bags.iter().map(|b| b.display().to_string()).collect::<Vec<_>>().join(", ");
        return Err(ExperimentError::Refused(format!("the bags {listed} hold no complete demonstration")));
    }
    let bags = bags
        .iter()
        .map(|path| Ok(BagRef { path: path.display().to_string(), sha256: bag_sha256(path)? }))
        .collect::<Result<Vec<_>>>()?;
    Ok(BagDemonstrations { demos, origin, bags, tasks: dataset.tasks, warnings })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tasks(ids: &[&str]) -> BTreeSet<String> {
        ids.iter().map(|id| id.to_string()).collect()
    }

    #[test]
    fn the_bags_task_is_used_unless_the_user_named_one() {
        let hopper = tasks(&["Hopper-v5"]);
        assert_eq!(task_for_bags(Task::HalfCheetah, false, &hopper).unwrap().0, Task::Hopper);
        let (task, note) = task_for_bags(Task::HalfCheetah, true, &hopper).unwrap();
        assert_eq!(
            (task, note.unwrap()),
            (Task::HalfCheetah, "the bags were recorded on Hopper-v5; training on HalfCheetah-v5, as asked".into())
        );
        assert_eq!(task_for_bags(Task::Hopper, false, &hopper).unwrap(), (Task::Hopper, None));
        assert_eq!(
            task_for_bags(Task::Walker2d, false, &tasks(&[])).unwrap(),
            (Task::Walker2d, None),
            "bags without an env spec"
        );
    }

    #[test]
    fn a_robots_task_keeps_the_configured_one_and_mixed_bags_need_a_choice() {
        let (task, note) = task_for_bags(Task::HalfCheetah, false, &tasks(&["cheetah-bridge"])).unwrap();
        assert_eq!(task, Task::HalfCheetah);
        assert!(note.unwrap().contains("'cheetah-bridge', which is not a task here"));
        let err =
            task_for_bags(Task::HalfCheetah, false, &tasks(&["Hopper-v5", "Walker2d-v5"])).unwrap_err().to_string();
        assert_eq!(
            err,
            "the bags were recorded on several tasks (Hopper-v5, Walker2d-v5); name the one to train on with --task"
        );
        assert_eq!(task_for_bags(Task::Hopper, true, &tasks(&["Hopper-v5", "Walker2d-v5"])).unwrap().0, Task::Hopper);
    }
}
