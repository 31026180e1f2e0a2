//! One training run, without ROS: bags in; checkpoints, weights, metrics, plots and a summary
//! out ([`crate::layout`]). A node publishes what the run reports through [`Event`]s.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use rand::SeedableRng;
use wgail_bag::weights::{BagRef, DatasetRef, PairWeight, WeightsFile};
use wgail_msgs::{DemoWeight, TrainerStatus};
use wgail_rl::checkpoint::{self, Provenance};
use wgail_rl::eval::final_figures;
use wgail_rl::gail::{per_demo_summary, Demonstrations, WeightEstimation, WeightedGail};
use wgail_rl::learner::OnPolicyLearner;
use wgail_rl::train::{self, keep_rows_up_to, IterationReport, TrainOptions};
use wgail_rl::trex::{self, LearnedReward, LearningProgress};
use wgail_rl::vector_env::VectorEnv;

use crate::config::{Method, TrainerConfig};
use crate::demos::{self, BagDemonstrations};
use crate::error::{ExperimentError, Result};
use crate::layout::{self, append_json_line, write_json, WeightsUpdate};
use crate::summary::{best_operator_auc, operator_weights, Summary};

/// How a user resumes a trainer run, for the refusal of an occupied directory.
const RESUME: &str = "resume it with --resume";

pub enum Event<'a> {
    /// After each iteration, as `/wgail/trainer_status` carries it (the node stamps the header).
    Progress(&'a TrainerStatus),
    /// After each re-estimation (and once at the start, with the initial weights).
    Weights(&'a WeightsUpdate),
}

pub struct Trainer {
    pub config: TrainerConfig,
    pub run_dir: PathBuf,
    pub data: BagDemonstrations,
    pub learner: OnPolicyLearner,
    /// Absent for BC, T-REX and D-REX.
    pub gail: Option<WeightedGail>,
    /// T-REX's or D-REX's reward, learned before training.
    pub learned_reward: Option<LearnedReward>,
    provenance: Provenance,
}

/// What weighs the demonstrated pairs: the discriminator's weights, a learned reward, or neither.
#[derive(Clone, Copy)]
enum PairWeighting<'a> {
    Gail(&'a WeightedGail),
    LearnedReward(&'a LearnedReward),
    Unit,
}

impl<'a> PairWeighting<'a> {
    fn of(gail: Option<&'a WeightedGail>, learned_reward: Option<&'a LearnedReward>) -> PairWeighting<'a> {
        match (gail, learned_reward) {
            (Some(gail), _) => PairWeighting::Gail(gail),
            (None, Some(reward)) => PairWeighting::LearnedReward(reward),
            (None, None) => PairWeighting::Unit,
        }
    }

    /// The weight of every pair: the discriminator's, the learned reward's score, or 1 for BC.
    fn pair_weights(self, demos: &Demonstrations) -> Vec<f64> {
        match self {
            PairWeighting::Gail(gail) => gail.weights.clone(),
            PairWeighting::LearnedReward(reward) => reward.pair_scores(demos),
            PairWeighting::Unit => vec![1.0; demos.len()],
        }
    }

    fn estimations(self) -> u64 {
        match self {
            PairWeighting::Gail(gail) => gail.estimations,
            PairWeighting::LearnedReward(_) => 1,
            PairWeighting::Unit => 0,
        }
    }
}

fn weights_update(
    demos: &Demonstrations,
    weighting: PairWeighting,
    iteration: u64,
    env_steps: u64,
    beta: f64,
) -> WeightsUpdate {
    let (weights, estimation) = (weighting.pair_weights(demos), weighting.estimations());
    let mut steps = vec![0u32; demos.demos.len()];
    for &d in &demos.demo_of_pair {
        steps[d as usize] += 1;
    }
    let rows = per_demo_summary(demos, &weights)
        .into_iter()
        .zip(&demos.demos)
        .zip(steps)
        .map(|(((mean, min, max), info), steps)| DemoWeight {
            demo_id: info.demo_id.clone(),
            operator_name: info.operator_name.clone(),
            steps,
            mean_weight: mean,
            min_weight: min,
            max_weight: max,
        })
        .collect();
    WeightsUpdate { iteration, env_steps, beta, estimation, demos: rows }
}

/// The run's discriminator and weights: a fresh run's, or, for a resumed one, those of its
/// `checkpoint` (without computing the fixed weightings' weights again).
fn new_gail(
    config: &TrainerConfig,
    demos: &Demonstrations,
    device: wgail_rl::Device,
    checkpoint: Option<&Path>,
) -> Result<Option<WeightedGail>> {
    let Some(weighting) = config.method.weighting(config) else { return Ok(None) };
    let (discriminator, seed) = (config.discriminator.clone(), config.ppo.seed);
    let schedule = config.schedule;
    let estimation = WeightEstimation {
        normalize: config.normalize_weights,
        pooling: config.weight_pooling,
        average_estimates: config.average_estimates,
        first_from_discriminator: config.first_estimate_from_d,
    };
    let demos = demos.clone();
    Ok(Some(match checkpoint {
        None => WeightedGail::new(demos, weighting, schedule, estimation, discriminator, seed, device),
        Some(checkpoint) => {
            let mut gail =
                WeightedGail::unweighted(demos, weighting, schedule, estimation, discriminator, seed, device);
            gail.load_state(checkpoint)?;
            gail
        }
    }))
}

/// T-REX's or D-REX's reward: learned afresh (keeping its `progress`), or read from a resumed
/// `checkpoint`.
fn new_learned_reward(
    config: &TrainerConfig,
    demos: &Demonstrations,
    checkpoint: Option<&Path>,
    progress: Option<&LearningProgress>,
) -> Result<Option<LearnedReward>> {
    let trex_config = match config.method {
        Method::Trex => &config.trex,
        Method::Drex => &config.drex.trex,
        _ => return Ok(None),
    };
    let control_cost_weight = trex_config.control_cost_weight.unwrap_or(config.ppo.task.control_cost_weight());
    if let Some(checkpoint) = checkpoint {
        let reward = LearnedReward::load(checkpoint, demos.observation_dim, demos.action_dim, trex_config)?;
        return Ok(Some(reward.with_control_cost(control_cost_weight)?));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(config.ppo.seed);
    let method = config.method.name();
    log::info!(
        "{method}: learning the reward, {} nets of {} Adam steps on {} snippet pairs (minutes at the defaults)",
        trex_config.models,
        trex_config.iterations,
        trex_config.pairs
    );
    let reward = if config.method == Method::Trex {
        let trajectories = trex::ranked_by_confidence(demos)?;
        let (observations, actions) =
            (demos.observation_tensor(wgail_rl::Device::Cpu), demos.action_tensor(wgail_rl::Device::Cpu));
        let inputs = trex::reward_inputs(trex_config.include_action, &observations, &actions);
        LearnedReward::learn(&inputs, &trajectories, 0.0, trex_config, &mut rng, progress)?
    } else {
        let rollouts = drex_rollouts(config, demos, &mut rng)?;
        LearnedReward::learn(
            &trex::reward_inputs(trex_config.include_action, &rollouts.observations, &rollouts.actions),
            &rollouts.trajectories,
            config.drex.min_noise_gap,
            trex_config,
            &mut rng,
            progress,
        )?
    };
    let report = &reward.report;
    log::info!(
        "{method}: {} nets on {} snippet pairs in {:.0} s; held-out ranking accuracy {:?}; PPO's reward \
         less {control_cost_weight}·|a|²",
        report.validation_accuracy.len(),
        report.training_pairs,
        report.seconds,
        report.validation_accuracy
    );
    Ok(Some(reward.with_control_cost(control_cost_weight)?))
}

/// D-REX's ranked trajectories: BC on the demonstrations, then its rollouts at each noise level.
fn drex_rollouts(
    config: &TrainerConfig,
    demos: &Demonstrations,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Result<wgail_rl::drex::NoisyRollouts> {
    let levels = &config.drex.noise_levels;
    if let Some(bad) = levels.iter().find(|e| !(0.0..=1.0).contains(*e)) {
        return Err(ExperimentError::Refused(format!("drex.noise_levels: {bad} is not a probability within [0, 1]")));
    }
    if levels.len() < 2 || config.drex.episodes_per_level == 0 {
        return Err(ExperimentError::Refused(format!(
            "drex needs at least 2 noise levels and 1 episode per level, got {} and {}",
            levels.len(),
            config.drex.episodes_per_level
        )));
    }
    let bc_config = wgail_rl::config::PpoConfig { num_envs: 1, env_threads: 1, ..config.ppo.clone() };
    let mut bc = OnPolicyLearner::new(bc_config, wgail_rl::Device::Cpu)?;
    wgail_rl::bc::behavior_cloning(&mut bc.net, &mut bc.observation_normalizer, demos, &config.bc, rng);
    bc.refresh_policy();
    let policy = bc.policy().clone();
    let rollouts = wgail_rl::drex::noisy_rollouts(&policy, &mut bc.eval_env, &config.drex, rng)?;
    let per_level = config.drex.episodes_per_level.max(1);
    let level_returns: Vec<String> = rollouts
        .returns
        .chunks(per_level)
        .zip(&config.drex.noise_levels)
        .map(|(returns, epsilon)| format!("{epsilon}: {:.0}", returns.iter().sum::<f64>() / returns.len() as f64))
        .collect();
    log::info!("D-REX: the BC policy's mean return at each noise level: {}", level_returns.join(", "));
    Ok(rollouts)
}

fn hashes(bags: &[BagRef]) -> Vec<&str> {
    bags.iter().map(|b| b.sha256.as_str()).collect()
}

impl Trainer {
    /// A fresh run on `env` (the in-process env when `None`). Refuses a run directory that
    /// already holds a run.
    pub fn new(
        config: TrainerConfig,
        bags: &[PathBuf],
        run_dir: &Path,
        env: Option<Box<dyn VectorEnv>>,
    ) -> Result<Trainer> {
        Trainer::on_demonstrations(config, demos::load(bags)?, run_dir, env)
    }

    /// A fresh run on demonstrations already read from their bags.
    pub fn on_demonstrations(
        config: TrainerConfig,
        data: BagDemonstrations,
        run_dir: &Path,
        env: Option<Box<dyn VectorEnv>>,
    ) -> Result<Trainer> {
        Trainer::on_demonstrations_until(config, data, run_dir, env, &AtomicBool::new(false))
    }

    /// [`Trainer::on_demonstrations`], whose reward learning (T-REX, D-REX) stops when `stop`
    /// is set. Each net is kept in the run directory as it finishes, and the same run started
    /// again goes on from there.
    pub fn on_demonstrations_until(
        config: TrainerConfig,
        data: BagDemonstrations,
        run_dir: &Path,
        env: Option<Box<dyn VectorEnv>>,
        stop: &AtomicBool,
    ) -> Result<Trainer> {
        layout::refuse_occupied(run_dir, RESUME)?;
        wgail_rl::eval::EvalSchedule::of(&config.ppo).map_err(ExperimentError::Refused)?;
        let data = match config.demo_pairs {
            Some(pairs) => data.subsample(pairs, config.ppo.seed),
            None => data,
        };
        let device = wgail_rl::training_device();
        let learner = match env {
            Some(env) => OnPolicyLearner::with_env(config.ppo.clone(), env, device)?,
            None => OnPolicyLearner::new(config.ppo.clone(), device)?,
        };
        let spec = learner.env.spec();
        if spec.observation_dim() != data.demos.observation_dim || spec.action_dim() != data.demos.action_dim {
            return Err(ExperimentError::Refused(format!(
                "the bags hold {}-dim observations and {}-dim actions, {} has {} and {} (name the bags' task with --task)",
                data.demos.observation_dim,
                data.demos.action_dim,
                spec.task,
                spec.observation_dim(),
                spec.action_dim()
            )));
        }
        // Learned first, so that demonstrations or settings it refuses leave no run directory.
        let progress = LearningProgress {
            dir: run_dir.join(layout::REWARD_LEARNING_DIR),
            key: serde_json::to_string(&(&config, hashes(&data.bags))).expect("a config is JSON"),
            stop,
        };
        let learned_reward = new_learned_reward(&config, &data.demos, None, Some(&progress))?;
        layout::create_run_dir(run_dir, &config, RESUME)?;
        if progress.dir.exists() {
            // From here the run's checkpoints hold the reward.
            std::fs::remove_dir_all(&progress.dir).map_err(ExperimentError::io(&progress.dir))?;
        }
        let gail = new_gail(&config, &data.demos, device, None)?;
        let dataset = DatasetRef { bags: data.bags.clone(), run: run_dir.display().to_string() };
        let provenance =
            crate::provenance::provenance(Some(serde_json::to_value(dataset).expect("a dataset reference is JSON")));
        write_json(
            &run_dir.join(layout::PROVENANCE_FILE),
            &serde_json::json!({
                "git_commit": provenance.git_commit, "created_unix_s": provenance.created_unix_s,
                "command": std::env::args().collect::<Vec<_>>(), "seed": config.ppo.seed, "bags": data.bags,
                "pairs": data.demos.len(), "demonstrations": data.demos.demos.len(), "warnings": data.warnings,
                "cpu": crate::provenance::cpu(),
            }),
        )?;
        Ok(Trainer { config, run_dir: run_dir.to_owned(), data, learner, gail, learned_reward, provenance })
    }

    /// Continues a run from one of its checkpoints, on the same bags (and on `env`, the
    /// in-process env when `None`); `total_steps` may raise its budget.
    pub fn resume(
        checkpoint_dir: &Path,
        bags: &[PathBuf],
        total_steps: Option<u64>,
        env: Option<Box<dyn VectorEnv>>,
    ) -> Result<Trainer> {
        let run_dir = layout::run_dir_of(checkpoint_dir)?;
        let mut config = layout::saved_config(checkpoint_dir)?;
        let data = demos::load(bags)?;
        let data = match config.demo_pairs {
            Some(pairs) => data.subsample(pairs, config.ppo.seed),
            None => data,
        };
        let (learner, provenance) =
            checkpoint::resume_on(checkpoint_dir, wgail_rl::training_device(), total_steps, env)?;
        config.ppo.total_steps = learner.config.total_steps;
        let saved_bags: Option<DatasetRef> = provenance.dataset.clone().and_then(|d| serde_json::from_value(d).ok());
        if saved_bags.is_some_and(|saved| hashes(&saved.bags) != hashes(&data.bags)) {
            let path = checkpoint_dir.display();
            return Err(ExperimentError::Refused(format!(
                "{path} was trained on other bags (their hashes differ); resume with the same bags"
            )));
        }
        let gail = new_gail(&config, &data.demos, learner.device, Some(checkpoint_dir))?;
        let learned_reward = new_learned_reward(&config, &data.demos, Some(checkpoint_dir), None)?;
        Ok(Trainer { config, run_dir, data, learner, gail, learned_reward, provenance })
    }

    /// The current weights of every demonstration.
    pub fn weights_update(&self) -> WeightsUpdate {
        let counters = &self.learner.counters;
        let weighting = self.pair_weighting();
        weights_update(&self.data.demos, weighting, counters.updates, counters.env_steps, self.config.beta)
    }

    fn pair_weighting(&self) -> PairWeighting<'_> {
        PairWeighting::of(self.gail.as_ref(), self.learned_reward.as_ref())
    }

    /// Trains until the budget or `stop`, then writes the outputs. A resumed run first drops
    /// the history rows written after its checkpoint; opening a run alone changes nothing.
    pub fn run(&mut self, stop: Arc<AtomicBool>, mut on_event: impl FnMut(Event)) -> Result<Summary> {
        let initial = self.weights_update();
        let history = self.run_dir.join(layout::WEIGHTS_HISTORY_FILE);
        match self.learner.counters.env_steps {
            0 => append_json_line(&history, &initial)?,
            steps => keep_rows_up_to(&history, steps)?,
        }
        on_event(Event::Weights(&initial));
        match self.config.method {
            Method::Bc => self.run_bc()?,
            Method::Trex | Method::Drex => self.run_learned_reward(stop.clone(), &mut on_event)?,
            _ => self.run_gail(stop.clone(), &mut on_event)?,
        }
        let stopped_early = !self.learner.is_done() && self.config.method != Method::Bc;
        self.write_outputs(stopped_early)
    }

    fn run_bc(&mut self) -> Result<()> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.config.ppo.seed);
        let learner = &mut self.learner;
        wgail_rl::bc::behavior_cloning(
            &mut learner.net,
            &mut learner.observation_normalizer,
            &self.data.demos,
            &self.config.bc,
            &mut rng,
        );
        learner.refresh_policy();
        learner.evaluate()?;
        checkpoint::save(learner, &train::checkpoint_dir(&self.run_dir, 0), &self.provenance, false)?;
        Ok(())
    }

    fn options(&self, stop: Arc<AtomicBool>) -> TrainOptions {
        TrainOptions { checkpoint_interval_steps: self.config.checkpoint_interval_steps, stop }
    }

    fn initial_status(&self) -> TrainerStatus {
        TrainerStatus {
            run: self.run_dir.display().to_string(),
            method: self.config.method.name().to_owned(),
            total_steps: self.learner.config.total_steps,
            eval_return: f64::NAN,
            eval_final_x: f64::NAN,
            ..TrainerStatus::default()
        }
    }

    fn run_learned_reward(&mut self, stop: Arc<AtomicBool>, on_event: &mut impl FnMut(Event)) -> Result<()> {
        let (options, mut status) = (self.options(stop), self.initial_status());
        let reward = self.learned_reward.as_mut().expect("T-REX and D-REX learn their reward before training");
        train::train(&mut self.learner, reward, &self.run_dir, &self.provenance, &options, |report, _| {
            update_status(&mut status, report);
            on_event(Event::Progress(&status));
        })?;
        Ok(())
    }

    fn run_gail(&mut self, stop: Arc<AtomicBool>, on_event: &mut impl FnMut(Event)) -> Result<()> {
        let (options, mut status) = (self.options(stop), self.initial_status());
        let gail = self.gail.as_mut().expect("GAIL methods have a discriminator");
        let (demos, beta, history) =
            (&self.data.demos, self.config.beta, self.run_dir.join(layout::WEIGHTS_HISTORY_FILE));
        let mut estimations = gail.estimations;
        let mut failure = None;
        train::train(&mut self.learner, gail, &self.run_dir, &self.provenance, &options, |report, gail| {
            update_status(&mut status, report);
            let stats = &gail.last_stats;
            status.disc_agent_accuracy = stats.agent_accuracy;
            status.disc_demo_accuracy = stats.demo_accuracy;
            status.weight_estimations = gail.estimations;
            on_event(Event::Progress(&status));
            if gail.estimations > estimations {
                estimations = gail.estimations;
                let (updates, env_steps) = (report.counters.updates, report.counters.env_steps);
                let update = weights_update(demos, PairWeighting::Gail(gail), updates, env_steps, beta);
                if let Err(err) = append_json_line(&history, &update) {
                    failure.get_or_insert(err);
                }
                on_event(Event::Weights(&update));
            }
        })?;
        failure.map_or(Ok(()), Err)
    }

    fn write_outputs(&self, stopped_early: bool) -> Result<Summary> {
        let update = self.weights_update();
        // Per-pair weights, which `wgail bag filter --weights` reads.
        let weights = self.pair_weighting().pair_weights(&self.data.demos);
        let demos = &self.data.demos;
        let pairs = self
            .data
            .origin
            .iter()
            .zip(&demos.demo_of_pair)
            .zip(&weights)
            .map(|(((bag, step), &demo), &weight)| {
                let info = &demos.demos[demo as usize];
                PairWeight {
                    demo_id: info.demo_id.clone(),
                    operator_name: info.operator_name.clone(),
                    bag: bag.clone(),
                    step: *step,
                    weight,
                }
            })
            .collect();
        let file = WeightsFile {
            dataset: DatasetRef { bags: self.data.bags.clone(), run: self.run_dir.display().to_string() },
            pairs,
        };
        file.write(&self.run_dir.join(layout::WEIGHTS_FILE))?;

        let figures = final_figures(&self.learner.evaluations, self.learner.config.final_evaluations);
        let summary = Summary {
            method: self.config.method,
            task: self.learner.config.task.to_string(),
            seed: self.learner.config.seed,
            env_steps: self.learner.counters.env_steps,
            final_return: figures.map(|f| f.0),
            final_x: figures.map(|f| f.1),
            operators: operator_weights(&update.demos, |id| {
                demos.demos.iter().find(|d| d.demo_id == id).expect("the rows come from the demonstrations").confidence
            }),
            best_operator_auc: best_operator_auc(demos, &weights),
            stopped_early,
        };
        write_json(&self.run_dir.join(layout::SUMMARY_FILE), &summary)?;
        // The data is saved; a plot that cannot be drawn must not fail the run (`wgail report` redraws).
        if let Err(e) = crate::report::write(&self.run_dir) {
            log::warn!("the report of {} was not drawn: {}", self.run_dir.display(), crate::error::with_causes(&e));
        }
        Ok(summary)
    }
}

/// The status fields every method's iteration fills.
fn update_status(status: &mut TrainerStatus, report: &IterationReport) {
    if let Some(eval) = report.evaluation {
        (status.eval_return, status.eval_final_x) = (eval.mean_return(), eval.mean_final_x());
    }
    status.iteration = report.counters.updates;
    status.env_steps = report.counters.env_steps;
    status.steps_per_second = report.row.steps_per_s;
    status.mean_episode_return = report.row.episode_return.unwrap_or(f64::NAN);
    status.mean_episode_final_x = report.row.episode_final_x.unwrap_or(f64::NAN);
    let phases = &report.row.phases;
    status.rollout_s = phases.rollout_s;
    status.policy_update_s = phases.policy_update_s;
    status.discriminator_s = phases.discriminator_s;
    status.reward_s = phases.reward_s;
    status.weight_estimation_s = phases.weight_estimation_s;
    status.evaluation_s = phases.evaluation_s;
    status.checkpoint_s = phases.checkpoint_s;
}
