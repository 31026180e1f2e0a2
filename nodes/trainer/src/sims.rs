//! What the rollouts on sims over ROS 2 share, lockstep or streaming: the check that a sim
//! serves the task being trained, and errors that name the sim.

use wgail_envs::{EnvSpec, Task};
use wgail_msgs::EnvSpec as EnvSpecMessage;
use wgail_rl::vector_env::StepError;

/// A step's failure on the sim under `namespace`.
pub(crate) fn remote(namespace: &str, what: impl std::fmt::Display) -> StepError {
    StepError::Remote(format!("sim {namespace}: {what}"))
}

/// Refuses the sim under `namespace` unless it serves `task` (whose local spec is `local`) in
/// `mode`, with the task's dimensions and action bounds: the policy learns within the task's
/// bounds, and a sim or bridge clipping to others would apply something else than its commands.
pub(crate) fn check_spec(
    namespace: &str,
    spec: &EnvSpecMessage,
    task: Task,
    mode: &str,
    local: &EnvSpec,
) -> anyhow::Result<()> {
    use anyhow::bail;
    if spec.task != task.id() || spec.mode != mode {
        bail!("sim {namespace} runs {} in {} mode; the rollouts need {task} in {mode} mode", spec.task, spec.mode);
    }
    let (observations, actions) = (spec.observation_names.len(), spec.action_names.len());
    if observations != local.observation_dim() || actions != local.action_dim() {
        let (od, ad) = (local.observation_dim(), local.action_dim());
        bail!("sim {namespace}: {observations}-dim observations and {actions}-dim actions, {task} has {od} and {ad}");
    }
    if spec.action_low != local.action_low || spec.action_high != local.action_high {
        bail!(
            "sim {namespace}: action bounds {:?} to {:?}, {task} has {:?} to {:?}",
            spec.action_low,
            spec.action_high,
            local.action_low,
            local.action_high
        );
    }
    Ok(())
}

/// The actions of one step over ROS 2 must be one action per copy, or the remote end would be
/// sent a malformed request.
pub(crate) fn check_action_count(actions: &[f64], copies: usize, spec: &EnvSpec) -> Result<(), StepError> {
    if actions.len() == copies * spec.action_dim() {
        return Ok(());
    }
    Err(StepError::Remote(format!("{} action values for {copies} copies of {}", actions.len(), spec.task)))
}
