//! A gamepad as a person's teleoperation device: `sensor_msgs/Joy` buttons mark demonstrations
//! (START, END, ABORT on a button's press), and axes, where the map gives them, become the
//! action. The map is a YAML file (`configs/teleop/`), checked as a robot description is.

use std::path::Path;

use serde::Deserialize;

/// Which buttons mark demonstrations, and which axes make the action.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeleopMap {
    #[serde(default = "default_joy_topic")]
    pub joy_topic: String,
    pub buttons: MarkButtons,
    /// One entry per action value; none when the person moves the robot some other way.
    #[serde(default)]
    pub axes: Vec<AxisMap>,
    /// Where the action goes: the robot's own command topic, or `<ns>/command`.
    #[serde(default)]
    pub command_topic: Option<String>,
    /// Axis values within ±deadzone count as 0, as a pad at rest reads a little off centre.
    #[serde(default)]
    pub deadzone: f64,
}

/// Button indices in `Joy.buttons`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkButtons {
    pub start: usize,
    pub end: usize,
    pub abort: usize,
}

/// One action value: `offset + scale · axis`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisMap {
    pub axis: usize,
    #[serde(default = "one")]
    pub scale: f64,
    #[serde(default)]
    pub offset: f64,
}

fn default_joy_topic() -> String {
    "/joy".into()
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, thiserror::Error)]
pub enum TeleopMapError {
    #[error("teleop map {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("teleop map {path}: not a teleop map: {message}")]
    Parse { path: String, message: String },
    #[error("teleop map {path}: {field}: {problem}")]
    Invalid { path: String, field: String, problem: String },
}

/// What a person did with the buttons.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    Start,
    End,
    Abort,
}

/// What one Joy message asks for.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JoyInput {
    /// Buttons pressed since the last message, in START, END, ABORT order.
    pub marks: Vec<Mark>,
    /// The action, when the map has axes.
    pub action: Option<Vec<f64>>,
}

impl TeleopMap {
    pub fn load(path: &Path) -> Result<Self, TeleopMapError> {
        let shown = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|source| TeleopMapError::Read { path: shown.clone(), source })?;
        Self::from_yaml(&text, &shown)
    }

    /// Parses and checks map text; `path` names it in errors.
    pub fn from_yaml(text: &str, path: &str) -> Result<Self, TeleopMapError> {
        let map: TeleopMap = serde_saphyr::from_str(text)
            .map_err(|e| TeleopMapError::Parse { path: path.to_owned(), message: e.to_string() })?;
        let invalid = |field: &str, problem: String| TeleopMapError::Invalid {
            path: path.to_owned(),
            field: field.to_owned(),
            problem,
        };
        let MarkButtons { start, end, abort } = map.buttons;
        if start == end || start == abort || end == abort {
            return Err(invalid("buttons", format!("start {start}, end {end} and abort {abort} must differ")));
        }
        if !(map.deadzone.is_finite() && (0.0..1.0).contains(&map.deadzone)) {
            return Err(invalid("deadzone", format!("{} must be in [0, 1)", map.deadzone)));
        }
        for (k, axis) in map.axes.iter().enumerate() {
            if !(axis.scale.is_finite() && axis.offset.is_finite()) {
                return Err(invalid(&format!("axes[{k}]"), "scale and offset must be finite numbers".into()));
            }
        }
        if !map.axes.is_empty() && map.command_topic.is_none() {
            return Err(invalid("command_topic", "the axes make an action: name the topic it goes to".into()));
        }
        Ok(map)
    }
}

/// A map, and the buttons held in the last message (a press is a button that was not held).
#[derive(Debug, Clone)]
pub struct Teleop {
    map: TeleopMap,
    held: [bool; 3],
}

impl Teleop {
    pub fn new(map: TeleopMap) -> Self {
        Teleop { map, held: [false; 3] }
    }

    pub fn map(&self) -> &TeleopMap {
        &self.map
    }

    /// Reads one Joy message, or says what is wrong with it; a bad message changes nothing.
    pub fn on_joy(&mut self, axes: &[f32], buttons: &[i32]) -> Result<JoyInput, String> {
        let MarkButtons { start, end, abort } = self.map.buttons;
        let needed = start.max(end).max(abort) + 1;
        if buttons.len() < needed {
            return Err(format!("{} buttons, and the map reads button {}", buttons.len(), needed - 1));
        }
        let action = if self.map.axes.is_empty() {
            None
        } else {
            let value = |a: &AxisMap| -> Result<f64, String> {
                let raw = *axes
                    .get(a.axis)
                    .ok_or_else(|| format!("{} axes, and the map reads axis {}", axes.len(), a.axis))?;
                if !raw.is_finite() {
                    return Err(format!("axis {} is {raw}", a.axis));
                }
                let raw = f64::from(raw);
                let live = if raw.abs() <= self.map.deadzone { 0.0 } else { raw };
                Ok(a.offset + a.scale * live)
            };
            Some(self.map.axes.iter().map(value).collect::<Result<Vec<_>, _>>()?)
        };
        let mut marks = Vec::new();
        for (k, (button, mark)) in
            [(start, Mark::Start), (end, Mark::End), (abort, Mark::Abort)].into_iter().enumerate()
        {
            let down = buttons[button] != 0;
            if down && !self.held[k] {
                marks.push(mark);
            }
            self.held[k] = down;
        }
        Ok(JoyInput { marks, action })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAP: &str = "
buttons: {start: 0, end: 1, abort: 2}
axes:
  - {axis: 1, scale: -1.0}
  - {axis: 3, scale: 0.5, offset: 0.25}
command_topic: /effort_controller/commands
deadzone: 0.1
";

    #[test]
    fn a_press_marks_once_and_axes_make_the_action() {
        let mut teleop = Teleop::new(TeleopMap::from_yaml(MAP, "pad.yaml").unwrap());
        assert_eq!(teleop.map().joy_topic, "/joy");
        let first = teleop.on_joy(&[0.0, 0.5, 0.0, 0.05], &[1, 0, 0, 0]).unwrap();
        assert_eq!(first, JoyInput { marks: vec![Mark::Start], action: Some(vec![-0.5, 0.25]) });
        let held = teleop.on_joy(&[0.0, -1.0, 0.0, 1.0], &[1, 0, 0, 0]).unwrap();
        assert_eq!(held, JoyInput { marks: vec![], action: Some(vec![1.0, 0.75]) });
        let released = teleop.on_joy(&[0.0; 4], &[0, 0, 0, 0]).unwrap();
        assert!(released.marks.is_empty());
        let both = teleop.on_joy(&[0.0; 4], &[1, 0, 1, 0]).unwrap();
        assert_eq!(both.marks, vec![Mark::Start, Mark::Abort]);
    }

    #[test]
    fn a_short_or_broken_message_is_refused_and_changes_nothing() {
        let mut teleop = Teleop::new(TeleopMap::from_yaml(MAP, "pad.yaml").unwrap());
        assert_eq!(teleop.on_joy(&[0.0; 4], &[1, 0]).unwrap_err(), "2 buttons, and the map reads button 2");
        assert_eq!(teleop.on_joy(&[0.0; 2], &[1, 0, 0]).unwrap_err(), "2 axes, and the map reads axis 3");
        assert_eq!(teleop.on_joy(&[0.0, f32::NAN, 0.0, 0.0], &[1, 0, 0]).unwrap_err(), "axis 1 is NaN");
        // The refused messages held nothing down, so this is still a press.
        assert_eq!(teleop.on_joy(&[0.0; 4], &[1, 0, 0]).unwrap().marks, vec![Mark::Start]);
    }

    #[test]
    fn the_shipped_gamepad_map_loads() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/teleop/gamepad.yaml");
        let map = TeleopMap::load(&path).unwrap();
        assert_eq!((map.axes.len(), map.command_topic.as_deref()), (3, Some("/robot0/command")));
    }

    #[test]
    fn a_bad_map_names_the_field() {
        let err = |text: &str| TeleopMap::from_yaml(text, "pad.yaml").unwrap_err().to_string();
        assert_eq!(
            err("buttons: {start: 0, end: 0, abort: 2}"),
            "teleop map pad.yaml: buttons: start 0, end 0 and abort 2 must differ"
        );
        assert_eq!(
            err("buttons: {start: 0, end: 1, abort: 2}\naxes: [{axis: 0}]"),
            "teleop map pad.yaml: command_topic: the axes make an action: name the topic it goes to"
        );
        assert_eq!(
            err("buttons: {start: 0, end: 1, abort: 2}\ndeadzone: 1.5"),
            "teleop map pad.yaml: deadzone: 1.5 must be in [0, 1)"
        );
        assert!(err("buttons: {start: 0, end: 1, abort: 2}\nsticks: 2")
            .starts_with("teleop map pad.yaml: not a teleop map:"));
    }
}
