//! The client side of the streaming interface (`msgs/README.md`, "Streaming mode"): what the
//! policy node, the operator node and the trainer's streaming rollouts need to drive a
//! streaming sim, or a robot bridge that serves the same names.
//!
//! - [`StreamingClient`]: a node's subscriptions, command publisher and reset client on one
//!   namespace, and the screening of observations as they come off the wire;
//! - [`wait_for_sim_to_match_readers`]: a recorder's step-record reader matched by the sim, as
//!   its status counts them, before a demonstration starts;
//! - [`LateSteps`]: which steps applied something else than the driver's answer;
//! - [`MarkClient`]: a person's START, END and ABORT on a recorder's `<ns>/mark_demo`.

mod client;
mod late;
mod marks;

pub use client::{observation_problem, screen_sample, wait_for_sim_to_match_readers, ClientError, StreamingClient};
pub use late::LateSteps;
pub use marks::{mark_demo, MarkClient};
