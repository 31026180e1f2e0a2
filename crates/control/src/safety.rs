//! The bridge's safety rules, all on by default. A command on its way to the robot is clipped to
//! the action bounds and held to the rate limit; the safe command replaces it while the
//! emergency stop is latched, and when the joint states go stale. Every intervention is counted
//! on the bridge's status.

use wgail_msgs::SimStatus;

use crate::command::{ActionBounds, Rejection};
use crate::description::{CommandInterface, RobotDescription, SafeCommand};

#[derive(Debug, Clone)]
pub struct Safety {
    bounds: ActionBounds,
    max_change: Vec<f64>,
    interface: CommandInterface,
    safe_command: SafeCommand,
    latched: bool,
}

impl Safety {
    pub fn new(description: &RobotDescription) -> Self {
        let action = &description.action;
        Safety {
            bounds: ActionBounds { low: action.low.clone(), high: action.high.clone() },
            max_change: description.max_change_per_period(),
            interface: action.interface,
            safe_command: description.safety.safe_command,
            latched: false,
        }
    }

    pub fn bounds(&self) -> &ActionBounds {
        &self.bounds
    }

    /// A command on its way to the robot, checked and clipped to the bounds, then held to the
    /// rate limit from `previous`, the command in effect.
    pub fn admit(
        &self,
        command: &[f64],
        previous: Option<&[f64]>,
        status: &mut SimStatus,
    ) -> Result<Vec<f64>, Rejection> {
        let mut applied = Vec::with_capacity(self.bounds.dim());
        let clipped = self.bounds.admit(command, &mut applied)?;
        status.commands_clipped += u64::from(clipped);
        if let Some(previous) = previous.filter(|p| p.len() == applied.len()) {
            let mut limited = false;
            for ((a, p), change) in applied.iter_mut().zip(previous).zip(&self.max_change) {
                let held = a.clamp(p - change, p + change);
                limited |= held != *a;
                *a = held;
            }
            status.commands_rate_limited += u64::from(limited);
        }
        Ok(applied)
    }

    /// The safe command, given the action joints' measured positions (empty when unknown).
    pub fn safe(&self, action_joint_positions: &[f64]) -> Vec<f64> {
        let hold_position = self.safe_command == SafeCommand::Hold && self.interface == CommandInterface::Position;
        if hold_position && action_joint_positions.len() == self.bounds.dim() {
            let mut held = Vec::with_capacity(self.bounds.dim());
            self.bounds.admit(action_joint_positions, &mut held).expect("finite positions of the action's length");
            held
        } else {
            vec![0.0; self.bounds.dim()]
        }
    }

    /// Latches the emergency stop. Returns whether it was newly latched.
    pub fn latch(&mut self, status: &mut SimStatus) -> bool {
        let newly = !self.latched;
        self.latched = true;
        status.emergency_stops += u64::from(newly);
        status.emergency_stop_latched = true;
        newly
    }

    /// Clears the emergency stop: only a service call does this, never a published `false`.
    pub fn clear(&mut self, status: &mut SimStatus) -> bool {
        let was = self.latched;
        self.latched = false;
        status.emergency_stop_latched = false;
        was
    }

    pub fn latched(&self) -> bool {
        self.latched
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn safety(interface: &str, safe: &str) -> Safety {
        let text = format!(
            "
task: Arm-v0
control_rate_hz: 100
observation: {{positions: [a, b]}}
action: {{joints: [a, b], low: [-1, -2], high: [1, 2], command_topic: /c/commands, interface: {interface}}}
reset: manual
safety: {{max_change_per_period: 0.5, safe_command: {safe}}}
"
        );
        Safety::new(&RobotDescription::from_yaml(&text, "arm.yaml").unwrap())
    }

    #[test]
    fn commands_are_clipped_then_held_to_the_rate_limit() {
        let (safety, mut status) = (safety("position", "hold"), SimStatus::default());
        assert_eq!(safety.admit(&[3.0, 0.0], None, &mut status).unwrap(), [1.0, 0.0]);
        assert_eq!(safety.admit(&[3.0, 0.0], Some(&[0.0, 0.0]), &mut status).unwrap(), [0.5, 0.0]);
        assert_eq!(safety.admit(&[0.2, -0.1], Some(&[0.0, 0.0]), &mut status).unwrap(), [0.2, -0.1]);
        assert!(safety.admit(&[0.0], None, &mut status).is_err());
        assert_eq!((status.commands_clipped, status.commands_rate_limited), (2, 1));
    }

    #[test]
    fn hold_means_the_measured_pose_for_position_control_and_zero_otherwise() {
        assert_eq!(safety("position", "hold").safe(&[0.25, 3.0]), [0.25, 2.0]);
        assert_eq!(safety("position", "zero").safe(&[0.25, 3.0]), [0.0, 0.0]);
        assert_eq!(safety("effort", "hold").safe(&[0.25, 3.0]), [0.0, 0.0]);
        assert_eq!(safety("velocity", "hold").safe(&[0.25, 3.0]), [0.0, 0.0]);
    }

    #[test]
    fn the_emergency_stop_latches_until_cleared() {
        let (mut safety, mut status) = (safety("effort", "hold"), SimStatus::default());
        assert!(safety.latch(&mut status));
        assert!(!safety.latch(&mut status), "already latched");
        assert!(safety.latched() && status.emergency_stop_latched);
        assert!(safety.clear(&mut status));
        assert!(!safety.latched() && !status.emergency_stop_latched);
        assert_eq!(status.emergency_stops, 1);
    }
}
