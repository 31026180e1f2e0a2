//! The policy node: a trained policy in command of a streaming sim, or of a robot bridge that
//! serves the same interface (`msgs/README.md`, "Streaming mode"): each `<ns>/observation` in,
//! one `Float64MultiArray` on `<ns>/command` out, at the control rate the sim sets.
//!
//! **Safety.** It refuses to start when the checkpoint's task, observation or action
//! dimensions, or action bounds differ from the env spec the sim publishes. Every command is
//! the policy's mean action clipped to the spec's bounds (clipped commands are counted). When no
//! observation comes for `--stale-timeout` seconds it stops commanding and says so; it
//! commands again, and says so, when observations resume. Bad observations (undecodable, of
//! the wrong length, not finite) are counted, skipped and logged at most once a second.
//!
//! **Evaluation.** With `--episodes N` it resets the sim into N episodes of its own seeds (the
//! project's evaluation seeds by default) and drives each to its end; without, it follows the
//! episodes the sim or robot runs until it is shut down. Either way the step records give each
//! episode's return, final x and late steps (commands that came after the sim had stepped).

pub mod args;
pub mod evaluation;
pub mod guard;
mod node;

pub use args::PolicyArgs;
pub use evaluation::{EpisodeEnd, EpisodeResult, Evaluation};
pub use node::{run, write_evaluation};
