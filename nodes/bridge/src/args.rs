//! The bridge node's command line.

use std::path::PathBuf;

use wgail_ros::DdsArgs;

/// Serve a ros2_control robot as the streaming interface: joint states in, a forward
/// controller's commands out, with the bounds, a rate limit, a watchdog and an emergency stop.
#[derive(Debug, Clone, clap::Args)]
pub struct BridgeArgs {
    /// The robot description (YAML; see configs/robots/).
    #[arg(long, value_name = "FILE")]
    pub robot: PathBuf,
    /// Namespace of the streaming interface the bridge serves (env_spec, observation,
    /// step_record, command, reset, status).
    #[arg(long, default_value = "/robot0")]
    pub namespace: String,
    /// Seconds to wait for the robot's first joint states before giving up.
    #[arg(long, default_value_t = 10.0, value_parser = wgail_ros::seconds)]
    pub wait_for_robot: f64,
    /// Seconds to wait for the robot's reset to answer and its joint states to follow.
    #[arg(long, default_value_t = 10.0, value_parser = wgail_ros::seconds)]
    pub reset_timeout: f64,
    #[command(flatten)]
    pub dds: DdsArgs,
}

impl BridgeArgs {
    /// Checks the options, naming the one that is wrong.
    pub fn validate(&self) -> Result<(), String> {
        if !self.namespace.starts_with('/') {
            return Err(format!("--namespace '{}' must be absolute, e.g. /robot0", self.namespace));
        }
        for (flag, seconds) in [("--wait-for-robot", self.wait_for_robot), ("--reset-timeout", self.reset_timeout)] {
            if !(seconds.is_finite() && seconds > 0.0) {
                return Err(format!("{flag} {seconds} must be a positive number of seconds"));
            }
        }
        Ok(())
    }
}
