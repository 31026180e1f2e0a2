//! The sim node: one MuJoCo environment (from `wgail-envs`) served over ROS 2, in one of two
//! modes set at launch.
//!
//! - **Streaming**, like a robot: it steps at the task's control period (scaled by a real-time
//!   factor), takes `Float64MultiArray` commands, and publishes the observation, a step record,
//!   joint states and `/clock` every step. An ended episode waits for `<ns>/reset`.
//! - **Lockstep**, for trainers: it steps only on `<ns>/step` requests, many copies per request.
//! - **ros2_control**, a robot stand-in ([`stand_in`]): joint states and a forward controller's
//!   commands only, for a robot bridge to serve.
//!
//! Every step, in both modes, goes out as a `StepRecord`: the source of truth for (s, a) pairs.
//! Bad input is rejected or clipped by the rules in `wgail_control::command`, counted on `<ns>/status`, and
//! logged at most once a second. `msgs/README.md` documents the interface.

pub mod args;
pub mod copy;
pub mod lockstep;
mod node;
pub mod stand_in;
pub mod streaming;

pub use args::{Mode, SimArgs};
pub use node::{env_spec_message, run};
