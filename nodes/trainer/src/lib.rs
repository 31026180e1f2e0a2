//! The trainer node: weighted GAIL (and its baselines) on demonstration bags, against the
//! in-process sim or sim nodes over ROS 2, with every demonstration's weight published on
//! `/wgail/demo_weights`. The run itself is `wgail_experiment`'s; this crate adapts it to ROS 2.
//!
//! - [`args`]: the command line; [`node`]: publishes the run's weights and status;
//! - [`lockstep`] and [`streaming`]: rollouts on sim nodes (or robot bridges) over ROS 2.

pub mod args;
pub mod lockstep;
pub mod node;
mod sims;
pub mod streaming;
