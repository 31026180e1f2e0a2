//! Experiments, without ROS: what the trainer node and the command line run, as plain
//! libraries.
//!
//! - [`run`]: one training run of weighted GAIL (or a baseline) on demonstration bags
//!   ([`demos`]), with the settings of [`config`]; it resumes from its checkpoints, and writes
//!   the files of [`layout`]: the weights history, [`summary`] and [`report`];
//! - [`eq19`]: Eq. 19's two terms at a checkpoint, to say why the weights rank as they do;
//! - [`expert_run`]: training an expert on the env reward, and [`experts`]: picking the three
//!   operator skills of a task from expert runs;
//! - [`provenance`]: the commit a run was made by, and the CPU it ran on;
//! - [`ratio_study`]: the paper's Figure 2 from a sweep's kept summaries.

pub mod config;
pub mod demos;
pub mod eq19;
mod error;
pub mod expert_run;
pub mod experts;
pub mod layout;
pub mod provenance;
pub mod ratio_study;
pub mod report;
pub mod run;
pub mod summary;

pub use error::{with_causes, ExperimentError, Result};
