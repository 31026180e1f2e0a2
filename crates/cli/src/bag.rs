//! `wgail bag`: look into demonstration bags.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use std::collections::BTreeSet;

use wgail_bag::weights::WeightsFile;
use wgail_bag::{filter, merge, recover, BagSummary, ReadMode, Selection};

#[derive(Subcommand)]
pub enum Command {
    /// Topics, message counts, demonstrations per operator, and durations of each bag.
    Info {
        /// Bag directories (with metadata.yaml) or single .mcap files.
        #[arg(required = true)]
        bags: Vec<PathBuf>,
        /// Read what can be read of damaged bags, and say what was left out.
        #[arg(long)]
        salvage: bool,
    },
    /// Write one bag holding every message of several (e.g. a Stage bag from per-checkpoint bags).
    Merge {
        #[arg(required = true, num_args = 2..)]
        bags: Vec<PathBuf>,
        #[arg(long, short)]
        output: PathBuf,
    },
    /// Write a new bag that keeps or drops demonstrations, by id or by their learned weight.
    Filter {
        bag: PathBuf,
        #[arg(long, short)]
        output: PathBuf,
        /// Keep only these demonstrations.
        #[arg(long, value_name = "DEMO_ID", conflicts_with_all = ["drop", "weights"])]
        keep: Vec<String>,
        /// Drop these demonstrations.
        #[arg(long, value_name = "DEMO_ID", conflicts_with = "weights")]
        drop: Vec<String>,
        /// A weights file (JSON Lines, as the trainer writes it): keep the demonstrations whose
        /// mean weight is at least --min-mean-weight.
        #[arg(long, requires = "min_mean_weight")]
        weights: Option<PathBuf>,
        #[arg(long)]
        min_mean_weight: Option<f64>,
    },
    /// Rewrite a crashed recording (a bag directory or .mcap file with no summary) into a
    /// valid bag holding every message that was flushed.
    Recover {
        /// The crashed bag directory or .mcap file.
        crashed: PathBuf,
        /// The new bag directory to write.
        #[arg(long, short)]
        output: PathBuf,
    },
}

pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Info { bags, salvage } => {
            let mode = if salvage { ReadMode::Salvage } else { ReadMode::Strict };
            for (i, bag) in bags.iter().enumerate() {
                if i > 0 {
                    println!();
                }
                print!("{}", BagSummary::of(bag, mode)?);
            }
        }
        Command::Merge { bags, output } => {
            let messages = merge(&bags, &output)?;
            println!("merged {} bags, {messages} messages, into {}", bags.len(), output.display());
        }
        Command::Filter { bag, output, keep, drop, weights, min_mean_weight } => {
            let selection = if let Some(weights) = weights {
                let threshold = min_mean_weight.expect("clap requires it");
                let means = WeightsFile::read(&weights)?.mean_weights();
                Selection::Keep(means.into_iter().filter(|(_, w)| *w >= threshold).map(|(id, _)| id).collect())
            } else if !keep.is_empty() {
                Selection::Keep(keep.into_iter().collect())
            } else if !drop.is_empty() {
                Selection::Drop(drop.into_iter().collect::<BTreeSet<_>>())
            } else {
                anyhow::bail!("say which demonstrations to keep: --keep, --drop, or --weights with --min-mean-weight");
            };
            let summary = filter(&bag, &output, &selection)?;
            println!(
                "kept {} demonstrations, dropped {}: {} messages into {}",
                summary.kept.len(),
                summary.dropped.len(),
                summary.messages,
                output.display()
            );
        }
        Command::Recover { crashed, output } => {
            let summary = recover(&crashed, &output)?;
            for warning in &summary.warnings {
                println!("warning: {warning}");
            }
            println!(
                "recovered {} messages from {} file(s) into {}",
                summary.messages,
                summary.files_read,
                output.display()
            );
        }
    }
    Ok(())
}
