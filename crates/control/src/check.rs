//! What a robot's joint states show against its description, for `wgail doctor --bridge`:
//! the rate, the joint names, and the values the bridge will read; and its sensors' rates.

use wgail_msgs::sensor_msgs::JointState;

use crate::description::{AppliedFrom, RobotDescription};
use crate::joints::ObservationLayout;

/// One finding: whether it is a problem, and what was seen.
#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    pub ok: bool,
    pub what: String,
}

impl Finding {
    fn ok(what: String) -> Self {
        Finding { ok: true, what }
    }

    fn problem(what: String) -> Self {
        Finding { ok: false, what }
    }
}

/// Judges joint-state messages received over `seconds` of wall time.
pub fn joint_states(description: &RobotDescription, samples: &[JointState], seconds: f64) -> Vec<Finding> {
    let topic = &description.joint_states_topic;
    let Some(last) = samples.last() else {
        return vec![Finding::problem(format!(
            "no joint states on {topic} in {seconds:.1} s: is the robot's joint_state_broadcaster up?"
        ))];
    };
    let mut findings = Vec::new();
    let stamps: Vec<_> = samples.iter().map(|s| s.header.stamp.as_nanos()).collect();
    let advancing = stamps.windows(2).filter(|w| w[1] > w[0]).count();
    let rate = advancing as f64 / seconds;
    let wanted = description.control_rate_hz;
    let rate_line = format!(
        "{} messages on {topic} in {seconds:.1} s, {advancing} with a newer stamp: {rate:.1} Hz against the description's {wanted} Hz",
        samples.len()
    );
    // Each period is a joint state with a newer stamp, so the robot must publish at about the
    // rate: within a factor of two allows for a loaded machine, and still catches a wrong rate.
    let near = (0.5 * wanted..=2.0 * wanted).contains(&rate);
    findings.push(if near { Finding::ok(rate_line) } else { Finding::problem(rate_line) });

    let layout = ObservationLayout::new(description);
    match layout.check_names(&last.name) {
        Ok(()) => {
            let extra: Vec<&String> =
                last.name.iter().filter(|n| !description.required_joints().contains(n.as_str())).collect();
            let unused = if extra.is_empty() { String::new() } else { format!(", and {extra:?} it does not use") };
            findings.push(Finding::ok(format!(
                "the robot has the {} joints the description names{unused}",
                description.required_joints().len()
            )));
        }
        Err(mismatch) => findings.push(Finding::problem(mismatch.to_string())),
    }
    let bad = samples.iter().filter_map(|s| layout.read(s).err()).next();
    let readable = samples.iter().filter(|s| layout.read(s).is_ok()).count();
    findings.push(match bad {
        None => Finding::ok(format!("all {readable} messages read as an observation of {} values", layout.dim())),
        Some(problem) => Finding::problem(format!(
            "{} of {} messages do not read: {problem}",
            samples.len() - readable,
            samples.len()
        )),
    });
    if description.action.applied_from == AppliedFrom::EffortState {
        let with_effort = samples.iter().filter(|s| s.effort.len() == s.name.len()).count();
        let line =
            format!("{with_effort} of {} messages carry efforts (action.applied_from: effort_state)", samples.len());
        findings.push(if with_effort == samples.len() { Finding::ok(line) } else { Finding::problem(line) });
    }
    findings
}

/// Judges a described sensor's samples, `received` over `seconds`, of which the first bad one
/// is `bad`: every period takes a sample come within the joint-state timeout, so the sensor must
/// publish at least that often.
pub fn sensor(topic: &str, received: usize, bad: Option<String>, seconds: f64, timeout_s: f64) -> Finding {
    let rate = received as f64 / seconds;
    let needed = 1.0 / timeout_s;
    let line = format!(
        "{received} samples on {topic} in {seconds:.1} s: {rate:.1} Hz, and a period needs one every {timeout_s} s"
    );
    match bad {
        Some(problem) => Finding::problem(format!("{topic}: a sample does not read: {problem}")),
        None if rate >= needed => Finding::ok(line),
        None => Finding::problem(line),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wgail_msgs::builtin_interfaces::Time;
    use wgail_msgs::std_msgs::Header;

    fn description() -> RobotDescription {
        let text = "
task: Arm-v0
control_rate_hz: 100
observation: {positions: [a], velocities: [a]}
action: {joints: [a], low: [-1], high: [1], command_topic: /c/commands, interface: effort, applied_from: effort_state}
reset: manual
";
        RobotDescription::from_yaml(text, "arm.yaml").unwrap()
    }

    fn state(k: u64, names: &[&str]) -> JointState {
        let n = names.len();
        JointState {
            header: Header { stamp: Time::from_nanos(k * 10_000_000), frame_id: String::new() },
            name: names.iter().map(|s| s.to_string()).collect(),
            position: vec![0.5; n],
            velocity: vec![0.0; n],
            effort: vec![0.0; n],
        }
    }

    #[test]
    fn a_robot_that_matches_passes_and_one_that_does_not_is_told_why() {
        let good: Vec<JointState> = (0..=100).map(|k| state(k, &["a", "spare"])).collect();
        let findings = joint_states(&description(), &good, 1.0);
        assert!(findings.iter().all(|f| f.ok), "{findings:?}");
        assert!(findings[0].what.contains("100.0 Hz against the description's 100 Hz"), "{}", findings[0].what);
        assert!(findings[1].what.ends_with("names, and [\"spare\"] it does not use"), "{}", findings[1].what);
        let fast: Vec<JointState> = (0..=300).map(|k| state(k, &["a"])).collect();
        assert!(!joint_states(&description(), &fast, 1.0)[0].ok, "three times the described rate");

        let slow: Vec<JointState> = (0..=10).map(|k| JointState { effort: Vec::new(), ..state(k, &["b"]) }).collect();
        let findings = joint_states(&description(), &slow, 1.0);
        assert!(findings.iter().all(|f| !f.ok), "{findings:?}");
        assert!(findings[1].what.contains("missing [\"a\"]"), "{}", findings[1].what);
        let none = joint_states(&description(), &[], 2.0);
        assert!(sensor("/imu", 200, None, 2.0, 0.05).ok);
        let slow = sensor("/imu", 20, None, 2.0, 0.05);
        assert!(!slow.ok && slow.what.starts_with("20 samples on /imu in 2.0 s: 10.0 Hz"), "{}", slow.what);
        assert!(!sensor("/imu", 200, Some("NaN".into()), 2.0, 0.05).ok);
        assert!(none[0].what.starts_with("no joint states on /joint_states in 2.0 s"), "{}", none[0].what);
    }
}
