//! Joint states matched to a robot description by name. `sensor_msgs/JointState` does not
//! promise an order, so every message is matched by its names, never by position.

use wgail_msgs::sensor_msgs::JointState;

use crate::description::RobotDescription;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JointStateError {
    #[error("the joint states have no joint '{0}'")]
    Missing(String),
    #[error("the joint states name joint '{0}' twice")]
    Repeated(String),
    #[error("the joint states carry {values} {field} values for {names} names")]
    Length { field: &'static str, values: usize, names: usize },
    #[error("the joint states carry no efforts, which the description's action.applied_from: effort_state reads")]
    NoEffort,
    #[error("joint '{joint}': {field} {value} is not a finite number")]
    NotFinite { joint: String, field: &'static str, value: f64 },
    /// A described sensor has no fresh sample, so the period has no whole observation.
    #[error(transparent)]
    Sensor(#[from] crate::sensors::SensorError),
}

/// The robot's joints do not match its description: the bridge refuses to start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the robot's joints do not match the description: missing {missing:?} (the robot has {present:?})")]
pub struct NameMismatch {
    pub missing: Vec<String>,
    pub present: Vec<String>,
}

/// What the bridge reads off one joint-state message.
#[derive(Debug, Clone, PartialEq)]
pub struct Reading {
    pub observation: Vec<f64>,
    /// The x-position joint's position, or 0 when the description names none.
    pub x_position: f64,
    /// The action joints' positions, for holding a position-controlled robot.
    pub action_joint_positions: Vec<f64>,
    /// The action joints' measured efforts; empty when the message carries none.
    pub action_joint_efforts: Vec<f64>,
}

/// How the observation is made of joint states.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservationLayout {
    positions: Vec<String>,
    velocities: Vec<String>,
    velocity_limit: Option<f64>,
    x_joint: Option<String>,
    action_joints: Vec<String>,
}

impl ObservationLayout {
    pub fn new(description: &RobotDescription) -> Self {
        let parts = &description.observation;
        ObservationLayout {
            positions: parts.positions.clone(),
            velocities: parts.velocities.clone(),
            velocity_limit: parts.velocity_limit,
            x_joint: description.x_position_joint.clone(),
            action_joints: description.action.joints.clone(),
        }
    }

    /// One label per observation value, as the sim names them: `joint:pos`, then `joint:vel`.
    pub fn names(&self) -> Vec<String> {
        let positions = self.positions.iter().map(|j| format!("{j}:pos"));
        positions.chain(self.velocities.iter().map(|j| format!("{j}:vel"))).collect()
    }

    pub fn dim(&self) -> usize {
        self.positions.len() + self.velocities.len()
    }

    /// Checks a robot's joint names against the description before the bridge starts.
    pub fn check_names(&self, names: &[String]) -> Result<(), NameMismatch> {
        let required = self.positions.iter().chain(&self.velocities).chain(&self.action_joints).chain(&self.x_joint);
        let mut missing: Vec<String> = required.filter(|j| !names.contains(j)).cloned().collect();
        missing.sort();
        missing.dedup();
        if missing.is_empty() {
            Ok(())
        } else {
            Err(NameMismatch { missing, present: names.to_vec() })
        }
    }

    /// Reads one message, matching every joint by name.
    pub fn read(&self, state: &JointState) -> Result<Reading, JointStateError> {
        let names = &state.name;
        for (k, name) in names.iter().enumerate() {
            if names[..k].contains(name) {
                return Err(JointStateError::Repeated(name.clone()));
            }
        }
        let values = |field: &'static str, values: &[f64]| {
            if values.len() == names.len() {
                Ok(())
            } else {
                Err(JointStateError::Length { field, values: values.len(), names: names.len() })
            }
        };
        let needs_position = !(self.positions.is_empty() && self.x_joint.is_none());
        if needs_position {
            values("position", &state.position)?;
        }
        if !self.velocities.is_empty() {
            values("velocity", &state.velocity)?;
        }
        let value = |joint: &String, field: &'static str, values: &[f64]| -> Result<f64, JointStateError> {
            let index = names.iter().position(|n| n == joint).ok_or_else(|| JointStateError::Missing(joint.clone()))?;
            let value = values[index];
            if value.is_finite() {
                Ok(value)
            } else {
                Err(JointStateError::NotFinite { joint: joint.clone(), field, value })
            }
        };
        let mut observation = Vec::with_capacity(self.dim());
        for joint in &self.positions {
            observation.push(value(joint, "position", &state.position)?);
        }
        for joint in &self.velocities {
            let v = value(joint, "velocity", &state.velocity)?;
            observation.push(self.velocity_limit.map_or(v, |limit| v.clamp(-limit, limit)));
        }
        let x_position = match &self.x_joint {
            Some(joint) => value(joint, "position", &state.position)?,
            None => 0.0,
        };
        let action_joint_positions = if state.position.len() == names.len() {
            self.action_joints.iter().map(|j| value(j, "position", &state.position)).collect::<Result<_, _>>()?
        } else {
            Vec::new()
        };
        let action_joint_efforts = if state.effort.len() == names.len() {
            self.action_joints.iter().map(|j| value(j, "effort", &state.effort)).collect::<Result<_, _>>()?
        } else {
            Vec::new()
        };
        Ok(Reading { observation, x_position, action_joint_positions, action_joint_efforts })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::description::RobotDescription;

    fn layout() -> ObservationLayout {
        let text = "
task: Two-v0
control_rate_hz: 100
observation: {positions: [b], velocities: [a, b], velocity_limit: 1}
x_position_joint: a
action: {joints: [b], low: [-1], high: [1], command_topic: /c/commands, interface: position}
reset: manual
";
        ObservationLayout::new(&RobotDescription::from_yaml(text, "two.yaml").unwrap())
    }

    fn state(names: &[&str], position: &[f64], velocity: &[f64]) -> JointState {
        JointState {
            name: names.iter().map(|n| n.to_string()).collect(),
            position: position.to_vec(),
            velocity: velocity.to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn joints_are_matched_by_name_in_any_order() {
        let layout = layout();
        assert_eq!(layout.names(), ["b:pos", "a:vel", "b:vel"]);
        let forward = layout.read(&state(&["a", "b"], &[1.0, 2.0], &[0.5, 3.0])).unwrap();
        let backward = layout.read(&state(&["b", "extra", "a"], &[2.0, 9.0, 1.0], &[3.0, 9.0, 0.5])).unwrap();
        assert_eq!(forward, backward);
        assert_eq!(forward.observation, [2.0, 0.5, 1.0], "velocities clipped to the limit");
        assert_eq!((forward.x_position, forward.action_joint_positions.as_slice()), (1.0, &[2.0][..]));
        assert!(forward.action_joint_efforts.is_empty(), "no efforts in the message");
        let with_effort = JointState { effort: vec![0.0, -0.5], ..state(&["a", "b"], &[1.0, 2.0], &[0.5, 3.0]) };
        assert_eq!(layout.read(&with_effort).unwrap().action_joint_efforts, [-0.5]);
    }

    #[test]
    fn bad_joint_states_are_errors_that_name_the_joint() {
        let layout = layout();
        let cases = [
            (state(&["a"], &[1.0], &[0.5]), "the joint states have no joint 'b'"),
            (state(&["a", "a"], &[1.0, 1.0], &[0.5, 0.5]), "name joint 'a' twice"),
            (state(&["a", "b"], &[1.0], &[0.5, 3.0]), "1 position values for 2 names"),
            (state(&["a", "b"], &[1.0, 2.0], &[f64::NAN, 3.0]), "joint 'a': velocity NaN is not a finite number"),
        ];
        for (message, expected) in cases {
            let error = layout.read(&message).unwrap_err().to_string();
            assert!(error.ends_with(expected), "{error}");
        }
        let mismatch = layout.check_names(&["a".into(), "c".into()]).unwrap_err();
        assert_eq!(mismatch.missing, ["b"]);
        assert!(mismatch.to_string().contains("missing [\"b\"]"), "{mismatch}");
        layout.check_names(&["b".into(), "a".into()]).unwrap();
    }
}
