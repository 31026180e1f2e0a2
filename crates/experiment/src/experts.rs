//! Picking a task's three operator skills from finished expert runs: the best run's final
//! checkpoint (ckpt3), and its earlier checkpoints closest to 20% (ckpt1) and 50% (ckpt2) of
//! ckpt3's return, the paper's low and middle quality demonstrators. Each pick is evaluated
//! afresh with the project's protocol and exported as a policy-only checkpoint that carries the
//! evaluation it was picked by; `experts.json` records the choice.

use std::path::{Path, PathBuf};

use wgail_envs::{Env, Task};
use wgail_rl::checkpoint::{self, LoadedPolicy};
use wgail_rl::eval::{evaluate, final_figures, Evaluation, EVAL_SEED_BASE, FINAL_EVALUATIONS};
use wgail_rl::train::checkpoints;

use crate::error::{ExperimentError, Result};
use crate::provenance::git_commit;

/// The fractions of the best return that ckpt1 and ckpt2 aim at.
pub const EXPERT_TARGETS: [(&str, f64); 2] = [("ckpt1", 0.2), ("ckpt2", 0.5)];

/// The file in the output directory that records the picks.
pub const EXPERTS_FILE: &str = "experts.json";

/// One run's final figure (the mean of its last evaluations).
pub struct RunFinal {
    pub run: PathBuf,
    pub last_checkpoint: PathBuf,
    pub policy: LoadedPolicy,
    pub final_return: f64,
    pub final_x: f64,
}

/// One picked skill, as evaluated for the pick.
pub struct Pick {
    pub name: &'static str,
    pub source: PathBuf,
    pub evaluation: Evaluation,
    pub fraction_of_best: f64,
}

pub struct Picks {
    pub task: Task,
    pub runs: Vec<RunFinal>,
    /// ckpt1, ckpt2, ckpt3.
    pub skills: Vec<Pick>,
}

impl Picks {
    /// The mean over the runs of their final return and final x.
    pub fn seed_means(&self) -> (f64, f64) {
        let n = self.runs.len() as f64;
        (
            self.runs.iter().map(|r| r.final_return).sum::<f64>() / n,
            self.runs.iter().map(|r| r.final_x).sum::<f64>() / n,
        )
    }
}

fn run_final(run: &Path) -> Result<RunFinal> {
    let last = checkpoints(run)?
        .pop()
        .ok_or_else(|| ExperimentError::Refused(format!("{}: no checkpoints", run.display())))?;
    let policy = checkpoint::load_policy(&last)?;
    let (final_return, final_x) = final_figures(&policy.evaluations)
        .ok_or_else(|| ExperimentError::Refused(format!("{}: no evaluations", last.display())))?;
    Ok(RunFinal { run: run.to_owned(), last_checkpoint: last, policy, final_return, final_x })
}

/// Picks the skills from `runs` (one task), evaluating with `episodes` episodes, and exports
/// them with `experts.json` into `out`.
pub fn pick_experts(runs: &[PathBuf], episodes: usize, out: &Path) -> Result<Picks> {
    let finals = runs.iter().map(|run| run_final(run)).collect::<Result<Vec<_>>>()?;
    let Some(first) = finals.first() else { return Err(ExperimentError::Refused("no runs to pick from".into())) };
    let task = first.policy.task;
    if let Some(other) = finals.iter().find(|f| f.policy.task != task) {
        return Err(ExperimentError::Refused(format!("{} is {}, not {task}", other.run.display(), other.policy.task)));
    }
    let best = finals.iter().max_by(|a, b| a.final_return.total_cmp(&b.final_return)).expect("at least one run");

    let mut env = Env::new(task)?;
    let mut scored = Vec::new();
    for checkpoint in checkpoints(&best.run)? {
        let loaded = checkpoint::load_policy(&checkpoint)?;
        let evaluation = evaluate(&loaded.policy, &mut env, episodes, loaded.counters.env_steps)?;
        scored.push((checkpoint, evaluation));
    }
    let (_, best_eval) =
        scored.iter().find(|(c, _)| *c == best.last_checkpoint).expect("the last checkpoint was scored");
    let best_return = best_eval.mean_return();
    let pick = |name, source: &Path, evaluation: &Evaluation| Pick {
        name,
        source: source.to_owned(),
        evaluation: evaluation.clone(),
        fraction_of_best: evaluation.mean_return() / best_return,
    };
    let mut skills = vec![];
    for (name, fraction) in EXPERT_TARGETS {
        let target = fraction * best_return;
        let distance = |evaluation: &Evaluation| (evaluation.mean_return() - target).abs();
        let (checkpoint, evaluation) = scored
            .iter()
            .filter(|(c, _)| *c != best.last_checkpoint)
            .min_by(|a, b| distance(&a.1).total_cmp(&distance(&b.1)))
            .ok_or_else(|| {
                ExperimentError::Refused(format!("{}: the best run has only its final checkpoint", best.run.display()))
            })?;
        skills.push(pick(name, checkpoint, evaluation));
    }
    skills.push(pick("ckpt3", &best.last_checkpoint, best_eval));
    let picks = Picks { task, runs: finals, skills };
    export(&picks, episodes, out)?;
    Ok(picks)
}

/// Writes each pick as a policy-only checkpoint `out/<name>`, and `out/experts.json`.
fn export(picks: &Picks, episodes: usize, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(ExperimentError::io(out))?;
    let mut skills = vec![];
    for pick in &picks.skills {
        let (mut learner, provenance) = checkpoint::resume(&pick.source, wgail_rl::Device::Cpu, None)?;
        // The export carries the evaluation it was picked by, so its quality travels with it.
        learner.evaluations = vec![pick.evaluation.clone()];
        checkpoint::save(&learner, &out.join(pick.name), &provenance, false)?;
        let evaluation = &pick.evaluation;
        skills.push(serde_json::json!({
            "name": pick.name, "source": pick.source, "trained_by_commit": provenance.git_commit, "env_steps": evaluation.env_steps,
            "episodes": evaluation.returns.len(), "mean_return": evaluation.mean_return(),
            "mean_final_x": evaluation.mean_final_x(), "returns": evaluation.returns, "final_x": evaluation.final_x,
            "fraction_of_best": pick.fraction_of_best,
        }));
    }
    let seeds: Vec<_> = picks
        .runs
        .iter()
        .map(|f| {
            serde_json::json!({
                "run": f.run, "seed": f.policy.config.seed, "env_steps": f.policy.counters.env_steps,
                "last_checkpoint": f.last_checkpoint, "final_return": f.final_return, "final_x": f.final_x,
            })
        })
        .collect();
    let (mean_return, mean_x) = picks.seed_means();
    let protocol = format!(
        "mean action, {episodes} episodes from seeds {EVAL_SEED_BASE}.., final figure = mean of the last {FINAL_EVALUATIONS} evaluations"
    );
    let summary = serde_json::json!({
        "task": picks.task, "protocol": protocol,
        "seeds": seeds, "seed_mean_final_return": mean_return, "seed_mean_final_x": mean_x,
        "skills": skills, "picked_by_commit": git_commit(),
    });
    crate::layout::write_json(&out.join(EXPERTS_FILE), &summary)
}
