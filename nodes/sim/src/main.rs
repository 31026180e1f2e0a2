//! `wgail-sim`: the sim node.

use clap::Parser;

#[derive(Parser)]
#[command(name = "wgail-sim", version, about = "Serve one MuJoCo environment over ROS 2 (streaming or lockstep).")]
struct Cli {
    #[command(flatten)]
    sim: wgail_sim_node::SimArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    // SAFETY: first thing in main, before any thread touches MuJoCo.
    unsafe { wgail_envs::route_mujoco_messages_to_log() };
    wgail_ros::init_logging();
    let args = Cli::parse().sim;
    match wgail_sim_node::run(args, wgail_ros::shutdown_signal()).await {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("wgail-sim: error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
