//! What a T-REX or D-REX run's learned reward says of whole episodes, beside their env return,
//! as the T-REX paper checks a learned reward against the true one: per operator over the
//! demonstrations, and over episodes of any policies (the run's own, the experts).
//!
//! cargo run --release -p wgail-experiment --example learned_reward_check -- CHECKPOINT BAG... [--policy DIR]... [--steps-out FILE]
//!
//! Each policy acts by its mean action for 3 episodes, from seeds of their own. The learned
//! reward is shown per step, without the control cost PPO's reward subtracts; that cost is
//! shown apart, at the run's weight. `--steps-out` writes each policy's steps as JSON lines
//! (policy, observation, action), for scoring them with another reward.

use std::io::Write;
use std::path::PathBuf;

use tch::Tensor;
use wgail_envs::Env;
use wgail_experiment::run::Trainer;
use wgail_rl::skill::Skill;

const EPISODES: u64 = 3;
/// Clear of the training and evaluation seeds.
const SEED_BASE: u64 = 3_000_000;

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let usage = "usage: learned_reward_check CHECKPOINT BAG... [--policy DIR]... [--steps-out FILE]";
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut steps_out = match args.iter().position(|a| a == "--steps-out") {
        Some(i) if i + 1 < args.len() => {
            let path = args.remove(i + 1);
            let file = std::fs::File::create(&path).map_err(|e| format!("--steps-out {path}: {e}"))?;
            Some(std::io::BufWriter::new(file))
        }
        Some(_) => return Err(usage.into()),
        None => None,
    };
    args.retain(|a| a != "--steps-out");
    let split = args.iter().position(|a| a == "--policy").unwrap_or(args.len());
    let [checkpoint, bags @ ..] = &args[..split] else { return Err(usage.into()) };
    let policies: Vec<&String> = args[split..].iter().filter(|a| *a != "--policy").collect();
    let bags: Vec<PathBuf> = bags.iter().map(PathBuf::from).collect();
    let trainer = Trainer::resume(checkpoint.as_ref(), &bags, None, None)?;
    let reward = trainer.learned_reward.as_ref().ok_or("the checkpoint is not a T-REX or D-REX run's")?;
    let weight = reward.control_cost_weight();
    let demos = &trainer.data.demos;
    let (observations, actions) =
        (demos.observation_tensor(wgail_rl::Device::Cpu), demos.action_tensor(wgail_rl::Device::Cpu));
    let per_row = wgail_rl::inference::to_vec_f32(&reward.of_steps(&observations, &actions));

    println!(
        "{checkpoint}: the learned reward per step (without the control cost), and the control cost at w = {weight}\n"
    );
    println!("| source | episodes | steps | learned reward per step | control cost per step | env return | final x |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let mut operators: Vec<&str> = demos.demos.iter().map(|d| d.operator_name.as_str()).collect();
    operators.sort();
    operators.dedup();
    for operator in operators {
        let rows: Vec<usize> = (0..per_row.len())
            .filter(|&row| demos.demos[demos.demo_of_pair[row] as usize].operator_name == operator)
            .collect();
        let learned: Vec<f64> = rows.iter().map(|&row| f64::from(per_row[row])).collect();
        let cost: Vec<f64> = rows
            .iter()
            .map(|&row| {
                let action = &demos.actions[row * demos.action_dim..(row + 1) * demos.action_dim];
                reward.control_cost(action.iter().map(|&a| f64::from(a)))
            })
            .collect();
        let episodes = demos.demos.iter().filter(|d| d.operator_name == operator).count();
        println!(
            "| demonstrations of {operator} | {episodes} | {} | {:.3} | {:.3} | - | - |",
            rows.len(),
            mean(&learned),
            mean(&cost)
        );
    }

    for dir in policies {
        let skill = Skill::load_latest(dir.as_ref())?;
        let mut env = Env::new(skill.task)?;
        let dim = env.spec().observation_dim();
        let (mut observations, mut actions, mut costs, mut returns, mut final_x) =
            (vec![], vec![], vec![], vec![], vec![]);
        let mut observation = vec![0.0; dim];
        for episode in 0..EPISODES {
            env.reset(Some(SEED_BASE + episode));
            env.observe(&mut observation)?;
            let mut total = 0.0;
            loop {
                observations.extend(observation.iter().map(|&x| x as f32));
                let action = skill.policy.mean_action(&observation);
                costs.push(reward.control_cost(action.iter().copied()));
                actions.extend(action.iter().map(|&a| a as f32));
                if let Some(out) = steps_out.as_mut() {
                    let line = serde_json::json!({"policy": dir, "observation": observation, "action": action});
                    writeln!(out, "{line}")?;
                }
                let info = env.step(&action, &mut observation)?;
                total += info.reward;
                if info.done() {
                    final_x.push(info.x_position);
                    break;
                }
            }
            returns.push(total);
        }
        let observations = Tensor::from_slice(&observations).view([-1, dim as i64]);
        let actions = Tensor::from_slice(&actions).view([observations.size()[0], -1]);
        let learned: Vec<f64> = wgail_rl::inference::to_vec_f32(&reward.of_steps(&observations, &actions))
            .into_iter()
            .map(f64::from)
            .collect();
        println!(
            "| policy {dir} | {EPISODES} | {} | {:.3} | {:.3} | {:.1} | {:.2} |",
            learned.len(),
            mean(&learned),
            mean(&costs),
            mean(&returns),
            mean(&final_x)
        );
    }
    Ok(())
}
