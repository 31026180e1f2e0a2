//! PPO end to end on real MuJoCo envs: determinism, exact resume, checkpoint errors, learning.

use std::path::Path;

use wgail_envs::Task;
use wgail_rl::checkpoint::{self, CheckpointError, Provenance};
use wgail_rl::config::{Algorithm, PpoConfig};
use wgail_rl::learner::OnPolicyLearner;
use wgail_rl::reward::EnvReward;
use wgail_rl::train::{self, read_metrics, TrainOptions};
use wgail_rl::Device;

fn small(task: Task, seed: u64, total_steps: u64) -> PpoConfig {
    PpoConfig {
        task,
        seed,
        total_steps,
        num_envs: 2,
        steps_per_env: 64,
        minibatch_size: 32,
        epochs: 2,
        eval_interval_steps: 256,
        eval_episodes: 1,
        ..PpoConfig::default()
    }
}

fn run(ppo: &mut OnPolicyLearner, dir: &Path) {
    train::train(ppo, &mut EnvReward, dir, &Provenance::default(), &TrainOptions::new(256), |_, _| {}).unwrap();
}

/// The first differing index, without printing thousands of values.
fn first_difference(a: &[f32], b: &[f32]) -> Option<usize> {
    (a.len() != b.len())
        .then_some(a.len().min(b.len()))
        .or_else(|| a.iter().zip(b).position(|(x, y)| x.to_bits() != y.to_bits()))
}

fn resume_error(dir: &Path) -> CheckpointError {
    match checkpoint::resume(dir, Device::Cpu, None) {
        Ok(_) => panic!("{} resumed", dir.display()),
        Err(err) => err,
    }
}

fn params(ppo: &OnPolicyLearner) -> Vec<f32> {
    ppo.net.params_to_vec()
}

#[test]
fn a_seed_fixes_the_run_and_another_seed_changes_it() {
    tch::set_num_threads(1);
    let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    let mut runs: Vec<OnPolicyLearner> = [1, 1, 2]
        .iter()
        .map(|&seed| OnPolicyLearner::new(small(Task::Hopper, seed, 512), Device::Cpu).unwrap())
        .collect();
    for (ppo, dir) in runs.iter_mut().zip(&dirs) {
        run(ppo, dir.path());
    }
    assert_eq!(first_difference(&params(&runs[0]), &params(&runs[1])), None);
    assert!(first_difference(&params(&runs[0]), &params(&runs[2])).is_some());
    let metrics = |d: &tempfile::TempDir| std::fs::read_to_string(d.path().join(train::METRICS_FILE)).unwrap();
    let strip_timing = |text: String| -> Vec<(u64, Option<f64>, f64)> {
        read_metrics_text(&text)
            .into_iter()
            .map(|r| (r.env_steps, r.episode_return, r.update_stats.policy_loss))
            .collect()
    };
    assert_eq!(strip_timing(metrics(&dirs[0])), strip_timing(metrics(&dirs[1])));
}

/// The copies step on the env's threads or in the training thread, as configured or as the
/// env chooses them from its steps' times, with the same result.
#[test]
fn the_env_threads_chosen_or_fixed_do_not_change_the_run() {
    tch::set_num_threads(1);
    let settings = [(1, false), (2, false), (2, true)];
    let dirs: Vec<_> = settings.iter().map(|_| tempfile::tempdir().unwrap()).collect();
    let mut runs: Vec<OnPolicyLearner> = settings
        .iter()
        .map(|&(env_threads, choose_env_threads)| {
            let config = PpoConfig { env_threads, choose_env_threads, ..small(Task::Hopper, 3, 768) };
            OnPolicyLearner::new(config, Device::Cpu).unwrap()
        })
        .collect();
    for (ppo, dir) in runs.iter_mut().zip(&dirs) {
        run(ppo, dir.path());
    }
    assert_eq!(first_difference(&params(&runs[0]), &params(&runs[1])), None);
    assert_eq!(first_difference(&params(&runs[0]), &params(&runs[2])), None);
    let threads = |d: &tempfile::TempDir| -> Vec<Option<usize>> {
        read_metrics(&d.path().join(train::METRICS_FILE)).unwrap().iter().map(|r| r.env_threads).collect()
    };
    assert!(threads(&dirs[1]).iter().all(Option::is_none), "{:?}", threads(&dirs[1]));
    // Each row says what the env chose; the first probe (vector steps 16 to 271) took both modes,
    // and which won depends on this machine's speed.
    let chosen = threads(&dirs[2]);
    assert_eq!(chosen.len(), 6);
    assert!(chosen.iter().all(|t| matches!(t, Some(1 | 2))), "{chosen:?}");
}

fn read_metrics_text(text: &str) -> Vec<train::MetricsRow> {
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn a_resumed_run_ends_exactly_where_an_uninterrupted_one_does() {
    tch::set_num_threads(1);
    // Hopper terminates often, so episodes and the reward normalizer's returns span the cut.
    let straight_dir = tempfile::tempdir().unwrap();
    let mut straight = OnPolicyLearner::new(small(Task::Hopper, 5, 1024), Device::Cpu).unwrap();
    run(&mut straight, straight_dir.path());

    // Stopped at 384 steps, between the 256-step checkpoints, as a signal would stop it.
    let cut_dir = tempfile::tempdir().unwrap();
    let mut first_part = OnPolicyLearner::new(small(Task::Hopper, 5, 1024), Device::Cpu).unwrap();
    let options = TrainOptions::new(256);
    let stop = options.stop.clone();
    train::train(&mut first_part, &mut EnvReward, cut_dir.path(), &Provenance::default(), &options, |report, _| {
        if report.counters.env_steps >= 256 {
            stop.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    })
    .unwrap();
    assert_eq!(first_part.counters.env_steps, 384, "the stop request is honoured after one more iteration");
    drop(first_part);
    let (mut resumed, _) = checkpoint::resume(&train::checkpoint_dir(cut_dir.path(), 384), Device::Cpu, None).unwrap();
    run(&mut resumed, cut_dir.path());

    assert_eq!(first_difference(&params(&resumed), &params(&straight)), None, "parameters differ after resuming");
    assert_eq!(resumed.adam.steps, straight.adam.steps);
    assert_eq!(resumed.rng, straight.rng);
    assert_eq!(resumed.env.snapshot(), straight.env.snapshot());
    assert_eq!(resumed.evaluations, straight.evaluations);
    let rows = |d: &Path| -> Vec<(u64, Option<f64>, f64)> {
        read_metrics(&d.join(train::METRICS_FILE))
            .unwrap()
            .into_iter()
            .map(|r| (r.env_steps, r.episode_return, r.update_stats.value_loss))
            .collect()
    };
    assert_eq!(rows(cut_dir.path()), rows(straight_dir.path()), "the metrics of the resumed run differ");
}

#[test]
fn a_policy_export_acts_like_the_trained_policy_but_cannot_resume() {
    let dir = tempfile::tempdir().unwrap();
    let mut ppo = OnPolicyLearner::new(small(Task::HalfCheetah, 3, 256), Device::Cpu).unwrap();
    run(&mut ppo, dir.path());
    let export = dir.path().join("policy");
    checkpoint::save(&ppo, &export, &Provenance { git_commit: Some("abc".into()), ..Default::default() }, false)
        .unwrap();
    let loaded = checkpoint::load_policy(&export).unwrap();
    assert_eq!(&loaded.policy, ppo.policy());
    assert_eq!(loaded.task, Task::HalfCheetah);
    assert_eq!(loaded.provenance.git_commit.as_deref(), Some("abc"));
    let err = resume_error(&export);
    assert!(matches!(err, CheckpointError::NotResumable { .. }), "{err}");
}

#[test]
fn corrupt_or_mismatched_checkpoints_get_errors_that_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut ppo = OnPolicyLearner::new(small(Task::HalfCheetah, 3, 128), Device::Cpu).unwrap();
    run(&mut ppo, dir.path());
    let good = train::checkpoint_dir(dir.path(), 128);
    let copy = |name: &str| {
        let target = dir.path().join(name);
        std::fs::create_dir_all(&target).unwrap();
        for file in ["state.json", "tensors.safetensors"] {
            std::fs::copy(good.join(file), target.join(file)).unwrap();
        }
        target
    };

    let garbage = copy("garbage");
    std::fs::write(garbage.join("state.json"), b"{ not json").unwrap();
    let err = checkpoint::load_policy(&garbage).unwrap_err();
    assert!(matches!(err, CheckpointError::State { .. }) && err.to_string().contains("garbage/state.json"), "{err}");

    let foreign = copy("foreign");
    let state = std::fs::read_to_string(foreign.join("state.json")).unwrap();
    std::fs::write(foreign.join("state.json"), state.replace("wgail-ppo-checkpoint/1", "other/7")).unwrap();
    let err = checkpoint::load_policy(&foreign).unwrap_err();
    assert!(err.to_string().contains("\"other/7\""), "{err}");

    let truncated = copy("truncated");
    let bytes = std::fs::read(truncated.join("tensors.safetensors")).unwrap();
    std::fs::write(truncated.join("tensors.safetensors"), &bytes[..bytes.len() / 2]).unwrap();
    let err = resume_error(&truncated);
    assert!(
        matches!(err, CheckpointError::Tensors { .. }) && err.to_string().contains("truncated/tensors.safetensors"),
        "{err}"
    );

    let resized = copy("resized");
    let state = std::fs::read_to_string(resized.join("state.json")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&state).unwrap();
    json["architecture"]["hidden"] = serde_json::json!([32, 32]);
    std::fs::write(resized.join("state.json"), json.to_string()).unwrap();
    let err = checkpoint::load_policy(&resized).unwrap_err();
    assert!(matches!(err, CheckpointError::TensorSize { name: "params", .. }), "{err}");

    let other_task = copy("other-task");
    let mut json: serde_json::Value = serde_json::from_str(&state).unwrap();
    json["config"]["task"] = serde_json::json!("Hopper-v5");
    std::fs::write(other_task.join("state.json"), json.to_string()).unwrap();
    let err = resume_error(&other_task);
    assert!(matches!(err, CheckpointError::Mismatch { .. }), "{err}");

    let missing = dir.path().join("missing");
    let err = checkpoint::load_policy(&missing).unwrap_err();
    assert!(err.to_string().contains("missing/state.json"), "{err}");
}

#[test]
fn ppo_learns_to_balance_the_inverted_pendulum() {
    learns_to_balance_the_inverted_pendulum(PpoConfig::default());
}

#[test]
fn ppo_with_the_fused_update_learns_to_balance_the_inverted_pendulum() {
    learns_to_balance_the_inverted_pendulum(PpoConfig { fused_cpu_update: true, ..PpoConfig::default() });
}

#[test]
fn trpo_learns_to_balance_the_inverted_pendulum() {
    // The WGAIL reference code's TRPO settings: γ 0.995, λ 0.97, δ 0.01, damping 0.1.
    let trpo = PpoConfig {
        algorithm: Algorithm::Trpo,
        gamma: 0.995,
        gae_lambda: 0.97,
        normalize_rewards: false,
        anneal_learning_rate: false,
        ..PpoConfig::default()
    };
    learns_to_balance_the_inverted_pendulum(trpo);
}

/// One update from the same start: the fused path's parameters land where libtorch's do, up to
/// rounding, and the same seed gives the same bits.
#[test]
fn the_fused_update_tracks_the_libtorch_one_and_is_deterministic() {
    tch::set_num_threads(1);
    let one_update = |fused_cpu_update| {
        let mut ppo =
            OnPolicyLearner::new(PpoConfig { fused_cpu_update, ..small(Task::Hopper, 4, 128) }, Device::Cpu).unwrap();
        let start = params(&ppo);
        let rollout = ppo.collect_rollout().unwrap();
        let stats = ppo.update(&rollout, rollout.env_rewards.clone());
        (start, params(&ppo), stats)
    };
    let (start, libtorch, libtorch_stats) = one_update(false);
    let (_, fused, fused_stats) = one_update(true);
    assert_eq!(first_difference(&fused, &one_update(true).1), None, "the fused update is not deterministic");
    let distance = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| f64::from(x - y).powi(2)).sum::<f64>().sqrt();
    let (moved, apart) = (distance(&libtorch, &start), distance(&fused, &libtorch));
    assert!(moved > 0.0 && apart < 1e-4 * moved, "the fused update ends {apart} from libtorch's, which moved {moved}");
    for (name, ours, theirs) in [
        ("policy loss", fused_stats.policy_loss, libtorch_stats.policy_loss),
        ("value loss", fused_stats.value_loss, libtorch_stats.value_loss),
        ("grad norm", fused_stats.grad_norm, libtorch_stats.grad_norm),
    ] {
        assert!((ours - theirs).abs() < 1e-3 * theirs.abs().max(1e-3), "{name}: {ours} vs {theirs}");
    }
}

fn learns_to_balance_the_inverted_pendulum(algorithm: PpoConfig) {
    tch::set_num_threads(1);
    let dir = tempfile::tempdir().unwrap();
    let config = PpoConfig {
        task: Task::InvertedPendulum,
        seed: 1,
        total_steps: 16_384 * 2,
        num_envs: 4,
        steps_per_env: 512,
        eval_interval_steps: 8_192,
        eval_episodes: 3,
        ..algorithm
    };
    let name = format!("{:?}", config.algorithm);
    let mut ppo = OnPolicyLearner::new(config, Device::Cpu).unwrap();
    let first = ppo.evaluate().unwrap().mean_return();
    run(&mut ppo, dir.path());
    let last = ppo.evaluations.last().unwrap().mean_return();
    // An untrained policy falls within about 10 steps; balancing earns 1 per step, up to 1000.
    assert!(first < 30.0, "the untrained policy already balances ({first})");
    let curve: Vec<f64> = ppo.evaluations.iter().map(|e| e.mean_return()).collect();
    println!("{name}: eval returns {curve:?}");
    assert!(last > 200.0, "{name} did not learn: eval return {first} -> {last}");
}

#[test]
fn every_shipped_expert_scores_the_evaluation_it_was_picked_by() {
    let experts = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experts");
    let mut checked = vec![];
    for task_dir in std::fs::read_dir(&experts).unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_dir()) {
        for skill in ["ckpt1", "ckpt2", "ckpt3"] {
            let dir = task_dir.join(skill);
            let loaded = checkpoint::load_policy(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
            let [picked] = &loaded.evaluations[..] else { panic!("{}: one evaluation expected", dir.display()) };
            let mut env = wgail_envs::Env::new(loaded.task).unwrap();
            let episodes = picked.returns.len();
            let again =
                wgail_rl::eval::evaluate_with(&loaded.policy, &mut env, episodes, picked.env_steps, picked.action)
                    .unwrap();
            // The protocol is deterministic (fixed seeds, seeded draws): the same episodes again.
            for (k, (was, is)) in picked.returns.iter().zip(&again.returns).enumerate() {
                assert!(
                    (was - is).abs() <= 1e-6 * was.abs().max(1.0),
                    "{} episode {k}: return {is}, picked at {was}",
                    dir.display()
                );
            }
            checked.push(format!("{}/{skill}", loaded.task));
        }
    }
    assert!(checked.len() >= 12, "HalfCheetah, Hopper, Walker2d and Ant each ship three skills: {checked:?}");
}

#[test]
fn the_policy_starts_with_the_configured_log_std_and_a_checkpoint_keeps_it() {
    let config = PpoConfig { task: Task::InvertedPendulum, num_envs: 1, log_std_init: -2.0, ..PpoConfig::default() };
    let ppo = OnPolicyLearner::new(config, Device::Cpu).unwrap();
    let dir = tempfile::tempdir().unwrap();
    checkpoint::save(&ppo, dir.path(), &Provenance::default(), false).unwrap();
    let std = checkpoint::load_policy(dir.path()).unwrap().policy.std();
    assert!(std.iter().all(|s| (s - (-2f64).exp()).abs() < 1e-6), "{std:?}");
    let default = OnPolicyLearner::new(
        PpoConfig { task: Task::InvertedPendulum, num_envs: 1, ..PpoConfig::default() },
        Device::Cpu,
    )
    .unwrap();
    assert!(default.net.log_std().abs().max().double_value(&[]) == 0.0, "CleanRL's 0 by default");
}

/// Copies in process that stop answering after `steps_left` vector steps, as a sim whose host
/// vanished would.
struct VanishingEnv {
    inner: wgail_envs::VecEnv,
    steps_left: usize,
}

impl wgail_rl::vector_env::VectorEnv for VanishingEnv {
    fn spec(&self) -> &wgail_envs::EnvSpec {
        self.inner.spec()
    }
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<&[f64], wgail_rl::vector_env::StepError> {
        Ok(self.inner.reset(seed))
    }
    fn observations(&self) -> &[f64] {
        self.inner.observations()
    }
    fn step(&mut self, actions: &[f64]) -> Result<&wgail_envs::VecStep, wgail_rl::vector_env::StepError> {
        if self.steps_left == 0 {
            return Err(wgail_rl::vector_env::StepError::Remote("sim /gone: no reply to step within 6.0 s".into()));
        }
        self.steps_left -= 1;
        Ok(self.inner.step(actions)?)
    }
    fn snapshot(&self) -> Option<wgail_envs::VecEnvSnapshot> {
        None
    }
    fn restore(&mut self, _: &wgail_envs::VecEnvSnapshot) -> Result<(), wgail_rl::vector_env::StepError> {
        Err(wgail_rl::vector_env::StepError::Remote("cannot restore".into()))
    }
}

#[test]
fn a_remote_env_that_fails_mid_rollout_stops_training_with_a_checkpoint_of_the_last_iteration() {
    let config = small(Task::Hopper, 5, 1024);
    // Two complete iterations of 64 vector steps, then the host vanishes 10 steps into the third.
    let env = VanishingEnv { inner: wgail_envs::VecEnv::new(Task::Hopper, 2, 1).unwrap(), steps_left: 138 };
    let mut ppo = OnPolicyLearner::with_env(config, Box::new(env), Device::Cpu).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // Checkpoints every 1024 steps: only the failure writes one before the end.
    let error =
        train::train(&mut ppo, &mut EnvReward, dir.path(), &Provenance::default(), &TrainOptions::new(1024), |_, _| {})
            .unwrap_err();
    let message = error.to_string();
    assert!(message.starts_with("training stopped, and its last complete iteration (256 env steps)"), "{message}");
    let cause = std::error::Error::source(&error).map(ToString::to_string);
    assert_eq!(cause.as_deref(), Some("sim /gone: no reply to step within 6.0 s"));
    let saved = train::checkpoint_dir(dir.path(), 256);
    assert!(message.contains(&saved.display().to_string()), "{message}");
    assert_eq!(train::checkpoints(dir.path()).unwrap(), vec![saved.clone()]);
    let (resumed, _) = checkpoint::resume(&saved, Device::Cpu, None).unwrap();
    assert_eq!(resumed.counters.env_steps, 256);
    assert_eq!(resumed.net.params_to_vec(), ppo.net.params_to_vec(), "the saved policy is the last update's");
    assert_eq!(read_metrics(&dir.path().join(train::METRICS_FILE)).unwrap().len(), 2);
}

/// Sparse evaluations before the final figure's window leave the training and the figure as
/// they are: evaluations read the policy and never feed back.
#[test]
fn sparse_early_evaluations_change_neither_the_run_nor_its_final_figure() {
    tch::set_num_threads(1);
    let dense = PpoConfig { final_evaluations: 3, ..small(Task::Hopper, 4, 4096) };
    let sparse = PpoConfig { early_eval_interval_steps: Some(1024), ..dense.clone() };
    let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    let mut runs: Vec<OnPolicyLearner> =
        [dense, sparse].into_iter().map(|config| OnPolicyLearner::new(config, Device::Cpu).unwrap()).collect();
    for (ppo, dir) in runs.iter_mut().zip(&dirs) {
        run(ppo, dir.path());
    }
    assert_eq!(first_difference(&params(&runs[0]), &params(&runs[1])), None);
    let (all, some) = (&runs[0].evaluations, &runs[1].evaluations);
    assert!(some.len() < all.len(), "{} evaluations against {}", some.len(), all.len());
    assert_eq!(all[all.len() - 3..], some[some.len() - 3..]);
    let figures = |ppo: &OnPolicyLearner| wgail_rl::eval::final_figures(&ppo.evaluations, 3);
    assert_eq!(figures(&runs[0]), figures(&runs[1]));
}
