//! `wgail-policy`: the policy node.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "wgail-policy",
    version,
    about = "Drive a streaming sim or a robot bridge with a trained policy, and evaluate it."
)]
struct Cli {
    #[command(flatten)]
    policy: wgail_policy_node::PolicyArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    wgail_ros::init_logging();
    let args = Cli::parse().policy;
    match wgail_policy_node::run(args, wgail_ros::shutdown_signal()).await {
        Ok(evaluation) => {
            println!("{evaluation}");
            std::process::ExitCode::SUCCESS
        }
        Err(err) => {
            eprintln!("wgail-policy: error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
