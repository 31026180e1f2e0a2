//! The two terms of Eq. 19 per operator, at a trainer checkpoint: the mean over each operator's
//! pairs of log π_θ(a|s) and of −logit D(s,a), and of their sum over β + 1, the log-weight.
//! Where the weights rank operators unexpectedly, this says which term does it; the per-pair AUC
//! of each term alone says which one mixes the most confident operator's pairs with the rest.
//!
//! cargo run --release -p wgail-experiment --example eq19_terms -- [--pairs OUT.jsonl] CHECKPOINT BAG...
//!
//! `--pairs` also writes every pair's terms, with its operator and its step within its
//! demonstration, to say where in a demonstration a term parts the operators.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;

use wgail_experiment::run::Trainer;
use wgail_experiment::summary::best_operator_auc;
use wgail_rl::inference::to_vec_f32;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let pairs_out = match args.first().map(String::as_str) {
        Some("--pairs") if args.len() > 1 => Some(PathBuf::from(args.drain(..2).nth(1).unwrap_or_default())),
        _ => None,
    };
    let [checkpoint, bags @ ..] = &args[..] else {
        return Err("usage: eq19_terms [--pairs OUT.jsonl] CHECKPOINT BAG...".into());
    };
    let bags: Vec<PathBuf> = bags.iter().map(PathBuf::from).collect();
    let trainer = Trainer::resume(checkpoint.as_ref(), &bags, None, None)?;
    let gail = trainer.gail.as_ref().ok_or("a BC run has no discriminator")?;
    let learner = &trainer.learner;
    let log_pi = to_vec_f32(&gail.demo_log_probs(&learner.net, &learner.observation_normalizer));
    let logits = to_vec_f32(&gail.demo_logits());
    let beta = trainer.config.beta;
    if let Some(path) = &pairs_out {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        let mut step_in_demo = vec![0usize; gail.demos.demos.len()];
        for (pair, &demo) in gail.demos.demo_of_pair.iter().enumerate() {
            let info = &gail.demos.demos[demo as usize];
            let step = step_in_demo[demo as usize];
            step_in_demo[demo as usize] += 1;
            writeln!(
                out,
                r#"{{"operator":"{}","demo_id":"{}","step":{step},"log_pi":{},"neg_logit_d":{}}}"#,
                info.operator_name, info.demo_id, log_pi[pair], -logits[pair]
            )?;
        }
        out.flush()?;
    }
    let mut by_operator: BTreeMap<&str, (f64, f64, usize)> = BTreeMap::new();
    for (pair, &demo) in gail.demos.demo_of_pair.iter().enumerate() {
        let entry = by_operator.entry(&gail.demos.demos[demo as usize].operator_name).or_default();
        entry.0 += f64::from(log_pi[pair]);
        entry.1 -= f64::from(logits[pair]);
        entry.2 += 1;
    }
    println!("{checkpoint} (β = {beta}), means over each operator's pairs:");
    println!("| operator | pairs | log π_θ(a|s) | −logit D(s,a) | log w = (sum)/(β+1) |");
    println!("|---|---:|---:|---:|---:|");
    for (operator, (log_pi, neg_logit, n)) in by_operator {
        let (log_pi, neg_logit) = (log_pi / n as f64, neg_logit / n as f64);
        println!("| {operator} | {n} | {log_pi:.2} | {neg_logit:.2} | {:.2} |", (log_pi + neg_logit) / (beta + 1.0));
    }
    let neg_logits: Vec<f64> = logits.iter().map(|&l| -f64::from(l)).collect();
    let log_pi: Vec<f64> = log_pi.iter().map(|&l| f64::from(l)).collect();
    let log_w: Vec<f64> = log_pi.iter().zip(&neg_logits).map(|(p, d)| p + d).collect();
    let auc = |scores: &[f64]| best_operator_auc(&gail.demos, scores).map_or("n/a".to_string(), |a| format!("{a:.3}"));
    println!(
        "per-pair AUC for the most confident operator against the rest: log π_θ alone {}, −logit D alone {}, log w {}",
        auc(&log_pi),
        auc(&neg_logits),
        auc(&log_w)
    );
    Ok(())
}
