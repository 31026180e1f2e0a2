//! The `wgail` binary as a user runs it.

use std::process::{Command, Output};

fn wgail(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wgail")).args(args).output().expect("run wgail")
}

fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

#[test]
fn doctor_passes_every_check_on_loopback() {
    let output = wgail(&["doctor", "--domain", "65"]);
    let text = stdout(&output);
    assert!(output.status.success(), "{text}\n{}", String::from_utf8_lossy(&output.stderr));
    for check in ["libtorch", "MuJoCo", "DDS"] {
        assert!(text.lines().any(|l| l.starts_with("ok") && l.contains(check)), "no passing {check} check:\n{text}");
    }
    assert!(text.contains("RustDDS on 127.0.0.1"), "{text}");
}

/// `wgail doctor --bridge` against the sim node's ros2_control stand-in, with the description
/// of its task and with one of another task's.
#[test]
fn doctor_checks_a_robot_against_its_description() {
    let domain = "148";
    let mut robot = Command::new(env!("CARGO_BIN_EXE_wgail"))
        .args([
            "sim",
            "--mode",
            "ros2-control",
            "--task",
            "Hopper-v5",
            "--namespace",
            "/",
            "--loopback",
            "--domain",
            domain,
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start the stand-in");
    // Past its first step's wait for a command, so that every joint state is a new period.
    std::thread::sleep(std::time::Duration::from_secs(1));
    let doctor = |description: &str| {
        wgail(&["doctor", "--bridge", description, "--loopback", "--domain", domain, "--listen", "2"])
    };
    let hopper = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/robots/hopper.yaml");
    let matching = doctor(hopper);
    let other = doctor(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/robots/halfcheetah.yaml"));
    // The same robot described with an IMU it does not have.
    let dir = tempfile::tempdir().unwrap();
    let with_imu = dir.path().join("hopper_imu.yaml");
    let text = std::fs::read_to_string(hopper).unwrap();
    let imu = "  velocity_limit: 10\n  imu: {topic: /imu, fields: [angular_velocity]}";
    std::fs::write(&with_imu, text.replace("  velocity_limit: 10", imu)).unwrap();
    let no_imu = doctor(with_imu.to_str().unwrap());
    robot.kill().unwrap();
    robot.wait().unwrap();
    let text = stdout(&matching);
    assert!(matching.status.success(), "{text}\n{}", String::from_utf8_lossy(&matching.stderr));
    for line in [
        "on /joint_states in 2.0 s",
        "the robot has the 6 joints the description names",
        "a controller subscribes to /effort_controller/commands",
        "the reset service /stand_in/reset is there",
    ] {
        assert!(text.lines().any(|l| l.starts_with("ok ") && l.contains(line)), "{line}:\n{text}");
    }
    let text = stdout(&other);
    assert!(!other.status.success(), "{text}");
    assert!(text.contains("FAIL  the robot's joints do not match the description: missing [\"bfoot\""), "{text}");
    assert!(String::from_utf8_lossy(&other.stderr).contains("check(s) of the robot failed"));
    let text = stdout(&no_imu);
    assert!(!no_imu.status.success(), "{text}");
    assert!(text.contains("FAIL  0 samples on /imu in 2.0 s: 0.0 Hz, and a period needs one every 0.25 s"), "{text}");
}

#[test]
fn doctor_names_a_missing_model_directory() {
    let output = Command::new(env!("CARGO_BIN_EXE_wgail"))
        .args(["doctor", "--domain", "66"])
        .env("WGAIL_MODELS_DIR", "/nonexistent/models")
        .output()
        .unwrap();
    assert!(!output.status.success());
    let text = stdout(&output);
    assert!(text.contains("FAIL  MuJoCo    model file /nonexistent/models/half_cheetah.xml not found"), "{text}");
    assert!(String::from_utf8_lossy(&output.stderr).contains("1 check(s) failed: MuJoCo"));
}

#[test]
fn msgs_schema_prints_the_rosbag2_schema_text() {
    let output = wgail(&["msgs", "schema", "wgail_msgs/msg/DemoWeights"]);
    assert!(output.status.success());
    assert_eq!(stdout(&output).trim_end(), wgail_msgs::definitions::schema_text("wgail_msgs/DemoWeights").unwrap());
}

#[test]
fn msgs_list_names_every_interface_and_unknown_types_are_errors() {
    let list = stdout(&wgail(&["msgs", "list"]));
    assert!(list.lines().any(|l| l == "wgail_msgs/msg/DemoWeights"));
    assert!(list.lines().any(|l| l == "std_srvs/srv/Trigger"));
    let output = wgail(&["msgs", "show", "wgail_msgs/msg/Nope"]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("unknown interface 'wgail_msgs/msg/Nope'"));
}

#[test]
fn help_describes_the_commands() {
    let help = stdout(&wgail(&["--help"]));
    assert!(help.starts_with("Learn robot policies from imperfect demonstrations"), "{help}");
    assert!(help.contains("doctor") && help.contains("msgs"));
}

#[test]
fn bag_info_shows_topics_and_demonstrations_per_operator() {
    use wgail_bag::qos::{Durability, History, Reliability};
    use wgail_bag::{BagWriter, QosProfile, SplitPolicy, Stamps};
    use wgail_msgs::{EpisodeEvent, StepRecord};

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bag");
    let mut bag = BagWriter::create(&path, SplitPolicy::default()).unwrap();
    let qos = [QosProfile::new(Reliability::Reliable, Durability::Volatile, History::KeepLast, 10)];
    let events = bag.add_topic::<EpisodeEvent>("/sim0/episode_events", &qos).unwrap();
    let records = bag.add_topic::<StepRecord>("/sim0/step_record", &qos).unwrap();
    let mut t = 0u64;
    for (demo, operator, kind) in
        [("good-00000001", "good", EpisodeEvent::END), ("poor-00000002", "poor", EpisodeEvent::ABORT)]
    {
        let mut event = EpisodeEvent {
            kind: EpisodeEvent::START,
            demo_id: demo.into(),
            operator_name: operator.into(),
            ..Default::default()
        };
        t += 1;
        bag.write(events, Stamps { log_time: t * 1_000_000, publish_time: 0 }, &event).unwrap();
        for step in 0..4 {
            t += 1;
            let header = wgail_msgs::std_msgs::Header {
                stamp: wgail_msgs::builtin_interfaces::Time::from_nanos(step * 50_000_000),
                frame_id: String::new(),
            };
            let record = StepRecord {
                header,
                demo_id: demo.into(),
                step,
                observation: vec![0.0; 2],
                action_applied: vec![0.0],
                ..Default::default()
            };
            bag.write(records, Stamps { log_time: t * 1_000_000, publish_time: 0 }, &record).unwrap();
        }
        event.kind = kind;
        t += 1;
        bag.write(events, Stamps { log_time: t * 1_000_000, publish_time: 0 }, &event).unwrap();
    }
    bag.finish().unwrap();

    let output = wgail(&["bag", "info", path.to_str().unwrap()]);
    let text = stdout(&output);
    assert!(output.status.success(), "{text}{}", String::from_utf8_lossy(&output.stderr));
    assert!(text.contains("messages:  12"), "{text}");
    assert!(text.contains("duration:  0.011 s"), "{text}");
    assert!(
        text.lines().any(|l| l.starts_with("/sim0/step_record")
            && l.contains("wgail_msgs/msg/StepRecord")
            && l.ends_with(" 8")),
        "{text}"
    );
    assert!(
        text.lines().any(|l| l.starts_with("good")
            && l.split_whitespace().collect::<Vec<_>>() == ["good", "1", "0", "0", "4", "0.15"]),
        "{text}"
    );
    assert!(
        text.lines().any(|l| l.starts_with("poor")
            && l.split_whitespace().collect::<Vec<_>>() == ["poor", "1", "1", "0", "4", "0.15"]),
        "{text}"
    );

    let output = wgail(&["bag", "info", dir.path().join("nope").to_str().unwrap()]);
    assert!(!output.status.success());
    assert!(
        String::from_utf8_lossy(&output.stderr).contains("nope: no such bag"),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
}

/// `wgail demo` with no recorder on the domain, and `wgail teleop` with a map that is not there:
/// each fails plainly, naming what is missing.
#[test]
fn a_mark_with_no_recorder_and_a_missing_pad_map_are_refused_plainly() {
    let output = wgail(&["demo", "end", "--namespace", "/nobody", "--wait", "1", "--loopback", "--domain", "157"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains(
            "wgail: error: no recorder answers /nobody/mark_demo within 1 s: is `wgail record --namespace /nobody` running?"
        ),
        "{stderr}"
    );
    let output =
        wgail(&["teleop", "--map", "/nonexistent/pad.yaml", "--operator", "alice", "--loopback", "--domain", "157"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("wgail: error: teleop map /nonexistent/pad.yaml: "), "{stderr}");
}

#[test]
fn a_timeout_that_is_not_a_number_of_seconds_is_refused_by_name() {
    for (args, option) in [
        (&["launch", "--grace=-3"][..], "--grace"),
        (&["train", "--bag", "bags/hopper-good-poor", "--reply-timeout=nan"][..], "--reply-timeout"),
        (&["operate", "--checkpoint", "experts/Hopper-v5/ckpt1", "--stale-timeout=-1"][..], "--stale-timeout"),
    ] {
        let output = wgail(args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{args:?} was accepted");
        assert!(stderr.contains(option) && stderr.contains("is not a number of seconds"), "{args:?}: {stderr}");
    }
}

#[test]
fn report_terms_prints_eq19s_terms_per_operator_and_names_a_bag_that_moved() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../bags/hopper-good-poor");
    let bag = dir.path().join("bag");
    std::fs::create_dir(&bag).unwrap();
    for file in std::fs::read_dir(&shipped).unwrap().flatten() {
        std::fs::copy(file.path(), bag.join(file.file_name())).unwrap();
    }
    let run = dir.path().join("run");
    let (bag_arg, run_arg) = (bag.to_str().unwrap(), run.to_str().unwrap());
    let schedule = ["--set", "schedule.warmup_steps=1024", "--set", "schedule.interval_steps=1024"];
    let mut train = vec!["train", "--bag", bag_arg, "--out", run_arg, "--steps", "2048", "--quiet"];
    train.extend(schedule);
    train.extend(["--loopback", "--domain", "214"]);
    let output = wgail(&train);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));

    let output = wgail(&["report", run_arg, "--terms"]);
    let text = stdout(&output);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(text.contains("Eq. 19's terms (β = 1), means over each operator's pairs:"), "{text}");
    assert!(text.contains("| good | 2090 |") && text.contains("| poor | 580 |"), "{text}");
    assert!(text.contains("per-pair AUC for the most confident operator against the rest: log π_θ alone"), "{text}");

    let moved = dir.path().join("moved");
    std::fs::rename(&bag, &moved).unwrap();
    let output = wgail(&["report", run_arg, "--terms"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains(&format!("the run's bag {bag_arg} is not there")), "{stderr}");
    let output = wgail(&["report", run_arg, "--checkpoint", run_arg]);
    assert!(!output.status.success() && String::from_utf8_lossy(&output.stderr).contains("--terms"));
}
