//! The sim node's command line.

use wgail_envs::Task;
use wgail_ros::DdsArgs;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Step at the control rate like a robot: commands in, observations and step records out.
    Streaming,
    /// Step only on `<ns>/step` requests, as fast as asked, deterministically.
    Lockstep,
    /// A ros2_control robot stand-in: joint states out, a forward controller's effort commands
    /// in, a `std_srvs/Trigger` reset, and none of wgail's own messages.
    Ros2Control,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Streaming => "streaming",
            Mode::Lockstep => "lockstep",
            Mode::Ros2Control => "ros2_control",
        }
    }
}

/// Serve one MuJoCo environment over ROS 2.
#[derive(Debug, Clone, clap::Args)]
pub struct SimArgs {
    /// The task, by its Gymnasium id.
    #[arg(long, default_value = "HalfCheetah-v5")]
    pub task: Task,
    #[arg(long, value_enum, default_value_t = Mode::Streaming)]
    pub mode: Mode,
    /// Namespace of the sim's topics and services; one per operator in streaming mode.
    #[arg(long, default_value = "/sim0")]
    pub namespace: String,
    /// Environment copies (lockstep mode; streaming serves one).
    #[arg(long, default_value_t = 1)]
    pub num_envs: u32,
    /// Threads stepping a lockstep request's copies in parallel (default: one per core, and no
    /// more than the copies).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Sim time per wall-clock time in streaming mode: 1 is real time, 10 ten times faster.
    #[arg(long, default_value_t = 1.0)]
    pub real_time_factor: f64,
    /// Sim seconds a command is held before the zero action applies (streaming mode).
    #[arg(long, default_value_t = 0.5)]
    pub command_timeout: f64,
    /// The forward controller whose `<ns>/<controller>/commands` topic takes efforts
    /// (ros2-control mode).
    #[arg(long, default_value = "effort_controller")]
    pub controller: String,
    /// Start the next episode by itself when one ends, instead of waiting for `<ns>/reset`.
    #[arg(long)]
    pub auto_reset: bool,
    /// Seed of the first episode's reset noise (copy i gets seed + i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub dds: DdsArgs,
}

impl SimArgs {
    /// Checks the combination of options, naming the one that is wrong.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.real_time_factor.is_finite() && self.real_time_factor > 0.0) {
            return Err(format!("--real-time-factor {} must be a positive number", self.real_time_factor));
        }
        if !(self.command_timeout.is_finite() && self.command_timeout >= 0.0) {
            return Err(format!("--command-timeout {} must be zero or more seconds", self.command_timeout));
        }
        if self.num_envs == 0 {
            return Err("--num-envs must be at least 1".into());
        }
        if self.threads == Some(0) {
            return Err("--threads must be at least 1".into());
        }
        if self.mode != Mode::Lockstep && self.num_envs != 1 {
            return Err(format!(
                "--num-envs {}: {} mode serves one copy (use one namespace per operator)",
                self.num_envs,
                self.mode.as_str()
            ));
        }
        if !self.namespace.starts_with('/') {
            return Err(format!("--namespace '{}' must be absolute, e.g. /sim0", self.namespace));
        }
        Ok(())
    }
}
