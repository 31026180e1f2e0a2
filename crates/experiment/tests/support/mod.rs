#![allow(dead_code)] // each test file uses a part of it
//! Demonstration bags for the trainer's tests, written with the bag library from in-process
//! episodes: what the recorder would write from the sim node, without the DDS round trip.

use std::path::{Path, PathBuf};

use wgail_bag::qos::{Durability, History, Reliability};
use wgail_bag::{BagWriter, QosProfile, SplitPolicy, Stamps};
use wgail_envs::{Env, Task};
use wgail_msgs::{EnvSpec, EpisodeEvent, StepRecord};
use wgail_rl::config::PpoConfig;

/// The action an operator takes for an observation.
pub type Act<'a> = Box<dyn Fn(&[f64]) -> Vec<f64> + 'a>;

pub struct Operator<'a> {
    pub name: &'a str,
    pub confidence: f64,
    pub demos: usize,
    pub steps: usize,
    pub act: Act<'a>,
}

/// Writes one bag holding every operator's demonstrations of `task`, seeded `seed`, `seed + 1`, ….
pub fn write_bag(dir: &Path, task: Task, operators: &[Operator], seed: u64) -> PathBuf {
    let qos = [QosProfile::new(Reliability::Reliable, Durability::Volatile, History::KeepLast, 1000)];
    let mut bag = BagWriter::create(dir, SplitPolicy::default()).unwrap();
    let spec_topic = bag.add_topic::<EnvSpec>("/sim0/env_spec", &qos).unwrap();
    let events = bag.add_topic::<EpisodeEvent>("/sim0/episode_events", &qos).unwrap();
    let records = bag.add_topic::<StepRecord>("/sim0/step_record", &qos).unwrap();
    let mut clock = 1u64;
    let mut stamps = || {
        clock += 1;
        Stamps { log_time: clock, publish_time: clock }
    };
    bag.write(spec_topic, stamps(), &EnvSpec { task: task.id().into(), ..Default::default() }).unwrap();
    let mut env = Env::new(task).unwrap();
    let mut observation = vec![0.0; env.spec().observation_dim()];
    let mut next_seed = seed;
    for operator in operators {
        for k in 0..operator.demos {
            let demo_id = format!("{}-{:08x}", operator.name, next_seed);
            let event = |kind| EpisodeEvent {
                kind,
                demo_id: demo_id.clone(),
                operator_name: operator.name.into(),
                has_confidence: true,
                confidence: operator.confidence,
                ..Default::default()
            };
            bag.write(events, stamps(), &event(EpisodeEvent::START)).unwrap();
            env.reset(Some(next_seed));
            env.observe(&mut observation).unwrap();
            for step in 0..operator.steps {
                let action = (operator.act)(&observation);
                let before = observation.clone();
                let info = env.step(&action, &mut observation).unwrap();
                let record = StepRecord {
                    demo_id: demo_id.clone(),
                    step: step as u64,
                    observation: before,
                    action_commanded: action.clone(),
                    action_applied: action,
                    reward: info.reward,
                    x_position: info.x_position,
                    terminated: info.terminated,
                    truncated: info.truncated,
                    ..Default::default()
                };
                bag.write(records, stamps(), &record).unwrap();
                if info.done() {
                    break;
                }
            }
            bag.write(events, stamps(), &event(EpisodeEvent::END)).unwrap();
            let _ = k;
            next_seed += 1;
        }
    }
    bag.finish().unwrap();
    dir.to_owned()
}

/// The repository root, for the shipped experts.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// A small PPO on Hopper for the trainer's tests: 2 copies of 64 steps per update, 2 epochs,
/// one evaluation episode every 512 steps.
pub fn small_ppo(seed: u64, total_steps: u64) -> PpoConfig {
    PpoConfig {
        task: Task::Hopper,
        seed,
        total_steps,
        num_envs: 2,
        steps_per_env: 64,
        minibatch_size: 64,
        epochs: 2,
        eval_interval_steps: 512,
        eval_episodes: 1,
        ..PpoConfig::default()
    }
}
