//! The trainer's command line (`wgail train` and `wgail-trainer`).

use std::path::PathBuf;

use wgail_envs::Task;
use wgail_ros::DdsArgs;

use wgail_experiment::config::{Method, TrainerConfig};
use wgail_experiment::layout::read_yaml;

#[derive(Debug, Clone, clap::Args)]
pub struct TrainerArgs {
    /// Demonstration bags (directories or .mcap files), as the recorder wrote them.
    #[arg(long = "bag", value_name = "BAG", required = true, num_args = 1..)]
    pub bags: Vec<PathBuf>,
    /// The run directory: checkpoints, weights, metrics, report.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run of this checkpoint (or of a run directory's latest one) on the same bags,
    /// with its own settings; --steps may raise its budget.
    #[arg(long, conflicts_with_all = ["out", "config", "task", "method", "beta", "labelled_fraction", "seed", "publish_period", "overrides"])]
    pub resume: Option<PathBuf>,
    /// A YAML trainer config (fields of `TrainerConfig`, see configs/); flags below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Gymnasium id of the task to train on, e.g. Hopper-v5; by default the one the bags were
    /// recorded on (their env spec).
    #[arg(long)]
    pub task: Option<Task>,
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// Eq. 19's β.
    #[arg(long)]
    pub beta: Option<f64>,
    /// 2IWIL's share of pairs whose confidence is given (0 to 1; the config's default is 0.2).
    #[arg(long, value_parser = labelled_fraction)]
    pub labelled_fraction: Option<f64>,
    /// Env steps of training (with --resume: the resumed run's new budget).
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
    /// The --sim namespaces are streaming sims or robot bridges, one copy each, stepping at
    /// their own control rate, instead of lockstep sims stepping on request.
    #[arg(long, requires = "sims")]
    pub streaming: bool,
    /// Seconds to wait for each sim node's env spec and services.
    #[arg(long, default_value_t = 30.0, value_parser = wgail_ros::seconds)]
    pub discovery_timeout: f64,
    /// Seconds a lockstep sim may take to answer a step or reset; after that (its host gone, or
    /// its link down) training stops with a checkpoint of its last complete iteration.
    #[arg(long, default_value_t = crate::lockstep::DEFAULT_REPLY_TIMEOUT.as_secs_f64(), value_parser = wgail_ros::seconds)]
    pub reply_timeout: f64,
    /// Seconds between periodic publications of /wgail/demo_weights.
    #[arg(long)]
    pub publish_period: Option<f64>,
    /// Set one config field, by its path in the config file (repeatable), after --config and
    /// before the flags above: `--set schedule.warmup_steps=40960 --set ppo.num_envs=4`.
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub overrides: Vec<String>,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub dds: DdsArgs,
}

impl TrainerArgs {
    /// The config file (or the defaults) with the flags applied.
    pub fn trainer_config(&self) -> anyhow::Result<TrainerConfig> {
        let mut config = match &self.config {
            Some(path) => read_yaml(path, "a valid trainer config")?,
            None => TrainerConfig::default(),
        };
        for assignment in &self.overrides {
            config = with_field_set(&config, assignment)?;
        }
        if let Some(task) = self.task {
            config.ppo.task = task;
        }
        if let Some(method) = self.method {
            config.method = method;
        }
        if let Some(beta) = self.beta {
            config.beta = beta;
        }
        if let Some(fraction) = self.labelled_fraction {
            config.two_iwil.labelled_fraction = fraction;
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

    /// Whether the user chose the task: `--task`, `--set ppo.task=…` or `ppo.task` in the
    /// config file. Otherwise the bags' own task is used.
    pub fn names_task(&self) -> anyhow::Result<bool> {
        if self.task.is_some()
            || self.overrides.iter().any(|a| a.split_once('=').is_some_and(|(path, _)| path == "ppo.task"))
        {
            return Ok(true);
        }
        let Some(path) = &self.config else { return Ok(false) };
        let tree: serde_json::Value = read_yaml(path, "a valid trainer config")?;
        Ok(tree.pointer("/ppo/task").is_some())
    }
}

/// `config` with one field set from `path.to.field=VALUE` (VALUE as YAML); an unknown field is
/// an error that lists the fields there are.
fn with_field_set(config: &TrainerConfig, assignment: &str) -> anyhow::Result<TrainerConfig> {
    use anyhow::{anyhow, Context as _};
    let (path, value) =
        assignment.split_once('=').ok_or_else(|| anyhow!("--set {assignment}: expected FIELD=VALUE"))?;
    let value: serde_json::Value =
        serde_saphyr::from_str(value).with_context(|| format!("--set {assignment}: the value is not YAML"))?;
    let mut tree = serde_json::to_value(config)?;
    let mut slot = &mut tree;
    for field in path.split('.') {
        let fields = slot
            .as_object_mut()
            .ok_or_else(|| anyhow!("--set {assignment}: {path} goes below a value that has no fields"))?;
        let known = fields.keys().cloned().collect::<Vec<_>>().join(", ");
        slot = fields
            .get_mut(field)
            .ok_or_else(|| anyhow!("--set {assignment}: no field '{field}' (there are: {known})"))?;
    }
    *slot = value;
    serde_json::from_value(tree).with_context(|| format!("--set {assignment}: not a valid value for {path}"))
}

/// A share between 0 (exclusive) and 1 (inclusive).
fn labelled_fraction(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(value) if value > 0.0 && value <= 1.0 => Ok(value),
        _ => Err(format!("{text:?} is not a share of the pairs (a number above 0, at most 1)")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        trainer: TrainerArgs,
    }

    fn config(args: &[&str]) -> anyhow::Result<TrainerConfig> {
        Cli::try_parse_from([&["wgail-trainer", "--bag", "b"], args].concat()).unwrap().trainer.trainer_config()
    }

    #[test]
    fn the_task_counts_as_named_by_flag_by_set_or_by_the_config_file() {
        let names = |args: &[&str]| {
            Cli::try_parse_from([&["wgail-trainer", "--bag", "b"], args].concat())
                .unwrap()
                .trainer
                .names_task()
                .unwrap()
        };
        assert!(!names(&[]));
        assert!(!names(&["--set", "ppo.seed=3"]));
        assert!(names(&["--task", "Hopper-v5"]));
        assert!(names(&["--set", "ppo.task=Hopper-v5"]));
        let dir = tempfile::tempdir().unwrap();
        let (with, without) = (dir.path().join("with.yaml"), dir.path().join("without.yaml"));
        std::fs::write(&with, "ppo:\n  task: Hopper-v5\n").unwrap();
        std::fs::write(&without, "ppo:\n  seed: 2\n").unwrap();
        assert!(names(&["--config", with.to_str().unwrap()]));
        assert!(!names(&["--config", without.to_str().unwrap()]));
        assert_eq!(config(&["--task", "Hopper-v5"]).unwrap().ppo.task, Task::Hopper);
    }

    #[test]
    fn a_resumed_run_keeps_its_settings_so_flags_that_would_change_them_are_refused() {
        let parse =
            |args: &[&str]| Cli::try_parse_from([&["wgail-trainer", "--bag", "b", "--resume", "run"], args].concat());
        for flags in [
            &["--task", "Hopper-v5"][..],
            &["--method", "gail"],
            &["--beta", "2"],
            &["--seed", "3"],
            &["--set", "beta=2"],
            &["--publish-period", "1"],
            &["--out", "o"],
        ] {
            let err = parse(flags).err().unwrap_or_else(|| panic!("--resume took {flags:?}")).to_string();
            assert!(err.contains("cannot be used with") && err.contains(flags[0]), "{err}");
        }
        let resumed = parse(&["--steps", "2000000", "--quiet"]).unwrap().trainer;
        assert_eq!(resumed.steps, Some(2_000_000));
    }

    #[test]
    fn set_changes_one_field_by_its_path_and_flags_win() {
        let c = config(&[
            "--set",
            "schedule.warmup_steps=40960",
            "--set",
            "ppo.hidden=[32, 32]",
            "--set",
            "method=gail",
            "--method",
            "bc",
        ])
        .unwrap();
        assert_eq!((c.schedule.warmup_steps, c.ppo.hidden.as_slice(), c.method), (40960, &[32, 32][..], Method::Bc));
    }

    #[test]
    fn set_names_what_is_wrong() {
        let err = |args: &[&str]| format!("{:#}", config(args).unwrap_err());
        assert!(
            err(&["--set", "schedule.warmup=1"]).contains("no field 'warmup' (there are: "),
            "{}",
            err(&["--set", "schedule.warmup=1"])
        );
        assert!(err(&["--set", "beta"]).contains("expected FIELD=VALUE"));
        assert!(err(&["--set", "beta.x=1"]).contains("goes below a value that has no fields"));
        assert!(err(&["--set", "ppo.num_envs=-3"]).contains("not a valid value for ppo.num_envs"));
    }
}
