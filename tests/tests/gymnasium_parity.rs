//! The Rust environments against Gymnasium 1.4.0's own (`gymnasium==1.4.0`, `mujoco==3.17.0`):
//! from the same initial state and with the same actions, observations, rewards, reward terms,
//! x-positions and termination flags agree to 1e-9, for every task, over at least 300 steps
//! each, including episodes that terminate and one that is truncated at 1000 steps.

use serde::Deserialize;
use std::collections::BTreeMap;
use wgail_envs::{Env, Task};
use wgail_tests::{python_peer, BoundedChild};

const TOLERANCE: f64 = 1e-9;

#[derive(Deserialize)]
struct Episode {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    initial_observation: Vec<f64>,
    actions: Vec<Vec<f64>>,
    steps: Vec<Step>,
}

#[derive(Deserialize)]
struct Step {
    observation: Vec<f64>,
    reward: f64,
    reward_terms: Vec<f64>,
    x_position: f64,
    terminated: bool,
    truncated: bool,
}

fn assert_close(what: &str, rust: &[f64], gymnasium: &[f64]) -> f64 {
    assert_eq!(rust.len(), gymnasium.len(), "{what}: lengths differ");
    let mut worst = 0.0f64;
    for (i, (r, g)) in rust.iter().zip(gymnasium).enumerate() {
        let diff = (r - g).abs();
        assert!(diff <= TOLERANCE, "{what}[{i}]: Rust {r} vs Gymnasium {g} (diff {diff:e})");
        worst = worst.max(diff);
    }
    worst
}

#[test]
fn every_task_matches_gymnasium_step_for_step() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("trajectories.json");
    let mut recorder = python_peer("gymnasium_trajectories.py");
    recorder.arg(&out).args(["--min-steps", "300"]);
    let finished =
        BoundedChild::spawn(recorder, "Gymnasium trajectory recorder").wait(std::time::Duration::from_secs(120));
    assert!(finished.success, "Gymnasium recorder failed:\n{}", finished.stderr);
    let recorded: BTreeMap<String, Vec<Episode>> =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(recorded.len(), Task::ALL.len());

    for (task_id, episodes) in &recorded {
        let task: Task = task_id.parse().unwrap();
        let mut env = Env::new(task).unwrap();
        let mut observation = vec![0.0; env.spec().observation_dim()];
        let (mut steps, mut terminations, mut truncations, mut worst) = (0, 0, 0, 0.0f64);
        for (e, episode) in episodes.iter().enumerate() {
            env.reset(Some(0));
            env.set_state(&episode.qpos, &episode.qvel).unwrap();
            env.observe(&mut observation).unwrap();
            worst = worst.max(assert_close(
                &format!("{task} episode {e} initial observation"),
                &observation,
                &episode.initial_observation,
            ));
            for (t, (action, expected)) in episode.actions.iter().zip(&episode.steps).enumerate() {
                let at = format!("{task} episode {e} step {t}");
                let info = env.step(action, &mut observation).unwrap();
                worst = worst.max(assert_close(&format!("{at} observation"), &observation, &expected.observation));
                let terms = &info.reward_terms[..expected.reward_terms.len()];
                worst = worst.max(assert_close(&format!("{at} reward terms"), terms, &expected.reward_terms));
                worst = worst.max(assert_close(&format!("{at} reward"), &[info.reward], &[expected.reward]));
                worst =
                    worst.max(assert_close(&format!("{at} x_position"), &[info.x_position], &[expected.x_position]));
                assert_eq!((info.terminated, info.truncated), (expected.terminated, expected.truncated), "{at}: flags");
                steps += 1;
                terminations += usize::from(info.terminated);
                truncations += usize::from(info.truncated);
            }
        }
        println!("{task}: {} episodes, {steps} steps, {terminations} terminated, {truncations} truncated, largest difference {worst:e}", episodes.len());
        assert!(steps >= 300, "{task}: only {steps} steps compared");
        if task == Task::HalfCheetah {
            assert_eq!(truncations, 1, "{task}: the 1000-step episode must be truncated");
        } else {
            assert!(terminations > 0, "{task}: no terminating episode was compared");
        }
    }
}
