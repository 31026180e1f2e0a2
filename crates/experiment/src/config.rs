//! The trainer's settings: one YAML file (`configs/trainer.yaml` holds the defaults), every
//! field optional.

use serde::{Deserialize, Serialize};
use wgail_rl::bc::BcConfig;
use wgail_rl::config::PpoConfig;
use wgail_rl::drex::DrexConfig;
use wgail_rl::gail::{DiscriminatorConfig, WeightPooling, WeightSchedule, Weighting};
use wgail_rl::trex::TrexConfig;
use wgail_rl::two_iwil::TwoIwilConfig;

/// The imitation method; all but `bc`, `trex` and `drex` train PPO on the discriminator's reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Weighted GAIL with Eq. 19 weights (the paper's method).
    Wgail,
    /// Plain GAIL: every pair weighs 1.
    Gail,
    /// The paper's ablation: w = 1/D.
    InverseD,
    /// Weights from every demonstration's given confidence, w = c / mean(c).
    #[serde(alias = "confidence")]
    #[value(alias = "confidence")]
    GivenConfidence,
    /// 2IWIL: confidences given for a labelled fraction of the pairs, a classifier's for the rest.
    #[serde(rename = "2iwil")]
    #[value(name = "2iwil")]
    TwoIwil,
    /// Behavior cloning: no environment, no discriminator.
    Bc,
    /// T-REX: a reward learned first from snippets ranked by their demonstrations' confidence
    /// (the paper's time prior on stage bags), then PPO on it; no discriminator.
    Trex,
    /// D-REX: T-REX on rollouts of a BC policy at several ε-greedy noise levels, ranked by the
    /// noise; no confidence read, no discriminator.
    Drex,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Wgail => "wgail",
            Method::Gail => "gail",
            Method::InverseD => "inverse_d",
            Method::GivenConfidence => "given_confidence",
            Method::TwoIwil => "2iwil",
            Method::Bc => "bc",
            Method::Trex => "trex",
            Method::Drex => "drex",
        }
    }

    pub fn weighting(self, config: &TrainerConfig) -> Option<Weighting> {
        match self {
            Method::Wgail => Some(Weighting::Wgail { beta: config.beta }),
            Method::Gail => Some(Weighting::Unit),
            Method::InverseD => Some(Weighting::InverseDiscriminator),
            Method::GivenConfidence => Some(Weighting::GivenConfidence),
            Method::TwoIwil => Some(Weighting::TwoIwil {
                labelled_fraction: config.two_iwil.labelled_fraction,
                iterations: config.two_iwil.iterations,
            }),
            Method::Bc | Method::Trex | Method::Drex => None,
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
    /// `pair` (the paper's), or `demonstration`: each pair gets its demonstration's mean
    /// estimated log-weight (RESULTS.md, "The Hopper demo's weights").
    pub weight_pooling: WeightPooling,
    /// Weights from the mean of every estimation's log-weights so far, not the latest alone.
    pub average_estimates: bool,
    /// WGAIL's first estimate is w = 1/D (early D's), and Eq. 19 takes over from the second
    /// (WGAIL only: the other methods do not use Eq. 19).
    pub first_estimate_from_d: bool,
    pub schedule: WeightSchedule,
    /// 2IWIL's labelled share of the pairs and its classifier's training.
    pub two_iwil: TwoIwilConfig,
    /// T-REX's snippets and reward nets.
    pub trex: TrexConfig,
    /// D-REX's noise levels and its reward learning (its BC is `bc`'s).
    pub drex: DrexConfig,
    /// Train on a random subset of this many of the bags' pairs, seeded by the run's seed
    /// (the reference code's 1,000); all of them when unset.
    pub demo_pairs: Option<usize>,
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
            weight_pooling: WeightPooling::Pair,
            average_estimates: false,
            first_estimate_from_d: false,
            schedule: WeightSchedule { warmup_steps: 100_000, interval_steps: 100_000, stop_steps: 1_000_000 },
            two_iwil: TwoIwilConfig::default(),
            trex: TrexConfig::default(),
            drex: DrexConfig::default(),
            demo_pairs: None,
            discriminator: DiscriminatorConfig::default(),
            // The benchmark's shape: 8 envs × 256 steps per update, on both cores, off libtorch.
            ppo: PpoConfig {
                num_envs: 8,
                steps_per_env: 256,
                env_threads: 2,
                fused_cpu_update: true,
                // The paper's evaluation: 3 episodes every 5,000 steps, the last 50 averaged.
                eval_interval_steps: 5_000,
                eval_episodes: 3,
                final_evaluations: 50,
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
    fn the_confidence_method_of_older_configs_and_checkpoints_reads_under_its_new_name() {
        let config: TrainerConfig = serde_saphyr::from_str("method: confidence\n").unwrap();
        assert_eq!(config.method, Method::GivenConfidence);
        let weighting: Weighting = serde_json::from_str(r#"{"kind": "confidence"}"#).unwrap();
        assert_eq!(weighting, Weighting::GivenConfidence);
        let two_iwil: TrainerConfig = serde_saphyr::from_str("method: 2iwil\n").unwrap();
        assert_eq!(
            two_iwil.method.weighting(&two_iwil),
            Some(Weighting::TwoIwil { labelled_fraction: 0.2, iterations: 25_000 })
        );
    }

    #[test]
    fn the_paper_faithful_config_is_the_reference_codes_wgail() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/paper-faithful.yaml");
        let config: TrainerConfig = serde_saphyr::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let trpo: PpoConfig = serde_saphyr::from_str(
            &std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/trpo.yaml")).unwrap(),
        )
        .unwrap();
        assert_eq!((config.method, config.beta, config.normalize_weights), (Method::Wgail, 1.0, false));
        assert_eq!(config.schedule, WeightSchedule::REFERENCE);
        assert_eq!(config.demo_pairs, Some(1000));
        let d = &config.discriminator;
        assert_eq!((d.updates_per_round, d.batch_size, d.gradient_penalty), (1, 5000, 0.0));
        // The learner is configs/trpo.yaml's, with the paper's evaluation and a 5M budget.
        let ppo = PpoConfig {
            total_steps: trpo.total_steps,
            eval_interval_steps: trpo.eval_interval_steps,
            eval_episodes: trpo.eval_episodes,
            final_evaluations: trpo.final_evaluations,
            ..config.ppo.clone()
        };
        assert_eq!(ppo, trpo);
        assert_eq!(
            (config.ppo.total_steps, config.ppo.eval_interval_steps, config.ppo.eval_episodes),
            (5_000_000, 5_000, 3)
        );
        assert_eq!(config.ppo.final_evaluations, 50);
    }

    #[test]
    fn an_unknown_field_is_an_error_that_names_it() {
        let err = serde_saphyr::from_str::<TrainerConfig>("betta: 2\n").unwrap_err();
        assert!(err.to_string().contains("betta"), "{err}");
    }
}
