//! A robot on the stack, small: `wgail launch configs/robot.yaml` brings up the sim node's
//! ros2_control stand-in as the robot and the bridge in front of it. A person (an operator node
//! playing one, on the robot's own command topic) gives demonstrations that the recorder takes
//! through the bridge; the trainer trains on that bag; the policy node drives the robot through
//! the bridge. The bag's pairs are the stand-in's own steps to 1e-12.

#[allow(dead_code)] // not every launch test uses every helper
mod support;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use support::{one_stack_at_a_time, repo_root, small_training, Launcher};
use wgail_bag::{Dataset, ReadMode};
use wgail_envs::{Env, Task};
use wgail_policy_node::{EpisodeEnd, Evaluation};

const DOMAIN: u16 = 147;
const STEPS_PER_EPISODE: usize = 200;

/// The shipped Hopper description with episodes of `STEPS_PER_EPISODE`, under `dir`.
fn short_episodes(dir: &Path) -> std::path::PathBuf {
    let shipped = std::fs::read_to_string(repo_root().join("configs/robots/hopper.yaml")).unwrap();
    let text = shipped.replace("max_episode_steps: 1000", &format!("max_episode_steps: {STEPS_PER_EPISODE}"));
    assert_ne!(text, shipped);
    let path = dir.join("hopper.yaml");
    std::fs::write(&path, text).unwrap();
    path
}

fn small_robot_run(domain: u16, robot: &Path) -> Vec<String> {
    let mut params = vec![
        format!("/**.domain={domain}"),
        format!("bridge.robot={}", robot.display()),
        "person.demos=2".into(),
        "person.max_steps=150".into(),
    ];
    params.extend(small_training());
    params
}

#[test]
fn a_persons_demonstrations_through_the_bridge_train_a_policy_that_drives_the_robot() {
    let _stack = one_stack_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("robot");
    let mut command = Command::new(env!("CARGO_BIN_EXE_wgail"));
    command.current_dir(repo_root()).args(["launch", "configs/robot.yaml", "--run-dir"]).arg(&run_dir);
    command.args(small_robot_run(DOMAIN, &short_episodes(dir.path())).iter().flat_map(|p| ["-p", p.as_str()]));
    let output = Launcher::spawn(command).finish(Duration::from_secs(300));
    let stdout = &output.stdout;
    for node in ["stand_in", "bridge", "recorder", "person", "train_sim", "trainer", "policy"] {
        assert!(
            stdout.lines().any(|l| l.starts_with(&format!("{node} "))
                && (l.contains("finished") || l.contains("stopped"))
                && l.trim_end().ends_with(" 0")),
            "{node} did not end cleanly:\n{stdout}"
        );
    }
    // 8,192 steps cannot learn the task: the summary says so, and the launch fails on it.
    assert!(stdout.contains("[summary] verdict: FAILED"), "{stdout}");
    assert!(!output.status.success(), "{stdout}");

    // The person's two demonstrations, whole from step 0, and each pair the stand-in's own
    // step. The stand-in's resets continue the stream of seed 0, one per demonstration; the
    // dataset lists demonstrations by id, so each is matched to its reset by its first state.
    let dataset = Dataset::read(&[run_dir.join("bag")], ReadMode::Strict).unwrap();
    assert_eq!(dataset.demonstrations.len(), 2, "{stdout}");
    let reset_states: Vec<Env> = (1..=2)
        .map(|resets| {
            let mut robot = Env::new(Task::Hopper).unwrap();
            robot.reset(Some(0));
            (0..resets).for_each(|_| robot.reset(None));
            robot
        })
        .collect();
    let mut expected = vec![0.0; 11];
    let mut matched = Vec::new();
    for demo in &dataset.demonstrations {
        assert!(demo.is_complete() && demo.operator_name == "person", "{}", demo.demo_id);
        assert!(demo.steps.iter().enumerate().all(|(k, &s)| s == k as u64) && demo.len() >= 100, "{:?}", demo.steps);
        let first = &demo.observations[..11];
        let reset = reset_states.iter().position(|robot| {
            robot.observe(&mut expected).unwrap();
            expected == first
        });
        let reset = reset.unwrap_or_else(|| panic!("{} starts from no reset of the stand-in's", demo.demo_id));
        matched.push(reset);
        let mut robot = Env::new(Task::Hopper).unwrap();
        robot.restore(&reset_states[reset].snapshot()).unwrap();
        for k in 0..demo.len() {
            robot.observe(&mut expected).unwrap();
            let recorded = &demo.observations[k * 11..(k + 1) * 11];
            let worst = recorded.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(worst <= 1e-12, "{} step {k}: {worst} off the stand-in's state", demo.demo_id);
            robot.step_physics(&demo.actions[k * 3..(k + 1) * 3]).unwrap();
        }
    }
    matched.sort();
    assert_eq!(matched, [0, 1], "one demonstration per reset");

    // The trained policy drove the robot through the bridge, to the description's time limit.
    let evaluation: Evaluation =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("train/evaluation.json")).unwrap()).unwrap();
    assert_eq!(evaluation.episodes.len(), 1);
    assert!(matches!(evaluation.episodes[0].end, EpisodeEnd::Truncated), "{stdout}");
    assert_eq!(evaluation.episodes[0].steps, STEPS_PER_EPISODE as u64);
}
