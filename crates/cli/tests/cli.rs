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
