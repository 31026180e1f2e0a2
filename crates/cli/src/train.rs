//! `wgail train`, `wgail weights` and `wgail report`: the trainer node with a progress bar, the
//! live weights table for people without ROS, and a run's plots.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context as _, Result};
use futures::StreamExt;
use indicatif::{ProgressBar, ProgressStyle};
use wgail_experiment::layout::{EVALUATION_FILE, PROVENANCE_FILE, REPORT_DIR, SUMMARY_FILE};
use wgail_experiment::summary::{operator_weights, Summary};
use wgail_msgs::DemoWeights;
use wgail_policy_node::Evaluation;
use wgail_ros::{qos, topics, DdsArgs};
use wgail_trainer_node::args::TrainerArgs;

pub fn train(args: TrainerArgs) -> Result<()> {
    let quiet = args.quiet;
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(0) };
    bar.set_style(ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} steps, eta {eta} | {msg}",
    )?);
    let progress_bar = bar.clone();
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let (summary, run) =
        runtime.block_on(wgail_trainer_node::node::run(args, wgail_ros::shutdown_signal(), move |p| {
            progress_bar.set_length(p.total_steps);
            progress_bar.set_position(p.env_steps);
            progress_bar.set_message(format!(
                "D acc agent {:.2} demo {:.2}, estimations {}, eval return {:.0}, {:.0} steps/s ({})",
                p.disc_agent_accuracy,
                p.disc_demo_accuracy,
                p.weight_estimations,
                p.eval_return,
                p.steps_per_second,
                phase_times(p)
            ));
        }))?;
    bar.finish_and_clear();
    print_summary(&summary, &run);
    Ok(())
}

/// The last iteration's phases in milliseconds, the idle ones left out:
/// `ms: rollout 98, policy 71, D 43, reward 2, eval 470`.
fn phase_times(p: &wgail_msgs::TrainerStatus) -> String {
    let phases = [
        ("rollout", p.rollout_s),
        ("policy", p.policy_update_s),
        ("D", p.discriminator_s),
        ("reward", p.reward_s),
        ("weights", p.weight_estimation_s),
        ("eval", p.evaluation_s),
        ("checkpoint", p.checkpoint_s),
    ];
    let shown: Vec<String> =
        phases.iter().filter(|(_, s)| *s >= 5e-4).map(|(name, s)| format!("{name} {:.0}", s * 1e3)).collect();
    format!("ms: {}", shown.join(", "))
}

/// A weight for people: three decimals, or two significant digits when it is that small, so a
/// weight near zero does not read as zero.
fn shown_weight(weight: f64) -> String {
    if weight != 0.0 && weight.abs() < 5e-4 {
        format!("{weight:.1e}")
    } else {
        format!("{weight:.3}")
    }
}

/// A run's outcome for people: the weights per operator, the figures, and where things are.
/// Returns the policy node's evaluation, when it wrote one.
fn print_summary(summary: &Summary, run: &Path) -> Option<Evaluation> {
    let stopped = if summary.stopped_early { ", stopped early: resume with --resume" } else { "" };
    println!("{} on {} ({} env steps){stopped}", summary.method.name(), summary.task, summary.env_steps);
    if let (Some(ret), Some(x)) = (summary.final_return, summary.final_x) {
        println!("final return {ret:.1}, final x {x:.2} (in-process evaluations, mean of the last ones)");
    }
    println!("{:<16} {:>6} {:>8} {:>12} {:>11}", "operator", "demos", "pairs", "mean weight", "confidence");
    for (operator, o) in &summary.operators {
        let confidence = o.confidence.map_or("-".to_owned(), |c| format!("{c:.2}"));
        println!("{operator:<16} {:>6} {:>8} {:>12} {confidence:>11}", o.demos, o.pairs, shown_weight(o.mean_weight));
    }
    if let Some(auc) = summary.best_operator_auc {
        println!("ROC AUC of the weights for the most confident operator's pairs: {auc:.3}");
    }
    let evaluation_file = run.join(EVALUATION_FILE);
    let evaluation = match std::fs::read_to_string(&evaluation_file).ok().map(|text| serde_json::from_str(&text)) {
        Some(Ok(evaluation)) => {
            println!("policy node: {evaluation}");
            Some(evaluation)
        }
        Some(Err(e)) => {
            println!("policy node: {} is unreadable: {e}", evaluation_file.display());
            None
        }
        None => None,
    };
    for bag in bags_of(run) {
        println!("bag:         {bag}");
    }
    match wgail_rl::train::resolve_checkpoint(run) {
        Ok(latest) => println!("checkpoint:  {}", latest.display()),
        Err(_) => println!("checkpoints: none in {}", run.display()),
    }
    println!("report:      {}", run.join(REPORT_DIR).display());
    println!(
        "run:         {}  (summary.json, weights.jsonl, metrics.jsonl, config.yaml, provenance.json)",
        run.display()
    );
    evaluation
}

/// The bags a run was trained on, from its provenance.
fn bags_of(run: &Path) -> Vec<String> {
    let provenance = std::fs::read_to_string(run.join(PROVENANCE_FILE)).ok();
    let value = provenance.and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok()).unwrap_or_default();
    value["bags"].as_array().into_iter().flatten().filter_map(|b| b["path"].as_str().map(str::to_owned)).collect()
}

#[derive(clap::Args)]
pub struct WeightsArgs {
    /// Print the first table and exit (transient-local: a trainer's latest weights arrive at once).
    #[arg(long)]
    once: bool,
    /// Give up after this many seconds without a message.
    #[arg(long, default_value_t = 30.0, value_parser = wgail_ros::seconds)]
    timeout: f64,
    /// Also list every demonstration, not only the operators.
    #[arg(long)]
    demos: bool,
    /// Print every message, also the periodic ones whose weights have not changed.
    #[arg(long)]
    every: bool,
    #[command(flatten)]
    dds: DdsArgs,
}

fn print_table(message: &DemoWeights, demos: bool) {
    println!("iteration {}, {} env steps, β {}", message.iteration, message.env_steps, message.beta);
    println!("{:<16} {:>6} {:>8} {:>12}", "operator", "demos", "pairs", "mean weight");
    for (operator, o) in operator_weights(&message.demos, |_| None) {
        println!("{operator:<16} {:>6} {:>8} {:>12}", o.demos, o.pairs, shown_weight(o.mean_weight));
    }
    if demos {
        println!("{:<28} {:<16} {:>6} {:>8} {:>8} {:>8}", "demo", "operator", "steps", "mean", "min", "max");
        for d in &message.demos {
            println!(
                "{:<28} {:<16} {:>6} {:>8} {:>8} {:>8}",
                d.demo_id,
                d.operator_name,
                d.steps,
                shown_weight(d.mean_weight),
                shown_weight(d.min_weight),
                shown_weight(d.max_weight)
            );
        }
    }
}

/// Subscribes to `/wgail/demo_weights` and prints a table whenever the weights change, until
/// SIGINT or SIGTERM.
pub fn watch(args: WeightsArgs) -> Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    runtime.block_on(async {
        let context = args.dds.config()?.context()?;
        let participant = wgail_ros::ParticipantWatch::new(&context);
        let mut node = wgail_ros::spinning_node(&context, "/wgail", "weights_watch")?;
        let subscription =
            wgail_ros::subscription::<DemoWeights>(&mut node, topics::DEMO_WEIGHTS, &qos::demo_weights())?;
        let stream = subscription.async_stream();
        futures::pin_mut!(stream);
        let shutdown = wgail_ros::shutdown_signal();
        tokio::pin!(shutdown);
        let mut printed: Option<Vec<wgail_msgs::DemoWeight>> = None;
        loop {
            let next = tokio::select! {
                _ = &mut shutdown => return Ok(()),
                next = tokio::time::timeout(Duration::from_secs_f64(args.timeout), stream.next()) => next,
                stopped = participant.stopped() => return Err(stopped.into()),
            };
            match next {
                Err(_) => anyhow::bail!(
                    "no {} message within {} s (is a trainer running on this domain?)",
                    topics::DEMO_WEIGHTS,
                    args.timeout
                ),
                Ok(None) => return Ok(()),
                Ok(Some(Err(e))) => tracing::warn!("{}: a sample could not be read: {e:?}", topics::DEMO_WEIGHTS),
                Ok(Some(Ok((message, _)))) => {
                    if !args.every && printed.as_ref() == Some(&message.demos) {
                        continue; // a periodic repeat of weights already shown
                    }
                    print_table(&message, args.demos);
                    if args.once {
                        return Ok(());
                    }
                    println!();
                    printed = Some(message.demos);
                }
            }
        }
    })
}

/// Redraws a trainer run's plots into `<run>/report/` and prints its summary, with Eq. 19's
/// terms where asked (at `checkpoint`, or the last one).
pub fn report(run: PathBuf, skill: Option<PathBuf>, terms: bool, checkpoint: Option<PathBuf>) -> Result<()> {
    wgail_experiment::report::write(&run).with_context(|| format!("drawing the report of {}", run.display()))?;
    let path = run.join(SUMMARY_FILE);
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let summary: Summary =
        serde_json::from_str(&text).with_context(|| format!("{}: not a trainer summary", path.display()))?;
    let evaluation = print_summary(&summary, &run);
    if terms {
        print_terms(&run, checkpoint)?;
    }
    let Some(skill) = skill else { return Ok(()) };
    // The skill's figure, by the protocol operator skills are judged by.
    let loaded = wgail_rl::checkpoint::load_policy(&wgail_rl::train::resolve_checkpoint(&skill)?)?;
    let mut env = wgail_envs::Env::new(loaded.task)?;
    let episodes = wgail_rl::eval::SKILL_EVAL_EPISODES;
    let skill_figure = wgail_rl::eval::evaluate_with(
        &loaded.policy,
        &mut env,
        episodes,
        loaded.counters.env_steps,
        wgail_rl::eval::EvalAction::Sampled,
    )?;
    let policy_x = evaluation.and_then(|e| {
        let xs: Vec<f64> = e.complete().map(|episode| episode.final_x).collect();
        (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
    });
    let verdict = wgail_experiment::summary::verdict(policy_x, skill_figure.mean_final_x(), summary.best_operator_auc);
    for line in &verdict.lines {
        println!("verdict: {line}");
    }
    println!("verdict: the skill is {} ({episodes} sampled episodes)", skill.display());
    anyhow::ensure!(!verdict.failed, "this run missed the bar (see the verdict lines above)");
    Ok(())
}

/// Eq. 19's terms at one of the run's checkpoints (its last by default), on the bags it was
/// trained on, as its provenance names them.
fn print_terms(run: &Path, checkpoint: Option<PathBuf>) -> Result<()> {
    let checkpoint = match checkpoint {
        Some(dir) => dir,
        None => wgail_rl::train::resolve_checkpoint(run)?,
    };
    let bags: Vec<PathBuf> = bags_of(run).into_iter().map(PathBuf::from).collect();
    anyhow::ensure!(!bags.is_empty(), "{} names no bags the run was trained on", run.join(PROVENANCE_FILE).display());
    if let Some(bag) = bags.iter().find(|bag| !bag.exists()) {
        anyhow::bail!("the run's bag {} is not there (run from where it was trained)", bag.display());
    }
    let trainer = wgail_experiment::run::Trainer::resume(&checkpoint, &bags, None, None)
        .with_context(|| format!("opening {}", checkpoint.display()))?;
    let terms = wgail_experiment::eq19::Eq19Terms::of(&trainer)?;
    print!("at {}: {}", checkpoint.display(), terms.table());
    println!("{}", terms.reading());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::shown_weight;

    #[test]
    fn a_weight_near_zero_does_not_read_as_zero() {
        assert_eq!(shown_weight(1.27734), "1.277");
        assert_eq!(shown_weight(0.0), "0.000");
        assert_eq!(shown_weight(2.37e-5), "2.4e-5");
        assert_eq!(shown_weight(0.0026), "0.003");
    }
}
