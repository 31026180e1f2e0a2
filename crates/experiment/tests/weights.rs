//! The paper's claim on a small budget: after training, WGAIL weighs the good operator's
//! demonstrations above the poor one's. The operators are the shipped Walker2d experts ckpt3
//! (the best) and ckpt1 (about 20% of its final x), acting as the operator node does:
//! sampling from their own Gaussian, not only its mean (deterministic demonstrations let the
//! discriminator tell the agent by its action noise alone, and GAIL then stalls).

mod support;

use std::cell::RefCell;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use wgail_envs::Task;
use wgail_experiment::config::{Method, TrainerConfig};
use wgail_experiment::run::Trainer;
use wgail_rl::checkpoint::load_policy;
use wgail_rl::config::PpoConfig;
use wgail_rl::gail::WeightSchedule;
use wgail_rl::policy::PolicySnapshot;

/// A bag of the shipped Walker2d ckpt3 (confidence 1) and ckpt1 (0.2), 4 demonstrations of
/// up to 500 steps each, sampled as the operator node samples.
fn walker_bag(dir: &std::path::Path) -> std::path::PathBuf {
    let experts = support::repo_root().join("experts/Walker2d-v5");
    let good = load_policy(&experts.join("ckpt3")).unwrap().policy;
    let poor = load_policy(&experts.join("ckpt1")).unwrap().policy;
    let rng = RefCell::new(ChaCha8Rng::seed_from_u64(5));
    let sample = |policy: &PolicySnapshot, obs: &[f64]| {
        let mut action = vec![0.0f32; policy.action_dim()];
        policy.sample_normalized(&policy.normalizer.normalize(obs), &mut *rng.borrow_mut(), &mut action);
        policy.clip(action.iter().map(|&a| a as f64))
    };
    let operators = [
        support::Operator {
            name: "ckpt3",
            confidence: 1.0,
            demos: 4,
            steps: 500,
            act: Box::new(|obs: &[f64]| sample(&good, obs)),
        },
        support::Operator {
            name: "ckpt1",
            confidence: 0.2,
            demos: 4,
            steps: 500,
            act: Box::new(|obs: &[f64]| sample(&poor, obs)),
        },
    ];
    support::write_bag(&dir.join("bag"), Task::Walker2d, &operators, 100)
}

/// Walker2d on 8 copies, one evaluation episode every `eval_interval_steps`, no checkpoint
/// before the end.
fn walker_config(total_steps: u64, eval_interval_steps: u64) -> TrainerConfig {
    TrainerConfig {
        ppo: PpoConfig {
            task: Task::Walker2d,
            seed: 1,
            total_steps,
            num_envs: 8,
            steps_per_env: 256,
            env_threads: 2,
            eval_interval_steps,
            eval_episodes: 1,
            ..PpoConfig::default()
        },
        checkpoint_interval_steps: 1 << 40,
        ..TrainerConfig::default()
    }
}

/// Trains `config` on `bag` into `dir/run`: the trainer, and ckpt3's and ckpt1's mean weights.
fn train(config: TrainerConfig, bag: &std::path::Path, dir: &std::path::Path) -> (Trainer, f64, f64) {
    tch::set_num_threads(1);
    let mut trainer = Trainer::new(config, &[bag.to_owned()], &dir.join("run"), None).unwrap();
    let summary = trainer.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
    let (good, poor) = (summary.operators["ckpt3"].mean_weight, summary.operators["ckpt1"].mean_weight);
    (trainer, good, poor)
}

#[test]
fn wgail_weighs_the_good_operators_demonstrations_above_the_poor_ones() {
    let dir = tempfile::tempdir().unwrap();
    let bag = walker_bag(dir.path());
    let config = TrainerConfig {
        method: Method::Wgail,
        schedule: WeightSchedule { warmup_steps: 32_768, interval_steps: 16_384, stop_steps: 131_072 },
        ..walker_config(131_072, 65_536)
    };
    let (trainer, good, poor) = train(config, &bag, dir.path());
    println!("mean weight: ckpt3 {good:.3}, ckpt1 {poor:.3}");
    assert_eq!(trainer.gail.as_ref().unwrap().estimations, 7);
    // Measured: 1.36 against 0.51 (seed 1, AMD EPYC).
    assert!(
        good > 1.5 * poor && good - poor > 0.3,
        "the good operator's mean weight {good:.3} is not clearly above the poor one's {poor:.3}"
    );
    // The run's outputs exist: the per-pair weights file and the report.
    let weights = wgail_bag::weights::WeightsFile::read(&dir.path().join("run/weights.jsonl")).unwrap();
    let dataset = wgail_bag::Dataset::read(&[bag], wgail_bag::ReadMode::Strict).unwrap();
    let pairs: usize = dataset.demonstrations.iter().map(|d| d.len()).sum();
    assert!(pairs > 8 * 100, "{pairs} pairs: the demonstrations fell at once");
    assert_eq!(weights.pairs.len(), pairs);
    for plot in ["learning_curve.png", "weights_by_demo.png", "weights_by_operator.png", "final_weights.png"] {
        assert!(dir.path().join("run/report").join(plot).exists(), "{plot} missing");
    }
}

/// Pooled over each demonstration, every pair of a demonstration carries one weight, and the
/// good operator's demonstrations weigh more than the poor one's.
#[test]
fn pooled_weights_are_one_per_demonstration_and_rank_the_operators() {
    let dir = tempfile::tempdir().unwrap();
    let bag = walker_bag(dir.path());
    let config = TrainerConfig {
        method: Method::Wgail,
        weight_pooling: wgail_rl::gail::WeightPooling::Demonstration,
        schedule: WeightSchedule { warmup_steps: 32_768, interval_steps: 16_384, stop_steps: 131_072 },
        ..walker_config(131_072, 65_536)
    };
    let (trainer, good, poor) = train(config, &bag, dir.path());
    println!("mean weight, pooled: ckpt3 {good:.3}, ckpt1 {poor:.3}");
    let gail = trainer.gail.as_ref().unwrap();
    assert_eq!(gail.estimations, 7);
    for (demo, _) in gail.demos.demos.iter().enumerate() {
        let mut weights = gail.demos.demo_of_pair.iter().zip(&gail.weights).filter(|(d, _)| **d as usize == demo);
        let (_, first) = weights.next().expect("every demonstration has pairs");
        assert!(weights.all(|(_, w)| w == first), "demonstration {demo}: its pairs weigh differently");
    }
    // Measured: 1.25 against 0.66 (seed 1, AMD EPYC).
    assert!(good > 1.5 * poor && good - poor > 0.3, "pooled: ckpt3 {good:.3} is not clearly above ckpt1 {poor:.3}");
}

#[test]
fn two_iwil_predicts_the_unlabelled_pairs_confidence_and_trains_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let bag = walker_bag(dir.path());
    let config = TrainerConfig {
        method: Method::TwoIwil,
        two_iwil: wgail_rl::two_iwil::TwoIwilConfig { labelled_fraction: 0.2, iterations: 3_000 },
        ..walker_config(4_096, 4_096)
    };
    let (trainer, good, poor) = train(config, &bag, dir.path());
    println!("2IWIL mean weight: ckpt3 {good:.3}, ckpt1 {poor:.3}");
    // Given confidences alone would give exactly 1 / 0.6 and 0.2 / 0.6 here (equal pair counts
    // aside); the classifier's predictions for the unlabelled 80% must keep that order.
    assert!(good > 2.0 * poor, "ckpt3's pairs weigh {good:.3}, ckpt1's {poor:.3}");
    let weights = &trainer.gail.as_ref().unwrap().weights;
    let mut distinct: Vec<u64> = weights.iter().map(|w| w.to_bits()).collect();
    distinct.sort();
    distinct.dedup();
    assert!(distinct.len() > weights.len() / 2, "the unlabelled pairs got no predicted confidences of their own");
}

/// T-REX's reward, learned from snippets of three of each operator's demonstrations, ranks
/// snippets of the fourth (never trained on) ckpt3 above ckpt1; and T-REX trains end to end,
/// its reward-derived scores putting ckpt3's pairs first.
#[test]
fn trex_ranks_held_out_real_snippets_and_trains_end_to_end() {
    use wgail_rl::trex::{self, LearnedReward, TrexConfig};
    let dir = tempfile::tempdir().unwrap();
    let bag = walker_bag(dir.path());
    let trex_config =
        TrexConfig { models: 2, pairs: 2_000, iterations: 600, hidden: vec![64, 64], ..Default::default() };

    let demos = wgail_experiment::demos::load(std::slice::from_ref(&bag)).unwrap().demos;
    let trajectories = trex::ranked_by_confidence(&demos).unwrap();
    assert_eq!(trajectories.len(), 8);
    let is_last_of_its_operator = |i: usize| i % 4 == 3;
    let (held_out, training): (Vec<_>, Vec<_>) =
        trajectories.iter().cloned().enumerate().partition(|(i, _)| is_last_of_its_operator(*i));
    let training: Vec<_> = training.into_iter().map(|(_, t)| t).collect();
    let held_out: Vec<_> = held_out.into_iter().map(|(_, t)| t).collect();
    assert_ne!(held_out[0].rank, held_out[1].rank, "one held-out demonstration of each operator");
    let observations = demos.observation_tensor(tch::Device::Cpu);
    let reward =
        LearnedReward::learn(&observations, &training, 0.0, &trex_config, &mut ChaCha8Rng::seed_from_u64(1), None)
            .unwrap();
    let snippets =
        trex::snippet_pairs(&held_out, 500, trex_config.snippet_steps, 0.0, &mut ChaCha8Rng::seed_from_u64(2));
    let accuracy = trex::ensemble_ranking_accuracy(&reward, &observations, &held_out, &snippets);
    println!("T-REX: held-out ckpt3 over ckpt1 in {accuracy:.3} of 500 snippet pairs; {:?}", reward.report);
    assert!(accuracy >= 0.9, "T-REX ranked held-out ckpt3 snippets above ckpt1 in only {accuracy:.3} of pairs");

    let config = TrainerConfig { method: Method::Trex, trex: trex_config, ..walker_config(4_096, 4_096) };
    let (trainer, good, poor) = train(config, &bag, dir.path());
    println!("T-REX mean score: ckpt3 {good:.3}, ckpt1 {poor:.3}");
    assert!(trainer.gail.is_none() && trainer.learned_reward.is_some());
    assert!(good > poor, "T-REX's reward scores ckpt3's pairs {good:.3}, ckpt1's {poor:.3}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("run/summary.json")).unwrap()).unwrap();
    assert_eq!((summary["method"].as_str(), summary["env_steps"].as_u64()), (Some("trex"), Some(4_096)));
    let checkpoint = trainer.run_dir.join("checkpoints/step-000004096");
    assert!(checkpoint.join(trex::TREX_TENSORS_FILE).exists(), "the checkpoint holds no learned reward");
}

/// D-REX never sees the confidences: its reward, learned from a BC policy's noisy rollouts,
/// ranks held-out rollout snippets by their noise, and D-REX trains end to end. How it ranks the
/// real demonstrations' snippets, ckpt3 against ckpt1, is printed: no bar is met there
/// (RESULTS.md, "T-REX and D-REX").
#[test]
fn drex_ranks_held_out_noisy_snippets_and_trains_end_to_end() {
    use wgail_rl::drex::DrexConfig;
    use wgail_rl::trex::{self, TrexConfig};
    let dir = tempfile::tempdir().unwrap();
    let bag = walker_bag(dir.path());
    // WGAIL_DREX_FULL=1: the default settings, as RESULTS.md measured them (16 minutes here).
    let drex = match std::env::var_os("WGAIL_DREX_FULL") {
        Some(_) => DrexConfig::default(),
        None => DrexConfig {
            noise_levels: vec![0.0, 0.25, 0.5, 0.75, 1.0],
            episodes_per_level: 2,
            min_noise_gap: 0.5,
            trex: TrexConfig {
                models: 2,
                pairs: 2_000,
                iterations: 600,
                hidden: vec![64, 64],
                snippet_steps: 40,
                center_rewards: true,
                ..Default::default()
            },
        },
    };
    let validation_pairs = (drex.trex.pairs as f64 * drex.trex.validation_fraction).round() as usize;
    let config = TrainerConfig { method: Method::Drex, drex, ..walker_config(4_096, 4_096) };
    let (trainer, good, poor) = train(config, &bag, dir.path());
    println!(
        "D-REX mean score: ckpt3 {good:.3}, ckpt1 {poor:.3}; {:?}",
        trainer.learned_reward.as_ref().unwrap().report
    );

    let demos = &trainer.data.demos;
    let trajectories = trex::ranked_by_confidence(demos).unwrap();
    let snippets = trex::snippet_pairs(&trajectories, 500, 40, 0.0, &mut ChaCha8Rng::seed_from_u64(2));
    let observations = demos.observation_tensor(tch::Device::Cpu);
    let reward = trainer.learned_reward.as_ref().unwrap();
    let accuracy = trex::ensemble_ranking_accuracy(reward, &observations, &trajectories, &snippets);
    println!("D-REX: real ckpt3 over ckpt1 in {accuracy:.3} of 500 snippet pairs");
    for (net, held_out) in reward.report.validation_accuracy.iter().enumerate() {
        assert!(*held_out >= 0.9, "D-REX's net {net} ranked only {held_out:.3} of held-out noisy snippet pairs right");
    }
    assert_eq!(reward.report.validation_pairs, validation_pairs);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("run/summary.json")).unwrap()).unwrap();
    assert_eq!((summary["method"].as_str(), summary["env_steps"].as_u64()), (Some("drex"), Some(4_096)));
    // PPO's reward is centred on its running mean, which each metrics row reports.
    let metrics = std::fs::read_to_string(dir.path().join("run/metrics.jsonl")).unwrap();
    let last: serde_json::Value = serde_json::from_str(metrics.lines().last().unwrap()).unwrap();
    assert!(last["learned_reward_mean"].as_f64().is_some_and(f64::is_finite), "{last}");

    // A noise level that is no probability is refused by name, and no run directory is left.
    let mut bad = TrainerConfig { method: Method::Drex, ..walker_config(4_096, 4_096) };
    bad.drex.noise_levels = vec![0.0, 1.5];
    let refused = dir.path().join("refused");
    let err = Trainer::new(bad, std::slice::from_ref(&bag), &refused, None).err().expect("ε = 1.5 is refused");
    assert!(err.to_string().contains("drex.noise_levels: 1.5"), "{err}");
    assert!(!refused.exists(), "a refused run left {}", refused.display());
}

#[test]
fn an_early_evaluation_interval_off_the_interval_is_refused_before_the_run_directory_is_made() {
    let dir = tempfile::tempdir().unwrap();
    let bag = walker_bag(dir.path());
    let mut bad = walker_config(4_096, 1_024);
    bad.ppo.early_eval_interval_steps = Some(1_500);
    let refused = dir.path().join("refused");
    let err = Trainer::new(bad, std::slice::from_ref(&bag), &refused, None).err().expect("1,500 is refused");
    assert!(err.to_string().contains("ppo.early_eval_interval_steps: 1500"), "{err}");
    assert!(!refused.exists(), "a refused run left {}", refused.display());
}
