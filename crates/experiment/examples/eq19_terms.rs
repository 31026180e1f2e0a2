//! The two terms of Eq. 19 per operator at a trainer checkpoint (`wgail_experiment::eq19`), as
//! `wgail report RUN --terms` prints them, for any checkpoint and bags.
//!
//! cargo run --release -p wgail-experiment --example eq19_terms -- [--pairs OUT.jsonl] CHECKPOINT BAG...
//!
//! `--pairs` also writes every pair's terms, with its operator and its step within its
//! demonstration, to say where in a demonstration a term parts the operators.

use std::io::Write;
use std::path::PathBuf;

use wgail_experiment::eq19::Eq19Terms;
use wgail_experiment::run::Trainer;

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
    let terms = Eq19Terms::of(&Trainer::resume(checkpoint.as_ref(), &bags, None, None)?)?;
    if let Some(path) = &pairs_out {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        for pair in &terms.pairs {
            writeln!(out, "{}", serde_json::to_string(pair)?)?;
        }
        out.flush()?;
    }
    print!("{checkpoint}: {}", terms.table());
    Ok(())
}
