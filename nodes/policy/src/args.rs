//! The policy node's command line.

use std::path::PathBuf;

use wgail_ros::DdsArgs;

/// Drive a streaming sim, or a robot bridge that serves the same interface, with a trained
/// policy's mean action; evaluate it from the step records.
#[derive(Debug, Clone, clap::Args)]
pub struct PolicyArgs {
    /// A checkpoint directory, or a run directory (a trainer's or PPO's) whose latest
    /// checkpoint is used.
    #[arg(long, value_name = "PATH")]
    pub checkpoint: PathBuf,
    /// Namespace of the streaming sim or robot bridge to drive.
    #[arg(long, default_value = "/sim0")]
    pub namespace: String,
    /// Episodes to run, each started with a reset of its own seed; then the node exits. With 0
    /// it never resets: it drives whatever episodes come until it is shut down (a robot).
    #[arg(long, default_value_t = 0)]
    pub episodes: usize,
    /// Reset seed of the first episode (episode k uses seed + k); by default the project's
    /// evaluation seeds, as the trainer's own evaluations use.
    #[arg(long, default_value_t = wgail_rl::eval::EVAL_SEED_BASE)]
    pub seed: u64,
    /// Cut an episode after this many steps (with --episodes); by default it runs to its end.
    #[arg(long)]
    pub max_steps: Option<u64>,
    /// Wall seconds without an observation after which the node stops commanding (and, with
    /// --episodes, gives the episode up).
    #[arg(long, default_value_t = 1.0, value_parser = wgail_ros::seconds)]
    pub stale_timeout: f64,
    /// Wall seconds to wait for the sim's env spec, its reset service and answers to resets.
    #[arg(long, default_value_t = 15.0, value_parser = wgail_ros::seconds)]
    pub discovery_timeout: f64,
    /// Write the evaluation (every episode's return, final x, late steps; the counters) here as JSON.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub dds: DdsArgs,
}

impl PolicyArgs {
    /// Checks the combination of options, naming the one that is wrong.
    pub fn validate(&self) -> Result<(), String> {
        for (flag, seconds) in
            [("--stale-timeout", self.stale_timeout), ("--discovery-timeout", self.discovery_timeout)]
        {
            if !(seconds.is_finite() && seconds > 0.0) {
                return Err(format!("{flag} {seconds} must be a positive number of seconds"));
            }
        }
        match self.max_steps {
            Some(0) => return Err("--max-steps must be at least 1".into()),
            Some(_) if self.episodes == 0 => {
                return Err("--max-steps cuts the node's own episodes: give --episodes too".into())
            }
            _ => {}
        }
        if !self.namespace.starts_with('/') {
            return Err(format!("--namespace '{}' must be absolute, e.g. /sim0", self.namespace));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        policy: PolicyArgs,
    }

    fn parse(args: &[&str]) -> PolicyArgs {
        Cli::try_parse_from([&["wgail-policy", "--checkpoint", "run"], args].concat()).unwrap().policy
    }

    #[test]
    fn defaults_drive_sim0_without_resetting() {
        let args = parse(&[]);
        assert_eq!((args.namespace.as_str(), args.episodes, args.seed), ("/sim0", 0, 1_000_000));
        args.validate().unwrap();
    }

    #[test]
    fn bad_options_are_named() {
        let err = |args: &[&str]| parse(args).validate().unwrap_err();
        assert!(err(&["--stale-timeout", "0"]).starts_with("--stale-timeout 0"));
        assert!(err(&["--episodes", "2", "--max-steps", "0"]).starts_with("--max-steps must be at least 1"));
        assert!(err(&["--max-steps", "10"]).contains("give --episodes too"));
        assert!(err(&["--namespace", "sim0"]).contains("must be absolute"));
    }
}
