//! The environment library's own rules: dimensions, reset distributions, seeding, bad input,
//! action clamping, and the vector env's auto-reset.

use wgail_envs::{reset_noise, Env, EnvError, ResetNoise, Task, VecEnv};

#[test]
fn dimensions_and_timing_match_gymnasium() {
    // (observation dim, action dim, control period) of Gymnasium 1.4.0's v5 tasks.
    let expected = [
        (Task::HalfCheetah, 17, 6, 0.05),
        (Task::Hopper, 11, 3, 0.008),
        (Task::Walker2d, 17, 6, 0.008),
        (Task::Ant, 105, 8, 0.05),
        (Task::InvertedPendulum, 4, 1, 0.04),
    ];
    for (task, obs_dim, act_dim, period) in expected {
        let env = Env::new(task).unwrap();
        let spec = env.spec();
        assert_eq!((spec.observation_dim(), spec.action_dim()), (obs_dim, act_dim), "{task}");
        assert!((spec.control_period_s - period).abs() < 1e-12, "{task}: {}", spec.control_period_s);
        assert_eq!(spec.max_episode_steps, 1000);
        assert!(spec.action_low.iter().zip(&spec.action_high).all(|(l, h)| l < h), "{task}");
    }
    let cheetah = Env::new(Task::HalfCheetah).unwrap();
    assert_eq!(cheetah.spec().observation_names[0], "rootz:pos");
    assert_eq!(cheetah.spec().action_names[0], "bthigh");
    assert_eq!(cheetah.spec().joints.len(), 9);
    let hopper = Env::new(Task::Hopper).unwrap();
    assert_eq!(hopper.spec().actuated_joints, ["thigh_joint", "leg_joint", "foot_joint"], "unnamed motors, by joint");
}

/// Mean and standard deviation of the offsets from the initial state over many seeded resets.
fn reset_offsets(task: Task, resets: u64) -> (Vec<f64>, Vec<f64>) {
    let mut env = Env::new(task).unwrap();
    // The model's initial state, around which Gymnasium draws the noise.
    let model = wgail_envs::load_model(task).unwrap();
    let initial = mujoco_rs::wrappers::MjData::new(&model);
    let (init_qpos, init_qvel) = (initial.qpos().to_vec(), initial.qvel().to_vec());
    let (mut qpos_offsets, mut qvel_offsets) = (Vec::new(), Vec::new());
    for seed in 0..resets {
        env.reset(Some(seed));
        qpos_offsets.extend(env.qpos().iter().zip(&init_qpos).map(|(q, i)| q - i));
        qvel_offsets.extend(env.qvel().iter().zip(&init_qvel).map(|(v, i)| v - i));
    }
    (qpos_offsets, qvel_offsets)
}

fn check_distribution(task: Task, what: &str, offsets: &[f64], noise: ResetNoise) {
    let n = offsets.len() as f64;
    let mean = offsets.iter().sum::<f64>() / n;
    let std = (offsets.iter().map(|o| (o - mean).powi(2)).sum::<f64>() / n).sqrt();
    let (expected_std, bound) = match noise {
        ResetNoise::Uniform(scale) => (scale / 3f64.sqrt(), Some(scale)),
        ResetNoise::Normal(scale) => (scale, None),
    };
    assert!((std / expected_std - 1.0).abs() < 0.05, "{task} {what}: std {std} vs {expected_std}");
    assert!(mean.abs() < 5.0 * expected_std / n.sqrt(), "{task} {what}: mean {mean}");
    if let Some(bound) = bound {
        assert!(offsets.iter().all(|o| (-bound..bound).contains(o)), "{task} {what}: outside [-{bound}, {bound})");
        let max = offsets.iter().fold(0.0f64, |m, o| m.max(o.abs()));
        assert!(max > 0.95 * bound, "{task} {what}: support not covered (max |offset| {max})");
    } else {
        assert!(offsets.iter().any(|o| o.abs() > 2.5 * expected_std), "{task} {what}: no normal tails");
    }
}

#[test]
fn reset_noise_has_gymnasiums_distributions() {
    for task in Task::ALL {
        let (qpos_noise, qvel_noise) = reset_noise(task);
        let (qpos, qvel) = reset_offsets(task, 2000);
        check_distribution(task, "qpos", &qpos, qpos_noise);
        check_distribution(task, "qvel", &qvel, qvel_noise);
    }
}

#[test]
fn a_seed_fixes_the_reset_and_an_unseeded_reset_continues_the_stream() {
    let (mut a, mut b) = (Env::new(Task::Hopper).unwrap(), Env::new(Task::Hopper).unwrap());
    a.reset(Some(42));
    b.reset(Some(42));
    assert_eq!(a.qpos(), b.qpos());
    let first = a.qpos().to_vec();
    a.reset(None);
    assert_ne!(a.qpos(), &first[..]);
    b.reset(Some(43));
    assert_ne!(b.qpos(), &first[..]);
}

#[test]
fn bad_input_is_an_error_that_names_the_problem() {
    let mut env = Env::new(Task::HalfCheetah).unwrap();
    let mut obs = vec![0.0; 17];
    let err = env.step(&[0.0; 5], &mut obs).unwrap_err();
    assert_eq!(err.to_string(), "HalfCheetah-v5: action has 5 values, the task takes 6");
    let err = env.step(&[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0], &mut obs).unwrap_err();
    assert_eq!(err.to_string(), "HalfCheetah-v5: action[2] is NaN, not a finite number");
    let err = env.step(&[0.0; 6], &mut [0.0; 3]).unwrap_err();
    assert!(matches!(err, EnvError::ObservationDim { expected: 17, got: 3, .. }));
    let err = env.set_state(&[0.0; 3], &[0.0; 9]).unwrap_err();
    assert!(err.to_string().contains("the model has 9 and 9"), "{err}");
    // A rejected action leaves the env usable.
    env.step(&[0.0; 6], &mut obs).unwrap();
}

#[test]
fn stepping_after_the_end_is_refused_until_reset() {
    let mut env = Env::new(Task::InvertedPendulum).unwrap();
    env.reset(Some(0));
    let mut obs = vec![0.0; 4];
    let mut steps = 0;
    while !env.step(&[3.0], &mut obs).unwrap().done() {
        steps += 1;
        assert!(steps < 1000, "never terminated");
    }
    assert!(matches!(env.step(&[0.0], &mut obs), Err(EnvError::EpisodeOver { .. })));
    env.reset(None);
    env.step(&[0.0], &mut obs).unwrap();
}

#[test]
fn physics_steps_match_task_steps_and_go_on_past_the_end() {
    let (mut task_env, mut robot) = (Env::new(Task::Hopper).unwrap(), Env::new(Task::Hopper).unwrap());
    task_env.reset(Some(4));
    robot.reset(Some(4));
    let (mut obs, mut robot_obs) = (vec![0.0; 11], vec![0.0; 11]);
    let mut steps = 0;
    while !task_env.step(&[1.0, -1.0, 1.0], &mut obs).unwrap().done() {
        robot.step_physics(&[1.0, -1.0, 1.0]).unwrap();
        robot.observe(&mut robot_obs).unwrap();
        assert_eq!(obs, robot_obs, "step {steps}");
        steps += 1;
        assert!(steps < 1000, "a full-force hopper falls");
    }
    for _ in 0..10 {
        robot.step_physics(&[0.0; 3]).unwrap();
    }
    assert!(matches!(robot.step_physics(&[0.0]), Err(EnvError::ActionDim { .. })));
}

#[test]
fn out_of_range_actions_are_clamped_but_cost_their_raw_value() {
    let (mut at_limit, mut beyond) = (Env::new(Task::HalfCheetah).unwrap(), Env::new(Task::HalfCheetah).unwrap());
    at_limit.reset(Some(3));
    beyond.reset(Some(3));
    let (mut obs_a, mut obs_b) = (vec![0.0; 17], vec![0.0; 17]);
    let a = at_limit.step(&[1.0; 6], &mut obs_a).unwrap();
    let b = beyond.step(&[2.0; 6], &mut obs_b).unwrap();
    assert_eq!(obs_a, obs_b, "MuJoCo clamps ctrl to the ctrlrange");
    assert!((a.reward_terms[1] - -0.6).abs() < 1e-12 && (b.reward_terms[1] - -2.4).abs() < 1e-12);
}

#[test]
fn truncates_at_1000_steps() {
    let mut env = Env::new(Task::HalfCheetah).unwrap();
    let mut obs = vec![0.0; 17];
    for step in 1..=1000 {
        let info = env.step(&[0.1; 6], &mut obs).unwrap();
        assert_eq!(info.truncated, step == 1000, "step {step}");
        assert!(!info.terminated);
    }
}

/// The vector env steps each copy exactly as a lone env would, auto-resetting in the same step,
/// on its threads and in the caller's alike (it switches every 50 steps here).
#[test]
fn the_vector_env_matches_lone_envs_including_auto_resets() {
    let (task, copies, steps) = (Task::Hopper, 3, 400);
    let mut vector = VecEnv::new(task, copies, 2).unwrap();
    let mut lone: Vec<Env> = (0..copies).map(|_| Env::new(task).unwrap()).collect();
    vector.reset(Some(100));
    for (i, env) in lone.iter_mut().enumerate() {
        env.reset(Some(100 + i as u64));
    }
    let (obs_dim, act_dim) = (vector.spec().observation_dim(), vector.spec().action_dim());
    let mut obs = vec![0.0; obs_dim];
    let mut resets = 0;
    for t in 0..steps {
        let actions: Vec<f64> = (0..copies * act_dim).map(|k| ((t * 7 + k * 13) % 17) as f64 / 8.0 - 1.0).collect();
        vector.set_parallel(t / 50 % 2 == 0);
        assert_eq!(vector.threads_in_use(), if t / 50 % 2 == 0 { 2 } else { 1 });
        let result = vector.step(&actions).unwrap().clone();
        for (i, env) in lone.iter_mut().enumerate() {
            let info = env.step(&actions[i * act_dim..(i + 1) * act_dim], &mut obs).unwrap();
            assert_eq!(result.infos[i], info, "copy {i} step {t}");
            let row = i * obs_dim..(i + 1) * obs_dim;
            if info.done() {
                assert_eq!(result.final_observations[row.clone()], obs[..], "copy {i} step {t}: final observation");
                env.reset(None);
                env.observe(&mut obs).unwrap();
                resets += 1;
            }
            assert_eq!(result.observations[row], obs[..], "copy {i} step {t}: observation");
        }
    }
    assert!(resets >= copies, "only {resets} auto-resets in {steps} steps");
    let err = vector.step(&[0.0; 2]).unwrap_err();
    assert!(matches!(err, EnvError::ActionDim { expected: 9, got: 2, .. }));
}

/// A deterministic, state-dependent action sequence, so trajectories diverge if anything differs.
fn wobble(step: usize, observation: &[f64], action: &mut [f64]) {
    for (j, a) in action.iter_mut().enumerate() {
        *a = ((step * 7 + j * 3) as f64 * 0.37).sin() * 0.9 + 0.05 * observation[j % observation.len()];
    }
}

fn run_vec(env: &mut VecEnv, steps: usize) -> Vec<f64> {
    let act_dim = env.spec().action_dim();
    let mut actions = vec![0.0; env.num_envs() * act_dim];
    let mut trace = Vec::new();
    for step in 0..steps {
        let observations = env.observations().to_vec();
        let obs_dim = env.spec().observation_dim();
        for (row, chunk) in actions.chunks_mut(act_dim).enumerate() {
            wobble(step, &observations[row * obs_dim..(row + 1) * obs_dim], chunk);
        }
        let out = env.step(&actions).unwrap();
        trace.extend_from_slice(&out.observations);
        trace.extend(out.infos.iter().map(|i| i.reward));
    }
    trace
}

#[test]
fn a_restored_snapshot_continues_bit_for_bit_through_contacts_and_auto_resets() {
    // Hopper falls and auto-resets within a few hundred steps, so the reset-noise stream is covered.
    for task in [Task::Hopper, Task::Ant] {
        let mut original = VecEnv::new(task, 3, 1).unwrap();
        original.reset(Some(11));
        run_vec(&mut original, 150);
        let snapshot = original.snapshot();
        let json = serde_json::to_string(&snapshot).unwrap();
        let expected = run_vec(&mut original, 400);

        let mut resumed = VecEnv::new(task, 3, 1).unwrap();
        resumed.reset(Some(999));
        resumed.restore(&serde_json::from_str(&json).unwrap()).unwrap();
        let actual = run_vec(&mut resumed, 400);
        let first_difference = actual.iter().zip(&expected).position(|(a, e)| a.to_bits() != e.to_bits());
        assert_eq!(first_difference, None, "{task}: resumed trajectory differs (of {} values)", expected.len());
    }
}

#[test]
fn a_snapshot_of_another_task_or_size_is_refused() {
    let mut hopper = VecEnv::new(Task::Hopper, 2, 1).unwrap();
    let cheetah = VecEnv::new(Task::HalfCheetah, 2, 1).unwrap();
    let err = hopper.restore(&cheetah.snapshot()).unwrap_err();
    assert!(matches!(err, EnvError::SnapshotMismatch { .. }), "{err}");
    assert!(err.to_string().contains("HalfCheetah-v5"), "{err}");
    let three = VecEnv::new(Task::Hopper, 3, 1).unwrap();
    assert!(matches!(hopper.restore(&three.snapshot()).unwrap_err(), EnvError::SnapshotCopies { .. }));
}
