//! How a skill copes with late commands, in-process: each episode's first `ZEROS` steps apply
//! the zero action (what a streaming sim applies when step 0's command misses the timeout), and
//! then every `EVERY`-th step holds the previous action (a command that came after the step).
//!
//! cargo run --release -p wgail-rl --example late_commands -- CHECKPOINT EPISODES STEPS ZEROS EVERY [sampled]
//! (EVERY 0: no held steps after the first ones). Episodes start from the evaluation seeds. The
//! skill acts with its mean action, or with `sampled`, draws from its Gaussian (seed 0), as an
//! operator does by default.

use std::path::Path;

use anyhow::{bail, Context as _, Result};
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use wgail_envs::Env;
use wgail_rl::eval::EVAL_SEED_BASE;
use wgail_rl::skill::Skill;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (sampled, args) = match args.split_last() {
        Some((last, rest)) if last == "sampled" => (true, rest),
        _ => (false, args.as_slice()),
    };
    let [checkpoint, episodes, steps, zeros, every] = args else {
        bail!("usage: late_commands CHECKPOINT EPISODES STEPS ZEROS EVERY [sampled]");
    };
    let number =
        |name: &str, text: &str| text.parse::<u64>().with_context(|| format!("{name} {text:?} is not a whole number"));
    let (episodes, steps, zeros, every) =
        (number("EPISODES", episodes)?, number("STEPS", steps)?, number("ZEROS", zeros)?, number("EVERY", every)?);
    if episodes == 0 || steps == 0 {
        bail!("EPISODES and STEPS must be at least 1");
    }
    let skill = Skill::load_latest(Path::new(checkpoint))?;
    let mut env = Env::new(skill.task)?;
    let (observation_dim, action_dim) = (env.spec().observation_dim(), env.spec().action_dim());

    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut sample = vec![0.0f32; action_dim];
    let mut results = Vec::new();
    for k in 0..episodes {
        env.reset(Some(EVAL_SEED_BASE + k));
        let mut observation = vec![0.0; observation_dim];
        env.observe(&mut observation)?;
        let (mut applied, mut episode_return, mut final_x, mut terminated) = (vec![0.0; action_dim], 0.0, 0.0, false);
        for t in 0..steps {
            let held = t < zeros || (every > 0 && (t - zeros) % every == every - 1);
            if !held && sampled {
                skill.policy.sample_normalized(&skill.policy.normalizer.normalize(&observation), &mut rng, &mut sample);
                skill.policy.clip_into(&sample, &mut applied);
            } else if !held {
                applied = skill.policy.mean_action(&observation);
            }
            let info = env.step(&applied, &mut observation)?;
            episode_return += info.reward;
            final_x = info.x_position;
            if info.done() {
                terminated = info.terminated;
                break;
            }
        }
        results.push((episode_return, final_x, terminated));
    }
    let mut returns: Vec<f64> = results.iter().map(|r| r.0).collect();
    returns.sort_by(f64::total_cmp);
    let quantile = |q: f64| returns[((returns.len() - 1) as f64 * q).round() as usize];
    let still = results.iter().filter(|r| r.1.abs() < 1.0).count();
    let terminated = results.iter().filter(|r| r.2).count();
    let then = if every > 0 { format!("then 1 step in {every} held") } else { "then none held".into() };
    let acting = if sampled { "sampled" } else { "mean" };
    println!(
        "{checkpoint} ({acting} action): {episodes} episodes of {steps} steps, {zeros} zero step(s) first, {then}: \
         return min {:.1} / p10 {:.1} / median {:.1}; {still} ended within 1 m of x = 0; {terminated} terminated",
        quantile(0.0),
        quantile(0.1),
        quantile(0.5)
    );
    Ok(())
}
