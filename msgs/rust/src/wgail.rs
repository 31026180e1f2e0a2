//! The `wgail_msgs` interfaces. Definitions: `msgs/msg/` and `msgs/srv/`; the topics and
//! services that carry them: `msgs/README.md`.

use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;
use crate::{ros_message, ros_service};

/// `wgail_msgs/msg/DemoWeight`: one demonstration's weights, summarised over its pairs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DemoWeight {
    pub demo_id: String,
    pub operator_name: String,
    pub steps: u32,
    pub mean_weight: f64,
    pub min_weight: f64,
    pub max_weight: f64,
}
ros_message!(DemoWeight, "wgail_msgs", "DemoWeight");

/// `wgail_msgs/msg/DemoWeights`: every demonstration's learned weight, on `/wgail/demo_weights`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DemoWeights {
    pub header: Header,
    pub iteration: u64,
    pub env_steps: u64,
    pub beta: f64,
    pub demos: Vec<DemoWeight>,
}
ros_message!(DemoWeights, "wgail_msgs", "DemoWeights");

/// `wgail_msgs/msg/EnvSpec`: what an environment offers.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    pub header: Header,
    pub task: String,
    pub mode: String,
    pub num_envs: u32,
    pub observation_names: Vec<String>,
    pub action_names: Vec<String>,
    pub action_low: Vec<f64>,
    pub action_high: Vec<f64>,
    pub reward_term_names: Vec<String>,
    pub control_period_s: f64,
    pub max_episode_steps: u32,
}
ros_message!(EnvSpec, "wgail_msgs", "EnvSpec");

/// `wgail_msgs/msg/Observation`: the observation an environment copy is in now.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    pub header: Header,
    pub env_index: u32,
    pub demo_id: String,
    pub step: u64,
    pub values: Vec<f64>,
    pub terminal: bool,
}
ros_message!(Observation, "wgail_msgs", "Observation");

/// `wgail_msgs/msg/StepRecord`: one control step, the source of truth for (s, a) pairs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    pub header: Header,
    pub env_index: u32,
    pub demo_id: String,
    pub step: u64,
    pub observation: Vec<f64>,
    pub action_commanded: Vec<f64>,
    pub action_applied: Vec<f64>,
    pub reward: f64,
    pub reward_terms: Vec<f64>,
    pub x_position: f64,
    pub terminated: bool,
    pub truncated: bool,
}
ros_message!(StepRecord, "wgail_msgs", "StepRecord");

/// `wgail_msgs/msg/RecorderStatus`: the recorder's counters, drops included.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecorderStatus {
    pub header: Header,
    pub bag: String,
    pub topics: u32,
    pub messages_received: u64,
    pub messages_written: u64,
    pub messages_dropped: u64,
}
ros_message!(RecorderStatus, "wgail_msgs", "RecorderStatus");

/// `wgail_msgs/msg/SimStatus`: a sim node's counters, bad input included.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SimStatus {
    pub header: Header,
    pub mode: String,
    pub steps: u64,
    pub episodes: u64,
    pub commands_received: u64,
    pub commands_rejected: u64,
    pub commands_clipped: u64,
    pub command_timeouts: u64,
    pub commands_late: u64,
    pub requests_rejected: u64,
    pub real_time_factor: f64,
    pub step_record_readers: u32,
    pub joint_states_rejected: u64,
    pub commands_rate_limited: u64,
    pub watchdog_trips: u64,
    pub emergency_stops: u64,
    pub emergency_stop_latched: bool,
}
ros_message!(SimStatus, "wgail_msgs", "SimStatus");

/// `wgail_msgs/msg/TrainerStatus`: a trainer's progress, once per iteration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainerStatus {
    pub header: Header,
    pub run: String,
    pub method: String,
    pub iteration: u64,
    pub env_steps: u64,
    pub total_steps: u64,
    pub steps_per_second: f64,
    pub disc_agent_accuracy: f64,
    pub disc_demo_accuracy: f64,
    pub weight_estimations: u64,
    pub mean_episode_return: f64,
    pub mean_episode_final_x: f64,
    pub eval_return: f64,
    pub eval_final_x: f64,
    pub rollout_s: f64,
    pub policy_update_s: f64,
    pub discriminator_s: f64,
    pub reward_s: f64,
    pub weight_estimation_s: f64,
    pub evaluation_s: f64,
    pub checkpoint_s: f64,
}
ros_message!(TrainerStatus, "wgail_msgs", "TrainerStatus");

/// `wgail_msgs/msg/EpisodeEvent`: the start, end or abort of a demonstration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeEvent {
    pub header: Header,
    pub kind: u8,
    pub demo_id: String,
    pub operator_name: String,
    pub has_confidence: bool,
    pub confidence: f64,
    pub note: String,
}
ros_message!(EpisodeEvent, "wgail_msgs", "EpisodeEvent");

impl EpisodeEvent {
    pub const START: u8 = 0;
    pub const END: u8 = 1;
    pub const ABORT: u8 = 2;

    /// The confidence, when the event carries one.
    pub fn confidence(&self) -> Option<f64> {
        self.has_confidence.then_some(self.confidence)
    }
}

/// `wgail_msgs/srv/Reset` request.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ResetRequest {
    pub env_indices: Vec<u32>,
    pub seeds: Vec<u64>,
    pub demo_ids: Vec<String>,
}

impl ResetRequest {
    pub const PROBE: u32 = u32::MAX;

    /// A request that only asks whether the service answers.
    pub fn probe() -> Self {
        ResetRequest { env_indices: vec![Self::PROBE], ..Default::default() }
    }

    pub fn is_probe(&self) -> bool {
        self.env_indices == [Self::PROBE]
    }
}

/// `wgail_msgs/srv/Reset` response.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ResetResponse {
    pub success: bool,
    pub message: String,
    pub observation_dim: u32,
    pub observations: Vec<f64>,
}

/// What a server answers a probe (`ResetRequest::probe`, `StepRequest::probe`).
pub const PROBE_ANSWER: &str = "a probe: nothing was done";

impl ResetResponse {
    pub fn probe_answer() -> Self {
        ResetResponse { success: false, message: PROBE_ANSWER.into(), ..Default::default() }
    }
}

ros_service!(
    /// `wgail_msgs/srv/Reset`: resets environment copies and starts new episodes.
    Reset, ResetRequest, ResetResponse, "wgail_msgs", "Reset"
);

/// `wgail_msgs/srv/MarkDemo` request.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkDemoRequest {
    pub kind: u8,
    pub operator_name: String,
    pub has_confidence: bool,
    pub confidence: f64,
    pub note: String,
}

impl MarkDemoRequest {
    pub const START: u8 = 0;
    pub const END: u8 = 1;
    pub const ABORT: u8 = 2;
}

/// `wgail_msgs/srv/MarkDemo` response.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkDemoResponse {
    pub success: bool,
    pub message: String,
    pub demo_id: String,
}

ros_service!(
    /// `wgail_msgs/srv/MarkDemo`: a person starts, ends or aborts a demonstration.
    MarkDemo, MarkDemoRequest, MarkDemoResponse, "wgail_msgs", "MarkDemo"
);

/// `wgail_msgs/srv/Step` request.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepRequest {
    pub env_indices: Vec<u32>,
    pub actions: Vec<f64>,
}

impl StepRequest {
    pub const PROBE: u32 = u32::MAX;

    /// A request that only asks whether the service answers.
    pub fn probe() -> Self {
        StepRequest { env_indices: vec![Self::PROBE], actions: vec![] }
    }

    pub fn is_probe(&self) -> bool {
        self.env_indices == [Self::PROBE]
    }
}

/// `wgail_msgs/srv/Step` response.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepResponse {
    pub success: bool,
    pub message: String,
    pub observation_dim: u32,
    pub observations: Vec<f64>,
    pub rewards: Vec<f64>,
    pub x_positions: Vec<f64>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
}

impl StepResponse {
    pub fn probe_answer() -> Self {
        StepResponse { success: false, message: PROBE_ANSWER.into(), ..Default::default() }
    }
}

ros_service!(
    /// `wgail_msgs/srv/Step`: advances environment copies by one control step (lockstep mode).
    Step, StepRequest, StepResponse, "wgail_msgs", "Step"
);
