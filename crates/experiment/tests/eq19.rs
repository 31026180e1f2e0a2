//! Eq. 19's terms at a checkpoint add up to the log-weights the trainer estimates, per pair, and
//! opening the checkpoint to take them leaves the run as it was.

mod support;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use wgail_envs::Task;
use wgail_experiment::config::{Method, TrainerConfig};
use wgail_experiment::eq19::Eq19Terms;
use wgail_experiment::run::Trainer;
use wgail_rl::gail::{DiscriminatorConfig, WeightSchedule};
use wgail_rl::train::resolve_checkpoint;

fn operators() -> [support::Operator<'static>; 2] {
    [
        support::Operator {
            name: "steady",
            confidence: 0.9,
            demos: 2,
            steps: 60,
            act: Box::new(|_| vec![0.2, -0.1, 0.3]),
        },
        support::Operator {
            name: "wobbly",
            confidence: 0.2,
            demos: 3,
            steps: 40,
            act: Box::new(|o: &[f64]| o[..3].iter().map(|x| (x * 9.0).sin()).collect()),
        },
    ]
}

fn config(method: Method) -> TrainerConfig {
    TrainerConfig {
        method,
        beta: 2.0,
        schedule: WeightSchedule { warmup_steps: 256, interval_steps: 256, stop_steps: 512 },
        ppo: support::small_ppo(3, 512),
        discriminator: DiscriminatorConfig { batch_size: 64, ..Default::default() },
        checkpoint_interval_steps: 256,
        ..TrainerConfig::default()
    }
}

#[test]
fn the_terms_add_up_to_the_trainers_log_weights_and_leave_the_run_alone() {
    let dir = tempfile::tempdir().unwrap();
    let bags = vec![support::write_bag(&dir.path().join("bag"), Task::Hopper, &operators(), 11)];
    let run = dir.path().join("run");
    let mut trainer = Trainer::new(config(Method::Wgail), &bags, &run, None).unwrap();
    trainer.run(Arc::new(AtomicBool::new(false)), |_| {}).unwrap();

    let terms = Eq19Terms::of(&trainer).unwrap();
    let gail = trainer.gail.as_ref().unwrap();
    let learner = &trainer.learner;
    let log_w = gail.log_weights(&learner.net, &learner.observation_normalizer).unwrap();
    assert_eq!(terms.pairs.len(), log_w.len());
    for (pair, estimated) in terms.pairs.iter().zip(&log_w) {
        let from_terms = (pair.log_pi + pair.neg_logit_d) / (terms.beta + 1.0);
        assert!(
            (from_terms - estimated).abs() < 1e-4 * (1.0 + estimated.abs()),
            "{pair:?}: {from_terms} against {estimated}"
        );
    }
    // Per operator: every pair counted once, and each demonstration's steps numbered from 0.
    // (Hopper falls, so a demonstration can end before its operator's step limit.)
    let demos = &gail.demos;
    let pairs_of =
        |name: &str| demos.demo_of_pair.iter().filter(|&&d| demos.demos[d as usize].operator_name == name).count();
    let counts: Vec<(&str, usize)> = terms.operators.iter().map(|o| (o.operator.as_str(), o.pairs)).collect();
    assert_eq!(counts, [("steady", pairs_of("steady")), ("wobbly", pairs_of("wobbly"))]);
    assert_eq!(terms.pairs.iter().filter(|p| p.step == 0).count(), 5);
    let last_steps: usize = (0..demos.demos.len())
        .map(|d| {
            terms
                .pairs
                .iter()
                .zip(&demos.demo_of_pair)
                .filter(|(_, &of)| of as usize == d)
                .map(|(p, _)| p.step + 1)
                .max()
                .unwrap()
        })
        .sum();
    assert_eq!(last_steps, terms.pairs.len(), "each demonstration's steps run 0, 1, … without a gap");
    assert!(terms.auc.is_some() && terms.sd_log_pi > 0.0 && terms.sd_neg_logit_d > 0.0);
    assert!(terms.table().contains(&format!("| steady | {} |", pairs_of("steady"))), "{}", terms.table());
    assert!(!terms.reading().starts_with("this"), "{}", terms.reading());

    // Opening an earlier checkpoint, as `wgail report --terms` does, changes no file of the run.
    let files = |run: &std::path::Path| -> Vec<(String, Vec<u8>)> {
        let mut files: Vec<_> = std::fs::read_dir(run)
            .unwrap()
            .flatten()
            .filter(|e| e.path().is_file())
            .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap()))
            .collect();
        files.sort();
        files
    };
    let before = files(&run);
    let earlier = wgail_rl::train::checkpoint_dir(&run, 256);
    assert_ne!(earlier, resolve_checkpoint(&run).unwrap());
    let opened = Trainer::resume(&earlier, &bags, None, None).unwrap();
    Eq19Terms::of(&opened).unwrap();
    drop(opened);
    assert_eq!(files(&run), before, "opening a checkpoint changed the run's files");
}

#[test]
fn a_run_without_a_discriminator_is_refused_and_another_methods_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let bags = vec![support::write_bag(&dir.path().join("bag"), Task::Hopper, &operators(), 11)];
    let trainer = Trainer::new(config(Method::Bc), &bags, &dir.path().join("run"), None).unwrap();
    let err = Eq19Terms::of(&trainer).expect_err("BC has no discriminator");
    assert!(format!("{err}").contains("bc run has no discriminator"), "{err}");
    // GAIL has a discriminator and a policy, but its weights are not Eq. 19's, and the reading says so.
    let gail = Trainer::new(config(Method::Gail), &bags, &dir.path().join("gail"), None).unwrap();
    let reading = Eq19Terms::of(&gail).unwrap().reading();
    assert!(reading.starts_with("this gail run's weights do not come from Eq. 19"), "{reading}");
}
