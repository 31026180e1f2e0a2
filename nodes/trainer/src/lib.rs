//! The trainer node: weighted GAIL (and its baselines) on demonstration bags, against the
//! in-process sim or sim nodes over ROS 2, with every demonstration's weight published on
//! `/wgail/demo_weights`.
//!
//! - [`config`]: the run's settings; [`demos`]: bags in; [`run`]: the ROS-free training run;
//! - [`report`]: its plots; [`node`]: the ROS adapter that publishes weights and status.

pub mod config;
pub mod demos;
pub mod lockstep;
pub mod streaming;
pub mod report;
pub mod run;
pub mod args;
pub mod node;
