//! Picking a task's three operator skills from finished expert runs, and the rules they meet.
//!
//! Skills are judged as operators use them: [`SKILL_EVAL_EPISODES`] episodes of the sampled
//! action from fixed seeds, graded by final x-position (the paper's metric). ckpt3 is, among
//! the runs' last checkpoints that meet the rules ([`skill_violations`]), the one whose worst
//! episode goes furthest: a stability rule, since an operator must not fail now and then.
//! ckpt1 and ckpt2 are the checkpoints (of any run, but before ckpt3 in its own) nearest to 20%
//! and 50% of ckpt3's mean final x among those that meet the rules. Each pick is exported as a policy-only checkpoint that carries
//! the evaluation it was picked by; `experts.json` records the choice and the candidates tried.

use std::path::{Path, PathBuf};

use wgail_envs::{Env, Task};
use wgail_rl::checkpoint::{self, LoadedPolicy};
use wgail_rl::eval::{evaluate_with, final_figures, EvalAction, Evaluation, EVAL_SEED_BASE, FINAL_EVALUATIONS};
use wgail_rl::train::checkpoints;

use crate::error::{ExperimentError, Result};
use crate::provenance::git_commit;

/// The shares of ckpt3's mean final x that ckpt1 and ckpt2 aim at.
pub const EXPERT_TARGETS: [(&str, f64); 2] = [("ckpt1", 0.2), ("ckpt2", 0.5)];
/// How far (as a share of ckpt3) a graded skill may sit from its target.
pub const SHARE_TOLERANCE: f64 = 0.1;
/// No episode of a skill may end below this share of the skill's own mean final x.
pub const UNIMODAL_FLOOR: f64 = 0.5;
/// Episodes of the cheap first look at every checkpoint, before the nearest are judged in full.
pub const SCREEN_EPISODES: usize = 5;
/// Checkpoints judged in full for each graded skill, nearest to its target first, by default.
pub const CANDIDATES: usize = 16;
/// Each run's last checkpoints, judged in full as candidates for ckpt3.
pub const BEST_CANDIDATES: usize = 8;

/// The file in the output directory that records the picks.
pub const EXPERTS_FILE: &str = "experts.json";

/// Why a skill's episodes break the rules; empty when they meet them. `share` is the skill's
/// target share of ckpt3 (None for ckpt3), `best_mean_x` ckpt3's mean final x.
pub fn skill_violations(final_x: &[f64], episodes: usize, share: Option<f64>, best_mean_x: f64) -> Vec<String> {
    let mut broken = vec![];
    if final_x.len() < episodes {
        broken.push(format!("judged on {} episodes, not {episodes}", final_x.len()));
    }
    let mean = final_x.iter().sum::<f64>() / final_x.len().max(1) as f64;
    if mean.is_nan() || mean <= 0.0 {
        return [broken, vec![format!("does not move forward: mean final x {mean:.2}")]].concat();
    }
    if let Some((k, x)) = final_x.iter().enumerate().find(|(_, &x)| x < UNIMODAL_FLOOR * mean) {
        broken.push(format!(
            "episode {k} ends at x = {x:.2}, below {:.0}% of the skill's mean {mean:.2}",
            100.0 * UNIMODAL_FLOOR
        ));
    }
    if let Some(target) = share {
        let at = mean / best_mean_x;
        if (at - target).abs() > SHARE_TOLERANCE {
            broken.push(format!(
                "at {:.0}% of ckpt3's mean final x, outside {:.0} ± {:.0}%",
                100.0 * at,
                100.0 * target,
                100.0 * SHARE_TOLERANCE
            ));
        }
    }
    broken
}

/// One run's final figure (the mean of its last training evaluations).
pub struct RunFinal {
    pub run: PathBuf,
    pub last_checkpoint: PathBuf,
    pub policy: LoadedPolicy,
    pub final_return: f64,
    pub final_x: f64,
}

/// A checkpoint judged as a candidate for a skill.
pub struct Candidate {
    pub checkpoint: PathBuf,
    /// The mean final x of the first look ([`SCREEN_EPISODES`]), for ckpt1 and ckpt2.
    pub screen_mean_x: Option<f64>,
    pub evaluation: Evaluation,
    pub violations: Vec<String>,
}

impl Candidate {
    fn lowest_x(&self) -> f64 {
        lowest(&self.evaluation.final_x)
    }
}

/// One picked skill, as evaluated for the pick, and the candidates it was picked from.
pub struct Pick {
    pub name: &'static str,
    pub source: PathBuf,
    pub evaluation: Evaluation,
    pub share_of_best: f64,
    pub violations: Vec<String>,
    pub candidates: Vec<Candidate>,
}

pub struct Picks {
    pub task: Task,
    pub episodes: usize,
    /// Checkpoints judged in full for each graded skill.
    pub candidates: usize,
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

    /// Every rule a pick breaks, as "name: why".
    pub fn violations(&self) -> Vec<String> {
        self.skills.iter().flat_map(|p| p.violations.iter().map(move |v| format!("{}: {v}", p.name))).collect()
    }
}

fn judge(env: &mut Env, dir: &Path, episodes: usize) -> Result<Evaluation> {
    let loaded = checkpoint::load_policy(dir)?;
    Ok(evaluate_with(&loaded.policy, env, episodes, loaded.counters.env_steps, EvalAction::Sampled)?)
}

fn run_final(run: &Path) -> Result<RunFinal> {
    let last = checkpoints(run)?
        .pop()
        .ok_or_else(|| ExperimentError::Refused(format!("{}: no checkpoints", run.display())))?;
    let policy = checkpoint::load_policy(&last)?;
    let (final_return, final_x) = final_figures(&policy.evaluations, policy.config.final_evaluations)
        .ok_or_else(|| ExperimentError::Refused(format!("{}: no evaluations", last.display())))?;
    Ok(RunFinal { run: run.to_owned(), last_checkpoint: last, policy, final_return, final_x })
}

/// The lowest final x of an evaluation's episodes.
fn lowest(final_x: &[f64]) -> f64 {
    final_x.iter().copied().fold(f64::INFINITY, f64::min)
}

/// Picks, as `name`, the candidate that meets the rules and `better` ranks first, else the
/// first of all; the pick keeps every candidate judged.
fn pick(
    name: &'static str,
    candidates: Vec<Candidate>,
    best_x: f64,
    better: impl Fn(&Candidate, &Candidate) -> std::cmp::Ordering,
) -> Pick {
    let first = |meeting_rules: bool| {
        (0..candidates.len())
            .filter(|&i| !meeting_rules || candidates[i].violations.is_empty())
            .min_by(|&a, &b| better(&candidates[a], &candidates[b]))
    };
    let chosen = &candidates[first(true).or_else(|| first(false)).expect("at least one candidate")];
    Pick {
        name,
        source: chosen.checkpoint.clone(),
        evaluation: chosen.evaluation.clone(),
        share_of_best: chosen.evaluation.mean_final_x() / best_x,
        violations: chosen.violations.clone(),
        candidates,
    }
}

/// How far a pick has got: `done` of the phase's `total` checkpoints judged.
#[derive(Debug, Clone, Copy)]
pub struct PickProgress {
    /// "ckpt3", "screening" (every earlier checkpoint, on a few episodes), "ckpt1" or "ckpt2".
    pub phase: &'static str,
    pub done: usize,
    pub total: usize,
}

/// Picks the skills from `runs` (one task), judging each on `episodes` episodes and the
/// `candidates` nearest screened checkpoints for ckpt1 and ckpt2, and exports them with
/// `experts.json` into `out`. A pick that breaks a rule is still exported, and named
/// in [`Picks::violations`]. `progress` hears of every checkpoint judged.
pub fn pick_experts(
    runs: &[PathBuf],
    episodes: usize,
    candidates: usize,
    out: &Path,
    progress: &mut dyn FnMut(PickProgress),
) -> Result<Picks> {
    if candidates == 0 || episodes == 0 {
        return Err(ExperimentError::Refused("pick-experts needs at least one candidate and one episode".into()));
    }
    let finals = runs.iter().map(|run| run_final(run)).collect::<Result<Vec<_>>>()?;
    let Some(first) = finals.first() else { return Err(ExperimentError::Refused("no runs to pick from".into())) };
    let task = first.policy.task;
    if let Some(other) = finals.iter().find(|f| f.policy.task != task) {
        return Err(ExperimentError::Refused(format!("{} is {}, not {task}", other.run.display(), other.policy.task)));
    }
    let mut env = Env::new(task)?;

    // ckpt3: among each run's last checkpoints, the one whose worst episode goes furthest.
    let mut last_checkpoints = vec![];
    for run in &finals {
        let all = checkpoints(&run.run)?;
        last_checkpoints.extend_from_slice(&all[all.len().saturating_sub(BEST_CANDIDATES)..]);
    }
    let mut best_candidates = vec![];
    for (done, dir) in last_checkpoints.iter().enumerate() {
        progress(PickProgress { phase: "ckpt3", done, total: last_checkpoints.len() });
        let evaluation = judge(&mut env, dir, episodes)?;
        let violations = skill_violations(&evaluation.final_x, episodes, None, 1.0);
        best_candidates.push(Candidate { checkpoint: dir.clone(), screen_mean_x: None, evaluation, violations });
    }
    let best = pick("ckpt3", best_candidates, 1.0, |a, b| b.lowest_x().total_cmp(&a.lowest_x()));
    let best_x = best.evaluation.mean_final_x();
    let best = Pick { share_of_best: 1.0, ..best };
    let best_run = best.source.parent().and_then(Path::parent).expect("checkpoints/step-… in a run").to_owned();

    // ckpt1, ckpt2: any run's checkpoints, but none of ckpt3's run from ckpt3 on.
    let mut earlier = vec![];
    for run in &finals {
        earlier.extend(checkpoints(&run.run)?.into_iter().filter(|c| run.run != best_run || *c < best.source));
    }
    let (mut screened, total) = (vec![], earlier.len());
    for (done, dir) in earlier.into_iter().enumerate() {
        progress(PickProgress { phase: "screening", done, total });
        let screen = judge(&mut env, &dir, SCREEN_EPISODES.min(episodes))?;
        screened.push((dir, screen.mean_final_x()));
    }
    if screened.is_empty() {
        return Err(ExperimentError::Refused(format!("{}: no checkpoint before ckpt3", best_run.display())));
    }
    let mut skills = vec![];
    for (name, share) in EXPERT_TARGETS {
        let target = share * best_x;
        screened.sort_by(|a, b| (a.1 - target).abs().total_cmp(&(b.1 - target).abs()));
        let mut judged = vec![];
        let total = screened.len().min(candidates);
        for (done, (dir, screen_mean_x)) in screened.iter().take(candidates).enumerate() {
            progress(PickProgress { phase: name, done, total });
            let evaluation = judge(&mut env, dir, episodes)?;
            let violations = skill_violations(&evaluation.final_x, episodes, Some(share), best_x);
            judged.push(Candidate {
                checkpoint: dir.clone(),
                screen_mean_x: Some(*screen_mean_x),
                evaluation,
                violations,
            });
        }
        let distance = |c: &Candidate| (c.evaluation.mean_final_x() - target).abs();
        skills.push(pick(name, judged, best_x, |a, b| distance(a).total_cmp(&distance(b))));
    }
    skills.push(best);
    let picks = Picks { task, episodes, candidates, runs: finals, skills };
    export(&picks, out)?;
    Ok(picks)
}

fn evaluation_json(evaluation: &Evaluation) -> serde_json::Value {
    let min_x = lowest(&evaluation.final_x);
    serde_json::json!({
        "env_steps": evaluation.env_steps, "episodes": evaluation.returns.len(),
        "mean_return": evaluation.mean_return(), "mean_final_x": evaluation.mean_final_x(), "min_final_x": min_x,
        "returns": evaluation.returns, "final_x": evaluation.final_x,
    })
}

/// Writes each pick as a policy-only checkpoint `out/<name>`, and `out/experts.json`.
fn export(picks: &Picks, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(ExperimentError::io(out))?;
    let mut skills = vec![];
    for pick in &picks.skills {
        let (mut learner, provenance) = checkpoint::resume(&pick.source, wgail_rl::Device::Cpu, None)?;
        // The export carries the evaluation it was picked by, so its quality travels with it.
        learner.evaluations = vec![pick.evaluation.clone()];
        checkpoint::save(&learner, &out.join(pick.name), &provenance, false)?;
        let mut skill = evaluation_json(&pick.evaluation);
        let candidates: Vec<_> = pick
            .candidates
            .iter()
            .map(|c| {
                serde_json::json!({
                    "checkpoint": c.checkpoint, "screen_mean_final_x": c.screen_mean_x,
                    "mean_final_x": c.evaluation.mean_final_x(), "min_final_x": c.lowest_x(),
                    "violations": c.violations,
                })
            })
            .collect();
        let extra = serde_json::json!({
            "name": pick.name, "source": pick.source, "trained_by_commit": provenance.git_commit,
            "share_of_best_final_x": pick.share_of_best, "violations": pick.violations, "candidates": candidates,
        });
        skill.as_object_mut().unwrap().extend(extra.as_object().unwrap().clone());
        skills.push(skill);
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
    let (episodes, candidates) = (picks.episodes, picks.candidates);
    let protocol = format!(
        "skills: sampled action (the skill's Gaussian, clipped, as operators act), {episodes} episodes from seeds \
         {EVAL_SEED_BASE}..; seeds' final figures: mean action, mean of the last {FINAL_EVALUATIONS} training evaluations"
    );
    let picked_by = format!(
        "ckpt3: among each run's last {BEST_CANDIDATES} checkpoints with every episode at {floor:.0}% of its mean \
         or more, the one whose lowest episode goes furthest. ckpt1, ckpt2: every checkpoint of the runs (in ckpt3's \
         run, those before it) screened on \
         {SCREEN_EPISODES} episodes; the {candidates} nearest to 20% and 50% of ckpt3's mean final x judged on \
         {episodes}; the nearest that meets the rules (every episode at {floor:.0}% of the skill's mean or more, \
         within {tol:.0} points of its share)",
        floor = 100.0 * UNIMODAL_FLOOR,
        tol = 100.0 * SHARE_TOLERANCE
    );
    let summary = serde_json::json!({
        "task": picks.task, "protocol": protocol, "picked_by": picked_by,
        "seeds": seeds, "seed_mean_final_return": mean_return, "seed_mean_final_x": mean_x,
        "skills": skills, "violations": picks.violations(), "picked_by_commit": git_commit(),
    });
    crate::layout::write_json(&out.join(EXPERTS_FILE), &summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: usize = 4;

    #[test]
    fn a_skill_that_sometimes_stands_still_is_bimodal() {
        assert!(skill_violations(&[100.0, 96.0, 104.0, 100.0], N, None, 100.0).is_empty());
        let broken = skill_violations(&[100.0, 0.2, 104.0, 100.0], N, None, 100.0);
        assert_eq!(broken.len(), 1, "{broken:?}");
        assert!(broken[0].contains("episode 1 ends at x = 0.20"), "{broken:?}");
        let backwards = skill_violations(&[-1.0, -2.0, -1.0, -1.0], N, None, 100.0);
        assert!(backwards[0].contains("does not move forward"), "{backwards:?}");
    }

    #[test]
    fn a_graded_skill_must_sit_within_ten_points_of_its_share() {
        let at = |x: f64| skill_violations(&[x; N], N, Some(0.2), 100.0);
        assert!(at(20.0).is_empty() && at(10.5).is_empty() && at(29.5).is_empty());
        assert!(at(31.0)[0].contains("at 31% of ckpt3's mean final x, outside 20 ± 10%"), "{:?}", at(31.0));
        assert!(!at(9.0).is_empty());
    }

    #[test]
    fn too_few_episodes_are_named() {
        let broken = skill_violations(&[100.0; 3], N, None, 100.0);
        assert_eq!(broken, vec!["judged on 3 episodes, not 4".to_string()]);
    }

    /// The rules, on the figures each task's experts.json recorded for its shipped skills.
    #[test]
    fn every_shipped_skill_is_unimodal_and_graded() {
        let experts = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experts");
        let mut broken = vec![];
        let mut tasks = 0;
        for dir in std::fs::read_dir(&experts).unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_dir()) {
            let path = dir.join(EXPERTS_FILE);
            let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let picks: serde_json::Value = serde_json::from_str(&text).unwrap();
            tasks += 1;
            let final_x = |name: &str| -> Vec<f64> {
                let skill = picks["skills"].as_array().unwrap().iter().find(|s| s["name"] == name);
                let xs =
                    skill.unwrap_or_else(|| panic!("{}: no {name}", path.display()))["final_x"].as_array().unwrap();
                xs.iter().map(|x| x.as_f64().unwrap()).collect()
            };
            let best = final_x("ckpt3");
            let best_mean = best.iter().sum::<f64>() / best.len() as f64;
            let rules = [("ckpt1", Some(0.2)), ("ckpt2", Some(0.5)), ("ckpt3", None)];
            for (name, share) in rules {
                for why in skill_violations(&final_x(name), wgail_rl::eval::SKILL_EVAL_EPISODES, share, best_mean) {
                    broken.push(format!("{}/{name}: {why}", dir.display()));
                }
            }
        }
        assert_eq!(tasks, 4, "HalfCheetah, Hopper, Walker2d and Ant each ship their skills");
        assert!(broken.is_empty(), "shipped skills that break the rules:\n{}", broken.join("\n"));
    }
}
