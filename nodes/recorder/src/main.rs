//! `wgail-recorder`: the recorder node.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "wgail-recorder",
    version,
    about = "Record demonstrations from the ROS 2 graph into a rosbag2 MCAP bag."
)]
struct Cli {
    #[command(flatten)]
    recorder: wgail_recorder_node::RecorderArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    wgail_ros::init_logging();
    let args = Cli::parse().recorder;
    match wgail_recorder_node::run(args, wgail_ros::shutdown_signal()).await {
        Ok(summary) => {
            println!(
                "recorded {} of {} messages received into {} file(s); {} dropped",
                summary.written, summary.received, summary.files, summary.dropped
            );
            std::process::ExitCode::SUCCESS
        }
        Err(err) => {
            eprintln!("wgail-recorder: error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
