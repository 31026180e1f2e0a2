//! `wgail ppo`: train, resume, evaluate and export policies on the env reward (experts), by PPO
//! or, with `algorithm: trpo` in the config (configs/trpo.yaml), TRPO.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use wgail_envs::{Env, Task};
use wgail_experiment::expert_run::ExpertRun;
use wgail_experiment::layout::read_yaml;
use wgail_rl::checkpoint;
use wgail_rl::config::PpoConfig;
use wgail_rl::eval::{evaluate_with, final_figures, EvalAction};
use wgail_rl::train;

#[derive(clap::Subcommand)]
pub enum Command {
    /// Train a policy on the env reward; writes metrics.jsonl, checkpoints/ and learning_curve.png.
    Train(TrainArgs),
    /// Continue a run from a resumable checkpoint, exactly as if it had not stopped.
    Resume(ResumeArgs),
    /// Evaluate a checkpoint with the project's protocol (mean action, fixed seeds).
    Eval(EvalArgs),
    /// Write a policy-only copy of a checkpoint (no optimizer or env state): small, for shipping.
    Export(ExportArgs),
    /// Pick a task's three operator skills from finished runs, by final x on sampled episodes:
    /// a steady late checkpoint (ckpt3) and the ones nearest 20% (ckpt1) and 50% (ckpt2) of it;
    /// fails, after exporting, when a skill breaks the rules (README, "Experts").
    PickExperts(PickArgs),
    /// Redraw a run's learning curve from its metrics.jsonl.
    Plot {
        /// The run directory.
        run: PathBuf,
    },
}

#[derive(clap::Args)]
pub struct TrainArgs {
    /// A YAML file of PPO settings (fields of `PpoConfig`); flags below override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Gymnasium id of the task, e.g. HalfCheetah-v5, Hopper-v5.
    #[arg(long)]
    task: Option<Task>,
    #[arg(long)]
    seed: Option<u64>,
    /// Env steps to train for.
    #[arg(long)]
    steps: Option<u64>,
    #[arg(long)]
    num_envs: Option<usize>,
    /// Threads stepping the env copies.
    #[arg(long)]
    env_threads: Option<usize>,
    /// Run the update without libtorch (on the CPU): several times faster, rounded differently.
    #[arg(long)]
    fused_cpu_update: bool,
    /// The run directory (created; an existing run there is refused: use `resume`).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(clap::Args)]
pub struct CommonArgs {
    /// Write a resumable checkpoint every this many env steps.
    #[arg(long, default_value_t = 50_000)]
    checkpoint_every: u64,
    /// libtorch intra-op threads; 1 is fastest for these small networks and keeps runs deterministic.
    #[arg(long, default_value_t = 1)]
    torch_threads: i32,
    /// Hide the progress bar (for logs).
    #[arg(long)]
    quiet: bool,
}

#[derive(clap::Args)]
pub struct ResumeArgs {
    /// A checkpoint directory (checkpoints/step-…) or a run directory (its latest checkpoint).
    checkpoint: PathBuf,
    /// Raise the step budget to train longer.
    #[arg(long)]
    steps: Option<u64>,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(clap::Args)]
pub struct EvalArgs {
    checkpoint: PathBuf,
    #[arg(long, default_value_t = wgail_rl::eval::DEFAULT_EVAL_EPISODES)]
    episodes: usize,
    /// Act by sampling the policy's Gaussian, as an operator does, instead of its mean.
    #[arg(long)]
    sampled: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct PickArgs {
    /// Run directories of one task (e.g. one per seed).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Where the policy-only checkpoints ckpt1..3 and experts.json go.
    #[arg(long)]
    out: PathBuf,
    /// Episodes each skill is judged on (sampled action, fixed seeds).
    #[arg(long, default_value_t = wgail_rl::eval::SKILL_EVAL_EPISODES)]
    episodes: usize,
    /// Checkpoints judged in full for ckpt1 and for ckpt2, the nearest to their share after screening.
    #[arg(long, default_value_t = wgail_experiment::experts::CANDIDATES)]
    candidates: usize,
}

#[derive(clap::Args)]
pub struct ExportArgs {
    checkpoint: PathBuf,
    out: PathBuf,
}

pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Train(args) => train_new(args),
        Command::Resume(args) => resume(args),
        Command::Eval(args) => eval(args),
        Command::Export(args) => export(args),
        Command::PickExperts(args) => pick_experts(args),
        Command::Plot { run } => plot_learning_curve(&run),
    }
}

fn load_config(args: &TrainArgs) -> Result<PpoConfig> {
    let mut config = match &args.config {
        Some(path) => read_yaml(path, "a valid PPO config")?,
        None => PpoConfig::default(),
    };
    if let Some(task) = args.task {
        config.task = task;
    }
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    if let Some(steps) = args.steps {
        config.total_steps = steps;
    }
    if let Some(n) = args.num_envs {
        config.num_envs = n;
    }
    if let Some(n) = args.env_threads {
        config.env_threads = n;
    }
    config.fused_cpu_update |= args.fused_cpu_update;
    Ok(config)
}

fn train_new(args: TrainArgs) -> Result<()> {
    let config = load_config(&args)?;
    tch::set_num_threads(args.common.torch_threads);
    let run = ExpertRun::new(config, &args.out)?;
    drive(run, &args.common)
}

fn resume(args: ResumeArgs) -> Result<()> {
    tch::set_num_threads(args.common.torch_threads);
    let run = ExpertRun::resume(&args.checkpoint, args.steps)?;
    println!("resuming {} at {} env steps", run.dir.display(), run.learner.counters.env_steps);
    drive(run, &args.common)
}

fn drive(mut run: ExpertRun, common: &CommonArgs) -> Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    stop_on_signal(stop.clone())?;
    let (learner, dir) = (&run.learner, run.dir.clone());
    let bar = if common.quiet { ProgressBar::hidden() } else { ProgressBar::new(learner.config.total_steps) };
    bar.set_style(ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} steps, {per_sec}, eta {eta} | {msg}",
    )?);
    bar.set_position(learner.counters.env_steps);
    let task = learner.config.task;
    bar.println(format!("training PPO on {task} into {}", dir.display()));
    let mut last_eval = None;
    run.train(common.checkpoint_every, stop.clone(), |report| {
        bar.set_position(report.counters.env_steps);
        if let Some(eval) = report.evaluation {
            last_eval = Some(eval.mean_return());
        }
        let train_return = report.row.episode_return.map_or("-".to_owned(), |r| format!("{r:.0}"));
        let eval_return = last_eval.map_or("-".to_owned(), |r| format!("{r:.0}"));
        bar.set_message(format!("train return {train_return}, eval {eval_return}"));
    })?;
    bar.finish_and_clear();
    let learner = &run.learner;
    if stop.load(Ordering::SeqCst) && !learner.is_done() {
        println!(
            "stopped at {} env steps; checkpoint written, resume with `wgail ppo resume {}`",
            learner.counters.env_steps,
            dir.display()
        );
    }
    plot_learning_curve(&dir)?;
    if let Some((ret, x)) = final_figures(&learner.evaluations, learner.config.final_evaluations) {
        println!(
            "{task}: final return {ret:.1}, final x {x:.2} (mean of the last {} evaluations of {} episodes)",
            learner.config.final_evaluations.min(learner.evaluations.len()),
            learner.config.eval_episodes
        );
    }
    println!("metrics: {}", dir.join(train::METRICS_FILE).display());
    println!("checkpoints: {}", dir.join(train::CHECKPOINTS_DIR).display());
    Ok(())
}

/// SIGINT or SIGTERM asks training to stop after the current iteration, with a checkpoint.
fn stop_on_signal(stop: Arc<AtomicBool>) -> Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    std::thread::Builder::new().name("stop-signal".into()).spawn(move || {
        runtime.block_on(wgail_ros::shutdown_signal());
        stop.store(true, Ordering::SeqCst);
    })?;
    Ok(())
}

fn plot_learning_curve(run: &Path) -> Result<()> {
    wgail_experiment::report::learning_curve(run, run, &format!("PPO learning curve: {}", run.display()))?;
    println!("learning curve: {}", run.join("learning_curve.png").display());
    Ok(())
}

fn eval(args: EvalArgs) -> Result<()> {
    let checkpoint = train::resolve_checkpoint(&args.checkpoint)?;
    let loaded = checkpoint::load_policy(&checkpoint)?;
    let mut env = Env::new(loaded.task)?;
    let action = if args.sampled { EvalAction::Sampled } else { EvalAction::Mean };
    let evaluation = evaluate_with(&loaded.policy, &mut env, args.episodes, loaded.counters.env_steps, action)?;
    let std = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "checkpoint": checkpoint, "task": loaded.task, "env_steps": loaded.counters.env_steps,
                "episodes": args.episodes, "action": action, "mean_return": evaluation.mean_return(), "std_return": std(&evaluation.returns),
                "mean_final_x": evaluation.mean_final_x(), "std_final_x": std(&evaluation.final_x),
                "returns": evaluation.returns, "final_x": evaluation.final_x, "lengths": evaluation.lengths,
            })
        );
    } else {
        println!(
            "{} ({} env steps of training), {} episodes: return {:.1} ± {:.1}, final x {:.2} ± {:.2}",
            loaded.task,
            loaded.counters.env_steps,
            args.episodes,
            evaluation.mean_return(),
            std(&evaluation.returns),
            evaluation.mean_final_x(),
            std(&evaluation.final_x)
        );
    }
    Ok(())
}

fn export(args: ExportArgs) -> Result<()> {
    let checkpoint = train::resolve_checkpoint(&args.checkpoint)?;
    let (ppo, provenance) = checkpoint::resume(&checkpoint, wgail_rl::Device::Cpu, None)?;
    checkpoint::save(&ppo, &args.out, &provenance, false)?;
    println!("wrote the policy of {} to {}", checkpoint.display(), args.out.display());
    Ok(())
}

fn pick_experts(args: PickArgs) -> Result<()> {
    let bar = ProgressBar::new(0);
    bar.set_style(ProgressStyle::with_template("{msg:>24} [{elapsed_precise}] {wide_bar} {pos}/{len} checkpoints")?);
    let picks = wgail_experiment::experts::pick_experts(
        &args.runs,
        args.episodes,
        args.candidates,
        &args.out,
        &mut |progress| {
            bar.set_length(progress.total as u64);
            bar.set_position(progress.done as u64);
            bar.set_message(format!("judging {}", progress.phase));
        },
    );
    bar.finish_and_clear();
    let picks = picks?;
    for pick in &picks.skills {
        let evaluation = &pick.evaluation;
        let min_x = evaluation.final_x.iter().copied().fold(f64::INFINITY, f64::min);
        println!(
            "{}: {} at {} env steps: final x {:.2} (lowest episode {min_x:.2}, {:.0}% of ckpt3), return {:.1}",
            pick.name,
            pick.source.display(),
            evaluation.env_steps,
            evaluation.mean_final_x(),
            100.0 * pick.share_of_best,
            evaluation.mean_return(),
        );
    }
    let (mean_return, mean_x) = picks.seed_means();
    let written = args.out.join(wgail_experiment::experts::EXPERTS_FILE);
    println!(
        "{}: {}-seed mean final return {mean_return:.1}, final x {mean_x:.2}; wrote {}",
        picks.task,
        picks.runs.len(),
        written.display()
    );
    let broken = picks.violations();
    if !broken.is_empty() {
        anyhow::bail!("the picked skills break the rules (exported anyway):\n  {}", broken.join("\n  "));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_expert_config_parses_and_names_the_task_of_its_file() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/experts");
        let mut seen = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            let config: PpoConfig = serde_saphyr::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_eq!(path.file_stem().unwrap().to_str(), Some(config.task.id()), "{}", path.display());
            seen += 1;
        }
        assert!(seen > 0, "no expert configs in {dir}");
    }

    #[test]
    fn the_trpo_configs_take_the_reference_codes_policy_step() {
        let config = |name: &str| -> PpoConfig {
            let path = format!("{}/../../configs/{name}", env!("CARGO_MANIFEST_DIR"));
            serde_saphyr::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap_or_else(|e| panic!("{path}: {e}"))
        };
        for name in ["trpo.yaml", "trpo-value-fit.yaml"] {
            let config = config(name);
            assert_eq!(config.algorithm, wgail_rl::config::Algorithm::Trpo, "{name}");
            assert_eq!(
                config.trpo,
                wgail_rl::config::TrpoConfig::default(),
                "{name}: the file and the defaults should agree"
            );
            assert_eq!((config.rollout_len(), config.gamma, config.gae_lambda), (5000, 0.995, 0.97), "{name}");
        }
        // The reference fits the value net by 30 Adam steps at 3e-4 on raw rewards.
        let reference = config("trpo.yaml");
        assert_eq!(
            (reference.epochs, reference.minibatch_size, reference.learning_rate, reference.normalize_rewards),
            (1, 167, 3e-4, false)
        );
    }
}
