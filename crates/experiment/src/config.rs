//! The trainer's settings: one YAML file (`configs/trainer.yaml` holds the defaults), every
//! field optional.

use serde::{Deserialize, Serialize};
use wgail_rl::bc::BcConfig;
use wgail_rl::config::PpoConfig;
use wgail_rl::gail::{DiscriminatorConfig, WeightSchedule, Weighting};

/// The imitation method; all but `bc` train PPO on the discriminator's reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Weighted GAIL with Eq. 19 weights (the paper's method).
    Wgail,
    /// Plain GAIL: every pair weighs 1.
    Gail,
    /// The paper's ablation: w = 1/D.
    InverseD,
    /// 2IWIL-style: weights from the bag's per-demonstration confidence.
    Confidence,
    /// Behavior cloning: no environment, no discriminator.
    Bc,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Wgail => "wgail",
            Method::Gail => "gail",
            Method::InverseD => "inverse_d",
            Method::Confidence => "confidence",
            Method::Bc => "bc",
        }
    }

    pub fn weighting(self, beta: f64) -> Option<Weighting> {
        match self {
            Method::Wgail => Some(Weighting::Wgail { beta }),
            Method::Gail => Some(Weighting::Unit),
            Method::InverseD => Some(Weighting::InverseDiscriminator),
            Method::Confidence => Some(Weighting::Confidence),
            Method::Bc => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainerConfig {
    pub method: Method,
    /// Eq. 19's β.
    pub beta: f64,
    /// Rescale the weights to mean 1 after each estimation. The reference code does not; we do
    /// by default, because unnormalized weights shrink the demonstration term as D sharpens,
    /// and the policy then loses its signal.
    pub normalize_weights: bool,
    pub schedule: WeightSchedule,
    pub discriminator: DiscriminatorConfig,
    pub ppo: PpoConfig,
    pub bc: BcConfig,
    /// A resumable checkpoint every this many env steps (and at the end).
    pub checkpoint_interval_steps: u64,
    /// `/wgail/demo_weights` is published after each re-estimation and at least this often.
    pub publish_period_s: f64,
}

impl Default for TrainerConfig {
    fn default() -> Self {
        TrainerConfig {
            method: Method::Wgail,
            beta: 1.0,
            normalize_weights: true,
            schedule: WeightSchedule { warmup_steps: 100_000, interval_steps: 100_000, stop_steps: 1_000_000 },
            discriminator: DiscriminatorConfig::default(),
            // The benchmark's shape: 8 envs × 256 steps per update, on both cores, off libtorch.
            ppo: PpoConfig {
                num_envs: 8,
                steps_per_env: 256,
                env_threads: 2,
                fused_cpu_update: true,
                ..PpoConfig::default()
            },
            bc: BcConfig::default(),
            checkpoint_interval_steps: 100_000,
            publish_period_s: 5.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_config_file_is_the_default() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/trainer.yaml");
        let text = std::fs::read_to_string(path).unwrap();
        let parsed: TrainerConfig = serde_saphyr::from_str(&text).unwrap();
        assert_eq!(parsed, TrainerConfig::default(), "configs/trainer.yaml drifted from TrainerConfig::default()");
    }

    #[test]
    fn an_unknown_field_is_an_error_that_names_it() {
        let err = serde_saphyr::from_str::<TrainerConfig>("betta: 2\n").unwrap_err();
        assert!(err.to_string().contains("betta"), "{err}");
    }
}
