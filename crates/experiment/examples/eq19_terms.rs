//! The two terms of Eq. 19 per operator at a trainer checkpoint (`wgail_experiment::eq19`), as
//! `wgail report RUN --terms` prints them, for any checkpoint and bags.
//!
//! cargo run --release -p wgail-experiment --example eq19_terms -- [--json] [--pairs OUT.jsonl] CHECKPOINT BAG...
//!
//! `--json` prints the figures as one JSON object instead of the table (`scripts/eq19_probe.py`
//! reads it). `--pairs` also writes every pair's terms, with its operator and its step within
//! its demonstration, to say where in a demonstration a term parts the operators.

use std::io::Write;
use std::path::PathBuf;

use wgail_experiment::eq19::Eq19Terms;
use wgail_experiment::run::Trainer;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let usage = "usage: eq19_terms [--json] [--pairs OUT.jsonl] CHECKPOINT BAG...";
    let mut args = std::env::args().skip(1).peekable();
    let (mut json, mut pairs_out) = (false, None);
    while let Some(flag) = args.next_if(|a| a.starts_with("--")) {
        match flag.as_str() {
            "--json" => json = true,
            "--pairs" => pairs_out = Some(PathBuf::from(args.next().ok_or(usage)?)),
            _ => return Err(format!("unknown option {flag}; {usage}").into()),
        }
    }
    let args: Vec<String> = args.collect();
    let [checkpoint, bags @ ..] = &args[..] else { return Err(usage.into()) };
    let bags: Vec<PathBuf> = bags.iter().map(PathBuf::from).collect();
    let terms = Eq19Terms::of(&Trainer::resume(checkpoint.as_ref(), &bags, None, None)?)?;
    if let Some(path) = &pairs_out {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        for pair in &terms.pairs {
            writeln!(out, "{}", serde_json::to_string(pair)?)?;
        }
        out.flush()?;
    }
    if json {
        println!("{}", serde_json::to_string(&terms)?);
    } else {
        print!("{checkpoint}: {}", terms.table());
    }
    Ok(())
}
