//! The trainer binary stopped and continued (Ctrl-Z, then fg) during its set-up: its DDS
//! participant ends its threads (`wgail_ros::ParticipantWatch`), and the trainer stops after
//! its first iteration with a checkpoint and an error that says so, rather than deadlocking in
//! RustDDS when it makes its node; `--resume` then finishes the run.

use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const DOMAIN: &str = "208";

fn demo_bag() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../bags/hopper-good-poor")
}

fn trainer() -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_wgail-trainer"));
    command.args(["--bag", demo_bag().to_str().unwrap(), "--quiet", "--domain", DOMAIN, "--loopback"]);
    command
}

fn signal(child: &Child, name: &str) {
    assert!(Command::new("kill").args([name, &child.id().to_string()]).status().unwrap().success());
}

fn wait_output(mut child: Child, limit: Duration) -> Output {
    let started = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if started.elapsed() > limit {
            let _ = child.kill();
            panic!("the trainer did not exit within {limit:?}: {}", text(&child.wait_with_output().unwrap()));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

/// The child's stderr, line by line, as it comes.
fn stderr_lines(child: &mut Child) -> mpsc::Receiver<String> {
    let stderr = BufReader::new(child.stderr.take().unwrap());
    let (sender, lines) = mpsc::channel();
    std::thread::spawn(move || {
        for line in stderr.lines().map_while(Result::ok) {
            let _ = sender.send(line);
        }
    });
    lines
}

fn text(output: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr))
}

#[test]
fn stopped_and_continued_during_set_up_the_trainer_checkpoints_says_why_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    // 2IWIL's classifier makes a set-up of several seconds, long enough to be stopped in; the
    // trainer says which task it trains on once its bags are read, after its node is made.
    let mut child = trainer()
        .args(["--method", "2iwil", "--seed", "1", "--steps", "100000", "--out", run.to_str().unwrap()])
        .args(["--set", "two_iwil.iterations=3000", "--set", "ppo.num_envs=4", "--set", "ppo.steps_per_env=128"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = stderr_lines(&mut child);
    let mut said = String::new();
    while !said.contains("training on Hopper-v5") {
        match lines.recv_timeout(Duration::from_secs(60)) {
            Ok(line) => said += &(line + "\n"),
            Err(_) => panic!("the trainer did not start within 60 s: {said}"),
        }
    }
    signal(&child, "-STOP");
    std::thread::sleep(Duration::from_millis(300));
    signal(&child, "-CONT");
    let output = wait_output(child, Duration::from_secs(300));
    said.extend(lines.iter().map(|line| line + "\n"));
    said += &text(&output);
    assert_eq!(output.status.code(), Some(1), "{said}");
    assert!(said.contains("has stopped") && said.contains("--resume"), "{said}");
    let checkpoints: Vec<String> = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .flatten()
        .map(|entry| entry.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(checkpoints.len(), 1, "{said}");
    let steps: u64 = checkpoints[0].trim_start_matches("step-").parse().unwrap();
    assert!(steps > 0 && steps < 100_000, "{}", checkpoints[0]);

    let resumed = trainer()
        .args(["--resume", run.to_str().unwrap(), "--steps", &(steps + 512).to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let output = wait_output(resumed, Duration::from_secs(300));
    assert!(output.status.success(), "resuming: {}", text(&output));
    let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
    assert!(summary.contains("\"stopped_early\": false"), "{summary}");
}
