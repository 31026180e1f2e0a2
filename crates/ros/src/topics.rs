//! Topic and service names. Per-environment names live under the sim's namespace.

/// Every demonstration's learned weight (`wgail_msgs/msg/DemoWeights`).
pub const DEMO_WEIGHTS: &str = "/wgail/demo_weights";
/// The recorder's counters (`wgail_msgs/msg/RecorderStatus`).
pub const RECORDER_STATUS: &str = "/wgail/recorder_status";
/// The trainer's progress, once per iteration.
pub const TRAINER_STATUS: &str = "/wgail/trainer_status";
/// Sim time (`rosgraph_msgs/msg/Clock`).
pub const CLOCK: &str = "/clock";

/// The name of `leaf` under a sim namespace: `under("/sim0", "env_spec")` is `/sim0/env_spec`.
pub fn under(namespace: &str, leaf: &str) -> String {
    let namespace = namespace.trim_end_matches('/');
    if namespace.is_empty() {
        format!("/{leaf}")
    } else if namespace.starts_with('/') {
        format!("{namespace}/{leaf}")
    } else {
        format!("/{namespace}/{leaf}")
    }
}

/// The leaves of a sim namespace, as `msgs/README.md` documents them.
pub mod sim {
    pub const ENV_SPEC: &str = "env_spec";
    pub const OBSERVATION: &str = "observation";
    pub const STEP_RECORD: &str = "step_record";
    pub const COMMAND: &str = "command";
    pub const EPISODE_EVENTS: &str = "episode_events";
    pub const JOINT_STATES: &str = "joint_states";
    pub const STATUS: &str = "status";
    pub const RESET: &str = "reset";
    /// A person's start, end and abort of a demonstration, served by the recorder.
    pub const MARK_DEMO: &str = "mark_demo";
    pub const STEP: &str = "step";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_under_a_namespace_are_absolute() {
        assert_eq!(under("/sim0", sim::ENV_SPEC), "/sim0/env_spec");
        assert_eq!(under("sim0/", sim::STEP_RECORD), "/sim0/step_record");
        assert_eq!(under("", sim::COMMAND), "/command");
        assert_eq!(under("/", sim::COMMAND), "/command");
    }
}
