//! Training data by bag replay: demonstration bags, as the recorder wrote them, into the pairs
//! the discriminator and BC train on.

use std::collections::BTreeSet;
use std::path::PathBuf;

use rand::SeedableRng;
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

impl BagDemonstrations {
    /// A random `pairs` of the pairs (all of them when there are no more), the same for the same
    /// `seed`, kept in their order; demonstrations left without a pair are dropped. The
    /// reference code trains on a random 1,000 of a stage's pairs (its `--traj-size`).
    pub fn subsample(self, pairs: usize, seed: u64) -> BagDemonstrations {
        let n = self.demos.len();
        if pairs >= n {
            return self;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5ab5);
        let mut kept = rand::seq::index::sample(&mut rng, n, pairs).into_vec();
        kept.sort_unstable();
        let (od, ad) = (self.demos.observation_dim, self.demos.action_dim);
        let mut demos = Demonstrations {
            observation_dim: od,
            action_dim: ad,
            observations: Vec::with_capacity(pairs * od),
            actions: Vec::with_capacity(pairs * ad),
            demo_of_pair: Vec::with_capacity(pairs),
            demos: vec![],
        };
        let mut renumbered: Vec<Option<u32>> = vec![None; self.demos.demos.len()];
        let mut origin = Vec::with_capacity(pairs);
        for i in kept {
            let old = self.demos.demo_of_pair[i] as usize;
            let new = *renumbered[old].get_or_insert_with(|| {
                demos.demos.push(self.demos.demos[old].clone());
                demos.demos.len() as u32 - 1
            });
            demos.observations.extend_from_slice(&self.demos.observations[i * od..(i + 1) * od]);
            demos.actions.extend_from_slice(&self.demos.actions[i * ad..(i + 1) * ad]);
            demos.demo_of_pair.push(new);
            origin.push(self.origin[i].clone());
        }
        let mut warnings = self.warnings;
        warnings.push(format!("training on a random {pairs} of the bags' {n} pairs (demo_pairs)"));
        BagDemonstrations { demos, origin, warnings, ..self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three_demos() -> BagDemonstrations {
        let demo = |id: &str| DemoInfo { demo_id: id.into(), operator_name: id.into(), confidence: None };
        BagDemonstrations {
            demos: Demonstrations {
                observation_dim: 2,
                action_dim: 1,
                observations: (0..20).map(|v| v as f32).collect(),
                actions: (0..10).map(|v| v as f32).collect(),
                demo_of_pair: vec![0, 0, 0, 0, 1, 2, 2, 2, 2, 2],
                demos: vec![demo("a"), demo("b"), demo("c")],
            },
            origin: (0..10).map(|i| ("bag".to_string(), i)).collect(),
            bags: vec![],
            tasks: BTreeSet::new(),
            warnings: vec![],
        }
    }

    #[test]
    fn a_pair_subset_is_seeded_ordered_and_keeps_each_pair_whole() {
        let subset = three_demos().subsample(4, 7);
        assert_eq!(subset.demos.len(), 4);
        let steps: Vec<u64> = subset.origin.iter().map(|(_, step)| *step).collect();
        assert!(steps.windows(2).all(|w| w[0] < w[1]), "{steps:?}");
        for (k, &step) in steps.iter().enumerate() {
            let i = step as usize;
            assert_eq!(subset.demos.actions[k], i as f32);
            assert_eq!(subset.demos.observations[2 * k..2 * k + 2], [2.0 * i as f32, 2.0 * i as f32 + 1.0]);
            let name = &subset.demos.demos[subset.demos.demo_of_pair[k] as usize].demo_id;
            assert_eq!(name, ["a", "a", "a", "a", "b", "c", "c", "c", "c", "c"][i]);
        }
        let used: BTreeSet<u32> = subset.demos.demo_of_pair.iter().copied().collect();
        assert_eq!(used.len(), subset.demos.demos.len(), "a demonstration without pairs was kept");
        assert_eq!(steps, three_demos().subsample(4, 7).origin.iter().map(|(_, s)| *s).collect::<Vec<_>>());
        assert_ne!(steps, three_demos().subsample(4, 8).origin.iter().map(|(_, s)| *s).collect::<Vec<_>>());
        assert_eq!(three_demos().subsample(10, 7).demos.len(), 10);
    }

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
