//! Many demonstrations: on an Ant-v5 bag of at least N pairs (written here, offline, with the bag
//! writer from simulated episodes, and removed at the end), the time and peak resident memory of
//! loading it, of the trainer's start and first round of 2,048 steps (with one weight
//! estimation over every pair), and of `wgail bag filter --weights` on the run's per-pair
//! weights file. One size per process, so the peak memory is that size's: the trainer's at its
//! run's end, and the whole process's after the filter. Prints one JSON line.
//!
//! `cargo bench -p wgail-experiment --bench large_bags -- --pairs N`

#[path = "../tests/support/mod.rs"]
mod support;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use wgail_bag::weights::WeightsFile;
use wgail_bag::{filter, Selection};
use wgail_envs::Task;
use wgail_experiment::config::TrainerConfig;
use wgail_experiment::run::Trainer;
use wgail_rl::train::{read_metrics, METRICS_FILE};

/// The peak resident set of this process so far, in MB (`VmHWM`).
fn peak_resident_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kb =
        status.lines().find_map(|l| l.strip_prefix("VmHWM:")).and_then(|v| v.split_whitespace().next()?.parse().ok());
    kb.map_or(f64::NAN, |kb: f64| kb / 1024.0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let pairs: usize = args.iter().position(|a| a == "--pairs").map_or(10_000, |i| args[i + 1].parse().unwrap());
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");

    // Two operators, each standing and twitching (Ant rarely falls), demonstrations of 1,000 steps.
    let started = Instant::now();
    let twitch = |scale: f64| -> support::Act<'static> {
        Box::new(move |obs: &[f64]| (0..8).map(|j| (obs[j % obs.len()] * 97.0 + j as f64).sin() * scale).collect())
    };
    let demos = (pairs * 16 / 10).div_ceil(2000); // some episodes end early: about 670 steps each
    let operators = [
        support::Operator { name: "steady", confidence: 0.9, demos, steps: 1000, act: twitch(0.2) },
        support::Operator { name: "shaky", confidence: 0.3, demos, steps: 1000, act: twitch(0.6) },
    ];
    support::write_bag(&bag, Task::Ant, &operators, 0);
    let write_s = started.elapsed().as_secs_f64();

    let started = Instant::now();
    let loaded = wgail_experiment::demos::load(std::slice::from_ref(&bag)).unwrap();
    let load_s = started.elapsed().as_secs_f64();
    let loaded_pairs = loaded.demos.len();
    let load_peak_mb = peak_resident_mb();
    drop(loaded);

    let mut config = TrainerConfig::default();
    config.ppo.task = Task::Ant;
    config.ppo.total_steps = 2048;
    config.ppo.eval_episodes = 1;
    config.schedule.warmup_steps = 1; // one estimation, at the first round's end
    let run = dir.path().join("run");
    let started = Instant::now();
    let mut trainer = Trainer::new(config, std::slice::from_ref(&bag), &run, None).unwrap();
    let start_s = started.elapsed().as_secs_f64();
    let start_peak_mb = peak_resident_mb();
    let mut first_round_s = f64::NAN;
    trainer
        .run(Arc::new(AtomicBool::new(false)), |event| {
            if first_round_s.is_nan() && matches!(event, wgail_experiment::run::Event::Progress(_)) {
                first_round_s = started.elapsed().as_secs_f64();
            }
        })
        .unwrap();
    let run_s = started.elapsed().as_secs_f64();
    let trainer_peak_mb = peak_resident_mb();
    drop(trainer);
    let row = read_metrics(&run.join(METRICS_FILE)).unwrap().pop().unwrap();

    let weights = run.join(wgail_experiment::layout::WEIGHTS_FILE);
    let started = Instant::now();
    let means = WeightsFile::read(&weights).unwrap().mean_weights();
    let keep = Selection::Keep(means.into_iter().filter(|(_, w)| *w >= 1.0).map(|(id, _)| id).collect());
    let filtered = filter(&bag, &dir.path().join("filtered"), &keep).unwrap();
    let filter_s = started.elapsed().as_secs_f64();

    println!(
        "{{\"task\": \"Ant-v5\", \"pairs\": {loaded_pairs}, \"write_s\": {write_s:.2}, \"load_s\": {load_s:.3}, \"load_pairs_per_s\": {:.0}, \"trainer_start_s\": {start_s:.2}, \"first_round_done_s\": {first_round_s:.2}, \"weight_estimation_s\": {:.3}, \"run_with_outputs_s\": {run_s:.2}, \"filter_s\": {filter_s:.2}, \"filter_kept\": {}, \"load_peak_resident_mb\": {load_peak_mb:.0}, \"trainer_start_peak_resident_mb\": {start_peak_mb:.0}, \"trainer_peak_resident_mb\": {trainer_peak_mb:.0}, \"peak_resident_mb\": {:.0}}}",
        loaded_pairs as f64 / load_s,
        row.phases.weight_estimation_s,
        filtered.kept.len(),
        peak_resident_mb()
    );
}
