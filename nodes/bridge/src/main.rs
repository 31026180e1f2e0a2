//! `wgail-bridge`: the robot bridge node.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "wgail-bridge",
    version,
    about = "Serve a ros2_control robot as the streaming interface, with its safety rules."
)]
struct Cli {
    #[command(flatten)]
    bridge: wgail_bridge_node::BridgeArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    wgail_ros::init_logging();
    let args = Cli::parse().bridge;
    match wgail_bridge_node::run(args, wgail_ros::shutdown_signal()).await {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("wgail-bridge: error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
