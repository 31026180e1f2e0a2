//! The ros2_control stand-in, like `mujoco_ros2_control`: a MuJoCo model that speaks only a
//! robot's side. It steps at the control rate with the held effort command, publishes
//! `sensor_msgs/JointState`, and is reset by a `std_srvs/Trigger` service; physics goes on past
//! where the task's episode would end, as a robot's does. Its effort state is the effort it
//! applied in the last step, in the command's units (a ros2_control state and command interface
//! of one name share units), on the joint each actuator drives; the other joints show 0. Commands follow the streaming rules
//! (`wgail_control::command`): step 0 after a reset waits for its command, and a command
//! written before the reset is late.

use wgail_control::{ActionBounds, EpisodeCommands, Rejection, WallNanos};
use wgail_envs::{Env, EnvError, Task};
use wgail_msgs::sensor_msgs::JointState;
use wgail_msgs::SimStatus;

use crate::copy::joint_state;

/// The topic and service leaves under the stand-in's namespace.
pub const JOINT_STATES: &str = "joint_states";
pub const RESET: &str = "stand_in/reset";

/// A controller's command topic leaf: `<controller>/commands`.
pub fn command_leaf(controller: &str) -> String {
    format!("{controller}/commands")
}

pub struct StandIn {
    env: Env,
    commands: EpisodeCommands,
    sim_time_s: f64,
    /// The action the last step applied; zero at the start and after a reset.
    applied: Vec<f64>,
    /// Counted as the sim counts them, and logged: the stand-in publishes none of our messages.
    pub status: SimStatus,
}

impl StandIn {
    pub fn new(task: Task, seed: u64, command_timeout_s: f64) -> Result<Self, EnvError> {
        let mut env = Env::new(task)?;
        env.reset(Some(seed));
        let spec = env.spec();
        let bounds = ActionBounds { low: spec.action_low.clone(), high: spec.action_high.clone() };
        let commands = EpisodeCommands::new(bounds, command_timeout_s, spec.control_period_s);
        let status = SimStatus { mode: "ros2_control".into(), episodes: 1, ..SimStatus::default() };
        let applied = vec![0.0; spec.action_dim()];
        Ok(StandIn { env, commands, sim_time_s: 0.0, applied, status })
    }

    pub fn env(&self) -> &Env {
        &self.env
    }

    pub fn command(&mut self, values: &[f64], written_at: Option<WallNanos>) -> Result<(), Rejection> {
        self.commands.offer(values, written_at, self.sim_time_s, &mut self.status)
    }

    /// Back to a start pose (the task's reset distribution, continuing the seed's stream), at
    /// wall time `now`.
    pub fn reset(&mut self, now: WallNanos) {
        self.env.reset(None);
        self.applied.fill(0.0);
        self.commands.begin(now);
        self.status.episodes += 1;
    }

    /// One control period: steps with the held command unless step 0 still waits for its own.
    /// Returns whether it stepped.
    pub fn tick(&mut self) -> bool {
        if !self.commands.ready() {
            return false;
        }
        let (_, applied) = self.commands.action_at(self.sim_time_s, &mut self.status);
        self.applied.copy_from_slice(applied);
        self.env.step_physics(&self.applied).expect("admitted actions have the right length and are finite");
        self.sim_time_s += self.env.spec().control_period_s;
        self.status.steps += 1;
        true
    }

    /// The joint states now, stamped with sim time, with the efforts last applied.
    pub fn joint_state(&self) -> JointState {
        let mut state = joint_state(&self.env, self.sim_time_s);
        let actuated = &self.env.spec().actuated_joints;
        state.effort = state
            .name
            .iter()
            .map(|joint| actuated.iter().position(|a| a == joint).map_or(0.0, |k| self.applied[k]))
            .collect();
        state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_past_the_tasks_end_and_waits_for_step_0_after_a_reset() {
        let mut robot = StandIn::new(Task::Hopper, 0, 1.0).unwrap();
        robot.command(&[1.0, -1.0, 1.0], None).unwrap();
        for _ in 0..2000 {
            assert!(robot.tick(), "a robot does not stop where a task's episode would");
        }
        let stamp = robot.joint_state().header.stamp;
        robot.reset(1_000);
        robot.command(&[0.5, 0.5, 0.5], Some(999)).unwrap();
        assert!(!robot.tick(), "a command written before the reset is not step 0's");
        assert_eq!(robot.joint_state().header.stamp, stamp, "waiting: the same stamp again");
        assert_eq!(robot.joint_state().effort, [0.0; 6], "nothing applied since the reset");
        robot.command(&[0.5, 2.0, 0.5], Some(1_001)).unwrap();
        assert!(robot.tick());
        let state = robot.joint_state();
        assert_eq!(state.name[3..], ["thigh_joint", "leg_joint", "foot_joint"]);
        assert_eq!(state.effort, [0.0, 0.0, 0.0, 0.5, 1.0, 0.5], "the clipped command it applied");
        assert_eq!((robot.status.commands_late, robot.status.steps), (1, 2001));
    }
}
