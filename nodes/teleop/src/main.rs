//! `wgail-teleop`: the teleop node.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "wgail-teleop",
    version,
    about = "Mark demonstrations, and command the robot, from a gamepad (sensor_msgs/Joy)."
)]
struct Cli {
    #[command(flatten)]
    teleop: wgail_teleop_node::TeleopArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    wgail_ros::init_logging();
    let args = Cli::parse().teleop;
    match wgail_teleop_node::run(args, wgail_ros::shutdown_signal()).await {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("wgail-teleop: error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
