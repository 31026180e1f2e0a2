//! The operator node's command line.

use std::path::PathBuf;

use wgail_ros::DdsArgs;

use crate::imperfection::{Imperfection, MistakeKind};

/// Drive a streaming sim like an imperfect teleoperator, with a PPO checkpoint's skill.
#[derive(Debug, Clone, clap::Args)]
pub struct OperatorArgs {
    /// The PPO checkpoint directory whose policy is the operator's skill.
    #[arg(long, value_name = "DIR")]
    pub checkpoint: PathBuf,
    /// Namespace of the streaming sim to drive.
    #[arg(long, default_value = "/sim0")]
    pub namespace: String,
    /// Write the commands on this topic instead of <ns>/command: a person's teleoperation device
    /// writing straight to a robot's forward controller, e.g. /effort_controller/commands, while
    /// a robot bridge on <ns> records what the robot was commanded.
    #[arg(long, value_name = "TOPIC")]
    pub command_topic: Option<String>,
    /// The operator's name, on its episode events and in its demo ids (<name>-<8 hex digits>).
    #[arg(long, default_value = "operator")]
    pub operator_name: String,
    /// The operator's quality in [0, 1], sent as each demonstration's confidence; none when left out.
    #[arg(long)]
    pub confidence: Option<f64>,
    #[command(flatten)]
    pub imperfection: ImperfectionArgs,
    /// Demonstrations to give, one after the other.
    #[arg(long, default_value_t = 1)]
    pub demos: usize,
    /// After --demos, go on giving whole demonstrations until they hold at least this many
    /// state-action pairs (for tasks whose episodes end early, such as Hopper's falls).
    #[arg(long, value_name = "PAIRS")]
    pub min_pairs: Option<u64>,
    /// Stop a demonstration after this many steps; by default it runs until the episode ends.
    #[arg(long)]
    pub max_steps: Option<u64>,
    /// Seed of the first demonstration (demonstration k uses seed + k, for the sim's reset and
    /// the operator's noise and mistakes).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Wall seconds without an observation after which a demonstration is aborted.
    #[arg(long, default_value_t = 5.0, value_parser = wgail_ros::seconds)]
    pub stale_timeout: f64,
    /// Wall seconds to wait for the sim's env spec, its reset service and answers to resets.
    #[arg(long, default_value_t = 15.0, value_parser = wgail_ros::seconds)]
    pub discovery_timeout: f64,
    /// Before the first demonstration, wait until something subscribes to the episode events
    /// and step records (a recorder), and the sim's status counts those step-record readers as
    /// matched, so no demonstration goes unrecorded.
    #[arg(long)]
    pub wait_for_recorder: bool,
    #[command(flatten)]
    pub dds: DdsArgs,
}

/// How an operator errs: the imperfection model of the crate's docs, as options.
#[derive(Debug, Clone, clap::Args)]
pub struct ImperfectionArgs {
    /// Send the skill's mean action instead of sampling the skill's own Gaussian (deterministic
    /// demonstrations, on which GAIL stalls).
    #[arg(long)]
    pub mean_action: bool,
    /// Standard deviation of extra Gaussian noise on every action, in action units.
    #[arg(long, default_value_t = 0.0)]
    pub noise_std: f64,
    /// Probability per step that a mistake starts.
    #[arg(long, default_value_t = 0.0)]
    pub mistake_prob: f64,
    /// Steps a mistake lasts.
    #[arg(long, default_value_t = 10)]
    pub mistake_steps: u32,
    /// What a mistake does: a random action in the bounds, the last action held, or either.
    #[arg(long, value_enum, default_value_t = MistakeKind::Random)]
    pub mistake_kind: MistakeKind,
}

impl ImperfectionArgs {
    /// The model these options set (the skill's own spread aside).
    pub fn model(&self) -> Imperfection {
        Imperfection {
            noise_std: self.noise_std,
            mistake_prob: self.mistake_prob,
            mistake_steps: self.mistake_steps,
            mistake_kind: self.mistake_kind,
        }
    }
}

impl OperatorArgs {
    /// Whether to give another demonstration after `given` of them holding `pairs` pairs.
    pub fn wants_another(&self, given: usize, pairs: u64) -> bool {
        given < self.demos || self.min_pairs.is_some_and(|min| pairs < min)
    }

    /// Checks the combination of options, naming the one that is wrong.
    pub fn validate(&self) -> Result<(), String> {
        self.imperfection.model().validate().map_err(|e| format!("--noise-std/--mistake-*: {e}"))?;
        if self.operator_name.is_empty()
            || !self.operator_name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        {
            return Err(format!(
                "--operator-name '{}' must be letters, digits, '_', '-' or '.' (it starts every demo id)",
                self.operator_name
            ));
        }
        if let Some(c) = self.confidence.filter(|c| !(0.0..=1.0).contains(c)) {
            return Err(format!("--confidence {c} must be within [0, 1]"));
        }
        if self.max_steps == Some(0) {
            return Err("--max-steps must be at least 1".into());
        }
        for (flag, seconds) in
            [("--stale-timeout", self.stale_timeout), ("--discovery-timeout", self.discovery_timeout)]
        {
            if !(seconds.is_finite() && seconds > 0.0) {
                return Err(format!("{flag} {seconds} must be a positive number of seconds"));
            }
        }
        if !self.namespace.starts_with('/') {
            return Err(format!("--namespace '{}' must be absolute, e.g. /sim0", self.namespace));
        }
        if let Some(topic) = self.command_topic.as_ref().filter(|t| !t.starts_with('/')) {
            return Err(format!("--command-topic '{topic}' must be absolute, e.g. /effort_controller/commands"));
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
        operator: OperatorArgs,
    }

    fn parse(args: &[&str]) -> OperatorArgs {
        Cli::try_parse_from([&["wgail-operator", "--checkpoint", "ckpt"], args].concat()).unwrap().operator
    }

    #[test]
    fn defaults_are_a_perfect_operator_on_sim0() {
        let args = parse(&[]);
        assert_eq!(
            (args.namespace.as_str(), args.demos, args.min_pairs, args.max_steps, args.confidence),
            ("/sim0", 1, None, None, None)
        );
        assert_eq!(args.imperfection.model(), Imperfection { mistake_steps: 10, ..Imperfection::NONE });
        args.validate().unwrap();
    }

    #[test]
    fn bad_options_are_named() {
        let err = |args: &[&str]| parse(args).validate().unwrap_err();
        assert!(err(&["--confidence", "1.5"]).starts_with("--confidence 1.5"));
        assert!(err(&["--operator-name", "a b"]).starts_with("--operator-name 'a b'"));
        assert!(err(&["--noise-std=-1"]).contains("noise std -1"));
        assert!(err(&["--mistake-prob", "0.1", "--mistake-steps", "0"]).contains("at least one step"));
        assert!(err(&["--max-steps", "0"]).starts_with("--max-steps"));
        assert!(err(&["--stale-timeout", "0"]).starts_with("--stale-timeout 0"));
        assert!(err(&["--namespace", "sim0"]).contains("must be absolute"));
    }

    #[test]
    fn demonstrations_go_on_past_the_count_until_they_hold_the_pairs() {
        let counted = parse(&["--demos", "2"]);
        assert_eq!((counted.wants_another(1, 0), counted.wants_another(2, 0)), (true, false));
        let sized = parse(&["--demos", "2", "--min-pairs", "300"]);
        assert!(sized.wants_another(1, 500), "at least --demos of them");
        assert!(sized.wants_another(2, 299) && sized.wants_another(7, 299));
        assert!(!sized.wants_another(2, 300));
    }
}
