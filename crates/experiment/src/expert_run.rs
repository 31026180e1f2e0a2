//! A training run on the env reward, as the experts behind the operators are trained: a run
//! directory with its config, metrics and resumable checkpoints ([`crate::layout`]), started
//! afresh or resumed from a checkpoint.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use wgail_rl::checkpoint::{self, Provenance};
use wgail_rl::config::PpoConfig;
use wgail_rl::learner::OnPolicyLearner;
use wgail_rl::reward::EnvReward;
use wgail_rl::train::{self, IterationReport, TrainOptions};

use crate::error::Result;
use crate::layout;

pub struct ExpertRun {
    pub dir: PathBuf,
    pub learner: OnPolicyLearner,
    pub provenance: Provenance,
}

impl ExpertRun {
    /// A fresh run of `config` in `dir`, which must not hold a run already.
    pub fn new(config: PpoConfig, dir: &Path) -> Result<ExpertRun> {
        let resume = format!("resume it with `wgail ppo resume {}`", dir.display());
        layout::create_run_dir(dir, &config, &resume)?;
        let learner = OnPolicyLearner::new(config, wgail_rl::training_device())?;
        Ok(ExpertRun { dir: dir.to_owned(), learner, provenance: crate::provenance::provenance(None) })
    }

    /// Continues the run of a checkpoint, or of a run directory's latest one, exactly as if it had
    /// not stopped; `total_steps` may raise its budget.
    pub fn resume(path: &Path, total_steps: Option<u64>) -> Result<ExpertRun> {
        let checkpoint = train::resolve_checkpoint(path)?;
        let dir = layout::run_dir_of(&checkpoint)?;
        let (learner, provenance) = checkpoint::resume(&checkpoint, wgail_rl::training_device(), total_steps)?;
        Ok(ExpertRun { dir, learner, provenance })
    }

    /// Trains until the budget or `stop`, with a checkpoint every `checkpoint_every` env steps.
    pub fn train(
        &mut self,
        checkpoint_every: u64,
        stop: Arc<AtomicBool>,
        mut on_iteration: impl FnMut(&IterationReport),
    ) -> Result<()> {
        let options = TrainOptions { checkpoint_interval_steps: checkpoint_every, stop };
        train::train(&mut self.learner, &mut EnvReward, &self.dir, &self.provenance, &options, |report, _| {
            on_iteration(report)
        })?;
        Ok(())
    }
}
