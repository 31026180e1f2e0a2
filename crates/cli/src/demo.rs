//! `wgail demo`: a person starts, ends and aborts demonstrations from a terminal. Each command
//! is one call to the recorder's `<ns>/mark_demo` service, answered once the event is in the bag.

use std::time::Duration;

use anyhow::Result;
use wgail_msgs::MarkDemoRequest;
use wgail_ros::DdsArgs;

#[derive(clap::Args)]
pub struct Target {
    /// The namespace the recorder records (the bridge's or the sim's).
    #[arg(long, default_value = "/robot0")]
    namespace: String,
    /// Seconds to wait for a recorder to serve <ns>/mark_demo.
    #[arg(long, default_value_t = 5.0)]
    wait: f64,
    #[command(flatten)]
    dds: DdsArgs,
}

#[derive(clap::Subcommand)]
pub enum Command {
    /// Start a demonstration: the environment resets into it, and the recorder marks its START.
    Start {
        /// Who demonstrates; the demonstration is named <operator>-<8 hex digits>.
        #[arg(long)]
        operator: String,
        /// How good the operator is, in [0, 1] (the confidence baseline reads it).
        #[arg(long)]
        confidence: Option<f64>,
        /// Free text, kept with the demonstration's START event.
        #[arg(long, default_value = "")]
        note: String,
        #[command(flatten)]
        target: Target,
    },
    /// End the open demonstration: it counts as a whole one.
    End {
        /// Free text, kept with the END event.
        #[arg(long, default_value = "")]
        note: String,
        #[command(flatten)]
        target: Target,
    },
    /// Abort the open demonstration: it is kept in the bag, marked aborted, and left out of training.
    Abort {
        /// What went wrong.
        #[arg(long, default_value = "")]
        note: String,
        #[command(flatten)]
        target: Target,
    },
}

pub fn run(command: Command) -> Result<()> {
    let (request, target) = match command {
        Command::Start { operator, confidence, note, target } => {
            let request = MarkDemoRequest {
                kind: MarkDemoRequest::START,
                operator_name: operator,
                has_confidence: confidence.is_some(),
                confidence: confidence.unwrap_or(0.0),
                note,
            };
            (request, target)
        }
        Command::End { note, target } => {
            (MarkDemoRequest { kind: MarkDemoRequest::END, note, ..Default::default() }, target)
        }
        Command::Abort { note, target } => {
            (MarkDemoRequest { kind: MarkDemoRequest::ABORT, note, ..Default::default() }, target)
        }
    };
    if !(target.wait.is_finite() && target.wait > 0.0) {
        anyhow::bail!("--wait {} must be a positive number of seconds", target.wait);
    }
    let kind = request.kind;
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let wait = Duration::from_secs_f64(target.wait);
    let response = runtime.block_on(wgail_streaming::mark_demo(&target.dds, &target.namespace, request, wait))?;
    let done = ["started", "ended", "aborted"][usize::from(kind)];
    println!("{done} {}", response.demo_id);
    Ok(())
}
