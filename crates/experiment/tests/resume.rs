//! A trainer run stopped midway and resumed from its checkpoint ends where an uninterrupted run
//! does: policy, discriminator, weights and the weights history.

mod support;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use wgail_envs::Task;
use wgail_experiment::config::{Method, TrainerConfig};
use wgail_experiment::layout::{CONFIG_FILE, REWARD_LEARNING_DIR, SUMMARY_FILE, WEIGHTS_HISTORY_FILE};
use wgail_experiment::run::{Event, Trainer};
use wgail_rl::gail::{DiscriminatorConfig, WeightSchedule};
use wgail_rl::train::{checkpoint_dir, resolve_checkpoint, METRICS_FILE};

fn config() -> TrainerConfig {
    TrainerConfig {
        method: Method::Wgail,
        schedule: WeightSchedule { warmup_steps: 256, interval_steps: 256, stop_steps: 1024 },
        ppo: support::small_ppo(4, 1024),
        discriminator: DiscriminatorConfig { batch_size: 64, ..Default::default() },
        checkpoint_interval_steps: 256,
        ..TrainerConfig::default()
    }
}

#[test]
fn a_stopped_and_resumed_run_equals_an_uninterrupted_one() {
    stopped_and_resumed_equals_uninterrupted(config());
}

/// The remedies' state (averaged log-weights, pooled per demonstration) survives a resume too.
#[test]
fn a_resumed_run_with_pooled_and_averaged_weights_equals_an_uninterrupted_one() {
    let config = TrainerConfig {
        weight_pooling: wgail_rl::gail::WeightPooling::Demonstration,
        average_estimates: true,
        ..config()
    };
    stopped_and_resumed_equals_uninterrupted(config);
}

/// T-REX's reward is learned once: a resumed run reads it from the checkpoint, and the
/// running mean a centred reward is paid less of.
#[test]
fn a_resumed_trex_run_equals_an_uninterrupted_one() {
    for center_rewards in [false, true] {
        let trex = wgail_rl::trex::TrexConfig {
            models: 2,
            pairs: 200,
            iterations: 50,
            hidden: vec![16],
            center_rewards,
            ..Default::default()
        };
        stopped_and_resumed_equals_uninterrupted(TrainerConfig { method: Method::Trex, trex, ..config() });
    }
}

/// A run killed before its first checkpoint, which holds nothing to resume, starts again from
/// the same command, and its rows are not repeated.
#[test]
fn a_run_killed_before_its_first_checkpoint_starts_again() {
    let dir = tempfile::tempdir().unwrap();
    let bags = vec![support::write_bag(&dir.path().join("bag"), Task::Hopper, &operators(), 7)];
    let mut straight = Trainer::new(config(), &bags, &dir.path().join("straight"), None).unwrap();
    straight.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();

    let killed = dir.path().join("killed");
    let stop = Arc::new(AtomicBool::new(true));
    Trainer::new(config(), &bags, &killed, None).unwrap().run(stop, |_| {}).unwrap();
    std::fs::remove_dir_all(killed.join("checkpoints")).unwrap();
    std::fs::remove_file(killed.join(SUMMARY_FILE)).unwrap();
    let mut again = Trainer::new(config(), &bags, &killed, None).unwrap();
    again.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
    let history = |run: &std::path::Path| std::fs::read_to_string(run.join(WEIGHTS_HISTORY_FILE)).unwrap();
    assert_eq!(history(&killed), history(&dir.path().join("straight")), "the weights history differs");
    let rows = |run: &std::path::Path| std::fs::read_to_string(run.join(METRICS_FILE)).unwrap().lines().count();
    assert_eq!(rows(&killed), rows(&dir.path().join("straight")), "rows of the killed run were kept");
    assert_eq!(straight.learner.net.params_to_vec(), again.learner.net.params_to_vec(), "the policy differs");

    // A run with a checkpoint is not started again over it.
    let err = Trainer::new(config(), &bags, &killed, None).err().expect("a finished run was started again");
    assert!(format!("{err:#}").contains("already holds a run"), "{err:#}");

    // A checkpoints folder that cannot be read is not taken for an empty one: the rows stay.
    let unreadable = dir.path().join("unreadable");
    std::fs::create_dir(&unreadable).unwrap();
    std::fs::copy(killed.join(METRICS_FILE), unreadable.join(METRICS_FILE)).unwrap();
    std::fs::write(unreadable.join("checkpoints"), "not a folder").unwrap();
    let err =
        Trainer::new(config(), &bags, &unreadable, None).err().expect("an unreadable checkpoints was taken for none");
    assert!(format!("{err:#}").contains("checkpoints"), "{err:#}");
    assert_eq!(rows(&unreadable), rows(&killed), "the rows were removed");
}

/// A T-REX run stopped while it learns its reward keeps the nets it finished, and the same run
/// started again goes on from them to the run an uninterrupted one is.
#[test]
fn a_trex_run_stopped_in_its_reward_learning_goes_on_from_its_finished_nets() {
    let trex =
        wgail_rl::trex::TrexConfig { models: 4, pairs: 400, iterations: 300, hidden: vec![64], ..Default::default() };
    let config = TrainerConfig { method: Method::Trex, trex, ..config() };
    let dir = tempfile::tempdir().unwrap();
    let bags = vec![support::write_bag(&dir.path().join("bag"), Task::Hopper, &operators(), 7)];
    let mut straight = Trainer::new(config.clone(), &bags, &dir.path().join("straight"), None).unwrap();
    straight.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();

    // Stopped once the first net is kept, as Ctrl-C would.
    let cut = dir.path().join("cut");
    let progress = cut.join(REWARD_LEARNING_DIR).join("progress.json");
    let stop = Arc::new(AtomicBool::new(false));
    let watcher = {
        let (stop, progress) = (stop.clone(), progress.clone());
        std::thread::spawn(move || {
            let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
            while !progress.exists() && std::time::Instant::now() < deadline {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            stop.store(true, Ordering::SeqCst);
        })
    };
    let data = || wgail_experiment::demos::load(&bags).unwrap();
    let err = Trainer::on_demonstrations_until(config.clone(), data(), &cut, None, &stop).err().expect("not stopped");
    watcher.join().unwrap();
    let message = format!("{err:#}");
    assert!(message.contains("reward learning stopped after") && message.contains("of 4 nets"), "{message}");
    assert!(progress.exists() && !cut.join(CONFIG_FILE).exists(), "the stopped run left more than its kept nets");

    let mut other = config.clone();
    other.trex.iterations += 1;
    let err = Trainer::new(other, &bags, &cut, None).err().expect("went on with other settings");
    assert!(format!("{err:#}").contains("other settings"), "{err:#}");

    // Marked, the kept nets' record shows that they are read, not learned again.
    let mut record: serde_json::Value = serde_json::from_slice(&std::fs::read(&progress).unwrap()).unwrap();
    record["validation_accuracy"][0] = (-1.0).into();
    std::fs::write(&progress, serde_json::to_vec(&record).unwrap()).unwrap();
    let mut went_on = Trainer::new(config, &bags, &cut, None).unwrap();
    assert!(!cut.join(REWARD_LEARNING_DIR).exists(), "the kept nets outlived the run's start");
    went_on.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
    let (a, b) = (straight.learned_reward.as_ref().unwrap(), went_on.learned_reward.as_ref().unwrap());
    assert_eq!(
        (b.report.validation_accuracy[0], &b.report.validation_accuracy[1..]),
        (-1.0, &a.report.validation_accuracy[1..])
    );
    assert_eq!(straight.learner.net.params_to_vec(), went_on.learner.net.params_to_vec(), "the policy differs");
}

fn operators() -> [support::Operator<'static>; 2] {
    [
        support::Operator {
            name: "steady",
            confidence: 0.9,
            demos: 2,
            steps: 80,
            act: Box::new(|_| vec![0.2, -0.1, 0.3]),
        },
        support::Operator {
            name: "wobbly",
            confidence: 0.2,
            demos: 2,
            steps: 80,
            act: Box::new(|o: &[f64]| o[..3].iter().map(|x| (x * 9.0).sin()).collect()),
        },
    ]
}

fn stopped_and_resumed_equals_uninterrupted(config: TrainerConfig) {
    let dir = tempfile::tempdir().unwrap();
    let operators = operators();
    let bags = vec![support::write_bag(&dir.path().join("bag"), Task::Hopper, &operators, 7)];

    let mut straight = Trainer::new(config.clone(), &bags, &dir.path().join("straight"), None).unwrap();
    straight.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();

    let cut = dir.path().join("cut");
    let mut first = Trainer::new(config.clone(), &bags, &cut, None).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let summary = first
        .run(stop.clone(), |event| {
            if let Event::Progress(p) = event {
                if p.env_steps >= 384 {
                    stop.store(true, Ordering::SeqCst);
                }
            }
        })
        .unwrap();
    assert!(summary.stopped_early);
    drop(first);
    let latest = resolve_checkpoint(&cut).unwrap();
    assert_eq!(latest, checkpoint_dir(&cut, 512), "the stop wrote a checkpoint");
    // Resume from the earlier checkpoint at 256 steps: the history rows written after it
    // (the estimation at 512) must not be repeated.
    std::fs::remove_dir_all(&latest).unwrap();
    let latest = resolve_checkpoint(&cut).unwrap();
    assert_eq!(latest, checkpoint_dir(&cut, 256));
    let history = |run: &std::path::Path| std::fs::read_to_string(run.join(WEIGHTS_HISTORY_FILE)).unwrap();
    let before = history(&cut);
    // Opening a checkpoint, as an analysis does, leaves the run's files alone.
    drop(Trainer::resume(&latest, &bags, None, None).unwrap());
    assert_eq!(history(&cut), before, "opening a checkpoint changed the weights history");
    let mut resumed = Trainer::resume(&latest, &bags, None, None).unwrap();
    resumed.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();

    if let (Some(a), Some(b)) = (straight.gail.as_ref(), resumed.gail.as_ref()) {
        assert_eq!(a.weights, b.weights, "weights differ after resuming");
        assert!(a.discriminator.params.equal(&b.discriminator.params), "the discriminator differs");
    } else {
        assert!(resumed.learned_reward.is_some(), "a run without a discriminator resumed without its learned reward");
    }
    assert_eq!(straight.weights_update(), resumed.weights_update(), "the published weights differ after resuming");
    assert_eq!(straight.learner.net.params_to_vec(), resumed.learner.net.params_to_vec(), "the policy differs");
    assert_eq!(history(&cut), history(&dir.path().join("straight")), "the weights history differs");

    // A finished run given a larger budget trains on to it.
    let finished = resolve_checkpoint(&dir.path().join("straight")).unwrap();
    let mut longer = Trainer::resume(&finished, &bags, Some(1280), None).unwrap();
    longer.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
    assert_eq!((longer.learner.counters.env_steps, longer.config.ppo.total_steps), (1280, 1280));

    // Another bag is refused: its hash differs from the one the run recorded.
    let other = support::write_bag(&dir.path().join("other"), Task::Hopper, &operators, 8);
    let err = Trainer::resume(&latest, &[other], None, None).err().expect("other bags are refused");
    assert!(format!("{err:#}").contains("other bags"), "{err:#}");
}

#[test]
fn bags_of_another_task_are_refused_with_a_hint_and_no_run_is_started() {
    let dir = tempfile::tempdir().unwrap();
    let operators = [support::Operator {
        name: "steady",
        confidence: 0.9,
        demos: 1,
        steps: 20,
        act: Box::new(|_| vec![0.2, -0.1, 0.3]),
    }];
    let bags = vec![support::write_bag(&dir.path().join("bag"), Task::Hopper, &operators, 7)];
    let mut cheetah = config();
    cheetah.ppo.task = Task::HalfCheetah;
    let run_dir = dir.path().join("run");
    let err = match Trainer::new(cheetah, &bags, &run_dir, None) {
        Ok(_) => panic!("a HalfCheetah trainer took Hopper's bags"),
        Err(err) => format!("{err:#}"),
    };
    assert_eq!(err, "the bags hold 11-dim observations and 3-dim actions, HalfCheetah-v5 has 17 and 6 (name the bags' task with --task)");
    assert!(!run_dir.exists(), "nothing is written for a refused run");
}
