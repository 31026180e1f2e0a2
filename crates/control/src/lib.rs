//! The environment side of the streaming interface (`msgs/README.md`, "Streaming mode"), with
//! no ROS in it: what a streaming sim and a robot bridge both do with the commands they are sent,
//! and the core of the robot bridge.
//!
//! - [`command`]: commands rejected, clipped, held and timed out, and step 0's wait;
//! - [`description`]: a robot described in YAML (`configs/robots/`);
//! - [`joints`]: joint states matched to the description by name, and the observation made of
//!   them;
//! - [`sensors`]: observation parts from an odometry or IMU topic;
//! - [`safety`]: the bridge's bounds, rate limit, watchdog and emergency stop;
//! - [`bridge`]: the bridge's control loop, which pairs observations with the commands in effect
//!   exactly as a streaming sim pairs them;
//! - [`check`]: what a robot's joint states show against its description (`wgail doctor --bridge`).
//! - [`teleop`]: a gamepad's buttons and axes as a person's marks and action.

pub mod bridge;
pub mod check;
pub mod command;
pub mod description;
pub mod joints;
pub mod safety;
pub mod sensors;
pub mod teleop;

pub use command::{ActionBounds, CommandHold, EpisodeCommands, Rejection, WallNanos};
