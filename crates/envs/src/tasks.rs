//! The rules of each task, transcribed from Gymnasium 1.4.0's `*_v5.py` with their defaults:
//! observation layout, reset noise, health and termination, and reward terms.

use mujoco_rs::wrappers::{MjData, MjModel};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The tasks of the paper (plus a fast smoke task), by their Gymnasium ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Task {
    HalfCheetah,
    Hopper,
    Walker2d,
    Ant,
    InvertedPendulum,
}

impl Task {
    pub const ALL: [Task; 5] = [Task::HalfCheetah, Task::Hopper, Task::Walker2d, Task::Ant, Task::InvertedPendulum];

    /// The Gymnasium environment id.
    pub fn id(self) -> &'static str {
        match self {
            Task::HalfCheetah => "HalfCheetah-v5",
            Task::Hopper => "Hopper-v5",
            Task::Walker2d => "Walker2d-v5",
            Task::Ant => "Ant-v5",
            Task::InvertedPendulum => "InvertedPendulum-v5",
        }
    }

    /// Whether the observation ends with every body's clipped contact forces (Ant's).
    pub fn observes_contact_forces(self) -> bool {
        self == Task::Ant
    }

    /// The weight of the action's squared norm in the task's reward (`ctrl_cost_weight`).
    pub fn control_cost_weight(self) -> f64 {
        match self {
            Task::HalfCheetah => 0.1,
            Task::Hopper | Task::Walker2d => 1e-3,
            Task::Ant => 0.5,
            Task::InvertedPendulum => 0.0,
        }
    }

    /// The model file Gymnasium 1.4.0 loads for this id by default.
    pub fn xml_file(self) -> &'static str {
        match self {
            Task::HalfCheetah => "half_cheetah.xml",
            Task::Hopper => "hopper.xml",
            Task::Walker2d => "walker2d_v5.xml",
            Task::Ant => "ant.xml",
            Task::InvertedPendulum => "inverted_pendulum.xml",
        }
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

// Serialized as the Gymnasium id, so files stay readable and survive reordering the enum.
impl serde::Serialize for Task {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.id())
    }
}

impl<'de> serde::Deserialize<'de> for Task {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let id = String::deserialize(deserializer)?;
        id.parse().map_err(serde::de::Error::custom)
    }
}

impl std::str::FromStr for Task {
    type Err = UnknownTask;

    fn from_str(id: &str) -> Result<Self, Self::Err> {
        Task::ALL.into_iter().find(|task| task.id() == id).ok_or_else(|| UnknownTask(id.to_owned()))
    }
}

/// A task id that is none of [`Task::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown task '{0}'; known tasks: HalfCheetah-v5, Hopper-v5, Walker2d-v5, Ant-v5, InvertedPendulum-v5")]
pub struct UnknownTask(pub String);

/// Reward terms a task reports beside its reward, labelled by [`crate::EnvSpec::reward_term_names`].
pub const MAX_REWARD_TERMS: usize = 4;

type Data = MjData<Box<MjModel>>;

/// Gymnasium's frame skip for the task.
pub(crate) fn frame_skip(task: Task) -> u32 {
    match task {
        Task::HalfCheetah | Task::Ant => 5,
        Task::Hopper | Task::Walker2d => 4,
        Task::InvertedPendulum => 2,
    }
}

/// The labels of the reward terms, as Gymnasium's `info` keys.
pub(crate) fn reward_term_names(task: Task) -> &'static [&'static str] {
    match task {
        Task::HalfCheetah => &["reward_forward", "reward_ctrl"],
        Task::Hopper | Task::Walker2d => &["reward_forward", "reward_ctrl", "reward_survive"],
        Task::Ant => &["reward_forward", "reward_ctrl", "reward_contact", "reward_survive"],
        Task::InvertedPendulum => &["reward_survive"],
    }
}

/// Noise added to one coordinate of the initial state at reset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ResetNoise {
    /// Uniform on [-scale, scale).
    Uniform(f64),
    /// scale × standard normal.
    Normal(f64),
}

impl ResetNoise {
    pub(crate) fn sample(self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            ResetNoise::Uniform(scale) => rng.random_range(-scale..scale),
            ResetNoise::Normal(scale) => {
                let z: f64 = StandardNormal.sample(rng);
                scale * z
            }
        }
    }
}

/// The (qpos, qvel) reset noise of each task.
pub fn reset_noise(task: Task) -> (ResetNoise, ResetNoise) {
    match task {
        Task::HalfCheetah => (ResetNoise::Uniform(0.1), ResetNoise::Normal(0.1)),
        Task::Hopper | Task::Walker2d => (ResetNoise::Uniform(5e-3), ResetNoise::Uniform(5e-3)),
        Task::Ant => (ResetNoise::Uniform(0.1), ResetNoise::Normal(0.1)),
        Task::InvertedPendulum => (ResetNoise::Uniform(0.01), ResetNoise::Uniform(0.01)),
    }
}

/// How many qpos entries the observation leaves out (the root's x, and y for Ant).
pub(crate) fn skipped_qpos(task: Task) -> usize {
    match task {
        Task::HalfCheetah | Task::Hopper | Task::Walker2d => 1,
        Task::Ant => 2,
        Task::InvertedPendulum => 0,
    }
}

/// Whether the observation clips joint velocities to [-10, 10].
fn clips_qvel(task: Task) -> bool {
    matches!(task, Task::Hopper | Task::Walker2d)
}

/// Ant's contact forces enter the observation and cost clipped to [-1, 1].
const ANT_CONTACT_FORCE_RANGE: (f64, f64) = (-1.0, 1.0);

/// Writes the observation: qpos (less the skipped root coordinates), qvel, and for Ant the
/// clipped external contact forces of every body but the world.
pub(crate) fn observe(task: Task, data: &Data, observation: &mut [f64]) {
    let qpos = &data.qpos()[skipped_qpos(task)..];
    let qvel = data.qvel();
    let (pos_part, rest) = observation.split_at_mut(qpos.len());
    pos_part.copy_from_slice(qpos);
    let (vel_part, rest) = rest.split_at_mut(qvel.len());
    if clips_qvel(task) {
        for (o, v) in vel_part.iter_mut().zip(qvel) {
            *o = v.clamp(-10.0, 10.0);
        }
    } else {
        vel_part.copy_from_slice(qvel);
    }
    if task.observes_contact_forces() {
        let (low, high) = ANT_CONTACT_FORCE_RANGE;
        for (o, f) in rest.iter_mut().zip(data.cfrc_ext()[1..].iter().flatten()) {
            *o = f.clamp(low, high);
        }
    }
}

/// The position whose change is the forward velocity: qpos[0] for the planar tasks, and the
/// main body's (body 1) xy for Ant.
pub(crate) fn root_xy(task: Task, data: &Data) -> [f64; 2] {
    match task {
        Task::Ant => {
            let [x, y, _] = data.xpos()[1];
            [x, y]
        }
        _ => [data.qpos()[0], 0.0],
    }
}

pub(crate) struct Outcome {
    pub reward: f64,
    pub reward_terms: [f64; MAX_REWARD_TERMS],
    pub terminated: bool,
}

fn sum_of_squares(values: impl IntoIterator<Item = f64>) -> f64 {
    values.into_iter().map(|v| v * v).sum()
}

/// Reward, reward terms and termination after a step.
pub(crate) fn outcome(task: Task, data: &Data, action: &[f64], x_velocity: f64, observation: &[f64]) -> Outcome {
    let ctrl_cost = task.control_cost_weight() * sum_of_squares(action.iter().copied());
    match task {
        Task::HalfCheetah => {
            let forward = 1.0 * x_velocity;
            Outcome { reward: forward - ctrl_cost, reward_terms: [forward, -ctrl_cost, 0.0, 0.0], terminated: false }
        }
        Task::Hopper | Task::Walker2d => {
            let healthy = if task == Task::Hopper { hopper_is_healthy(data) } else { walker2d_is_healthy(data) };
            let forward = 1.0 * x_velocity;
            let survive = if healthy { 1.0 } else { 0.0 };
            Outcome {
                reward: forward + survive - ctrl_cost,
                reward_terms: [forward, -ctrl_cost, survive, 0.0],
                terminated: !healthy,
            }
        }
        Task::Ant => {
            let healthy = ant_is_healthy(data);
            let forward = x_velocity * 1.0;
            let survive = if healthy { 1.0 } else { 0.0 };
            let (low, high) = ANT_CONTACT_FORCE_RANGE;
            let contact_cost = 5e-4 * sum_of_squares(data.cfrc_ext().iter().flatten().map(|f| f.clamp(low, high)));
            Outcome {
                reward: forward + survive - (ctrl_cost + contact_cost),
                reward_terms: [forward, -ctrl_cost, -contact_cost, survive],
                terminated: !healthy,
            }
        }
        Task::InvertedPendulum => {
            let terminated = observation.iter().any(|o| !o.is_finite()) || observation[1].abs() > 0.2;
            let survive = if terminated { 0.0 } else { 1.0 };
            Outcome { reward: survive, reward_terms: [survive, 0.0, 0.0, 0.0], terminated }
        }
    }
}

/// Hopper-v5: z > 0.7, |angle| < 0.2, and every state entry past qpos[0..2] within (-100, 100).
fn hopper_is_healthy(data: &Data) -> bool {
    let (qpos, qvel) = (data.qpos(), data.qvel());
    let (z, angle) = (qpos[1], qpos[2]);
    let state_ok = qpos[2..].iter().chain(qvel).all(|s| -100.0 < *s && *s < 100.0);
    state_ok && 0.7 < z && z < f64::INFINITY && -0.2 < angle && angle < 0.2
}

/// Walker2d-v5: 0.8 < z < 2.0 and -1 < angle < 1.
fn walker2d_is_healthy(data: &Data) -> bool {
    let qpos = data.qpos();
    let (z, angle) = (qpos[1], qpos[2]);
    0.8 < z && z < 2.0 && -1.0 < angle && angle < 1.0
}

/// Ant-v5: a finite state and 0.2 ≤ z ≤ 1.0 (inclusive, unlike the planar tasks).
fn ant_is_healthy(data: &Data) -> bool {
    let (qpos, qvel) = (data.qpos(), data.qvel());
    let finite = qpos.iter().chain(qvel).all(|s| s.is_finite());
    finite && (0.2..=1.0).contains(&qpos[2])
}
