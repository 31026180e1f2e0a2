//! `wgail bag`: look into demonstration bags.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use wgail_bag::{recover, BagSummary, ReadMode};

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
        Command::Recover { crashed, output } => {
            let summary = recover(&crashed, &output)?;
            for warning in &summary.warnings {
                println!("warning: {warning}");
            }
            println!("recovered {} messages from {} file(s) into {}", summary.messages, summary.files_read, output.display());
        }
    }
    Ok(())
}
