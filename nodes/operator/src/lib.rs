//! The operator node: a scripted, imperfect teleoperator. It drives a streaming sim (see
//! `msgs/README.md`, "Streaming mode, command by command") with the policy of a PPO
//! checkpoint, its *skill*, and errs the way the imperfection model below says.
//!
//! **One demonstration.** The operator calls `<ns>/reset` with the demonstration's seed and a
//! fresh demo id `<operator>-<8 hex digits>`, publishes an `EpisodeEvent` START (its name, its
//! confidence when it has one, and `seed N` as the note), then answers every `<ns>/observation`
//! of that episode with one `Float64MultiArray` on `<ns>/command`. It ends with END when a step
//! record says the episode terminated or was truncated, or when the observation of step
//! `--max-steps` comes: then it resets the sim at once (into the next demonstration, or into an
//! unnamed episode after the last), because a streaming sim steps on whatever comes in. It ends
//! with ABORT and a note when observations stop for `--stale-timeout` or it is shut down.
//!
//! **Keeping up.** It acts on the newest observation as it arrives; older waiting ones are
//! moot, since the sim has stepped past them. The step records tell what the sim applied, so
//! the summary counts every step that applied something else than the operator's answer to
//! that step's observation (`late_steps`, as `wgail_streaming::LateSteps` judges them).
//!
//! **The imperfection model** ([`imperfection`]), applied to the skill's intended action (the
//! policy's mean action for the observation):
//! - *the skill's own spread*: by default the operator samples the skill's Gaussian, adding
//!   the policy's learned standard deviation times a standard normal per dimension and step, as
//!   the policy acted in training (`--mean-action` sends the mean instead; GAIL stalls on such
//!   deterministic demonstrations, because the discriminator can tell the agent by its action
//!   noise alone);
//! - *noise*: extra Gaussian noise, with standard deviation `--noise-std` in action units,
//!   independent per dimension and step;
//! - *mistakes*: at each step outside a mistake, one starts with probability `--mistake-prob`
//!   and lasts `--mistake-steps` steps, the first included. A `random` mistake sends one action
//!   drawn uniformly within the bounds for all its steps (a wrong push); a `hold` mistake keeps
//!   sending the action of the step before it (a frozen hand); `either` flips a fair coin per
//!   mistake. No noise is added during a mistake;
//! - every action is clipped to the sim's action bounds.
//!
//! Each demonstration has its own seed (`--seed` plus its index), which seeds both the sim's
//! reset and the model's ChaCha8 generator (on a stream of its own, so the action noise is
//! independent of the initial state's). The model takes every step in order, with that step's
//! observation, also for observations it did not answer because a newer one had come, so a
//! demonstration whose observations all arrived is reproduced exactly from its seed, the
//! checkpoint and these settings.
//!
//! **Bad input** never crashes or stalls it: an observation of the wrong length, with a value
//! that is not finite, or undecodable is counted, skipped and logged at most once a second. A
//! checkpoint for another task, or of other dimensions or bounds than the sim's env spec, is
//! refused before anything is sent.

pub mod args;
pub mod demo;
pub mod imperfection;
mod node;

pub use args::{ImperfectionArgs, OperatorArgs};
pub use demo::{DemoOutcome, DemoSummary, OperatorSummary};
pub use imperfection::{ImperfectOperator, Imperfection, MistakeKind, OperatorAction};
pub use node::{run, run_with_progress, Progress};
