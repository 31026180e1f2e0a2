//! The trainer's command line (`wgail train` and `wgail-trainer`).

use std::path::PathBuf;

use wgail_ros::DdsArgs;

use crate::config::{Method, TrainerConfig};

#[derive(Debug, Clone, clap::Args)]
pub struct TrainerArgs {
    /// Demonstration bags (directories or .mcap files), as the recorder wrote them.
    #[arg(long = "bag", value_name = "BAG", required = true, num_args = 1..)]
    pub bags: Vec<PathBuf>,
    /// The run directory: checkpoints, weights, metrics, report.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run of this checkpoint (or of a run directory's latest one) on the same bags.
    #[arg(long, conflicts_with_all = ["out", "config"])]
    pub resume: Option<PathBuf>,
    /// A YAML trainer config (fields of `TrainerConfig`, see configs/); flags below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// Eq. 19's β.
    #[arg(long)]
    pub beta: Option<f64>,
    /// Env steps of training.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Seed of the run: networks, action noise, minibatches and the discriminator's batches.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Roll out on this lockstep sim node (its namespace) over ROS 2 instead of in process;
    /// repeat for several nodes, whose copies then step together. The PPO env count becomes
    /// their total number of copies.
    #[arg(long = "sim", value_name = "NAMESPACE")]
    pub sims: Vec<String>,
    /// Seconds to wait for each sim node's env spec and services.
    #[arg(long, default_value_t = 30.0)]
    pub discovery_timeout: f64,
    /// Seconds between periodic publications of /wgail/demo_weights.
    #[arg(long)]
    pub publish_period: Option<f64>,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub dds: DdsArgs,
}

impl TrainerArgs {
    /// The config file (or the defaults) with the flags applied.
    pub fn trainer_config(&self) -> anyhow::Result<TrainerConfig> {
        use anyhow::Context as _;
        let mut config = match &self.config {
            Some(path) => {
                let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
                serde_saphyr::from_str(&text).with_context(|| format!("{}: not a valid trainer config", path.display()))?
            }
            None => TrainerConfig::default(),
        };
        if let Some(method) = self.method {
            config.method = method;
        }
        if let Some(beta) = self.beta {
            config.beta = beta;
        }
        if let Some(steps) = self.steps {
            config.ppo.total_steps = steps;
        }
        if let Some(seed) = self.seed {
            config.ppo.seed = seed;
        }
        if let Some(period) = self.publish_period {
            config.publish_period_s = period;
        }
        Ok(config)
    }
}
