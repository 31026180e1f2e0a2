//! `wgail-operator`: the operator node.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "wgail-operator",
    version,
    about = "Drive a streaming sim like an imperfect teleoperator, with a PPO checkpoint's skill."
)]
struct Cli {
    #[command(flatten)]
    operator: wgail_operator_node::OperatorArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    wgail_ros::init_logging();
    let args = Cli::parse().operator;
    match wgail_operator_node::run(args, wgail_ros::shutdown_signal()).await {
        Ok(summary) => {
            println!("{summary}");
            std::process::ExitCode::SUCCESS
        }
        Err(err) => {
            eprintln!("wgail-operator: error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
