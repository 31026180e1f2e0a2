//! `wgail-trainer`: the trainer node.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "wgail-trainer",
    version,
    about = "Weighted GAIL on demonstration bags, with the weights published on /wgail/demo_weights."
)]
struct Cli {
    #[command(flatten)]
    trainer: wgail_trainer_node::args::TrainerArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    // SAFETY: first thing in main, before any thread touches MuJoCo.
    unsafe { wgail_envs::route_mujoco_messages_to_log() };
    wgail_ros::init_logging();
    let args = Cli::parse().trainer;
    match wgail_trainer_node::node::run(args, wgail_ros::shutdown_signal(), |_| {}).await {
        Ok((summary, run)) => {
            println!("{}", serde_json::to_string_pretty(&summary).unwrap_or_default());
            println!("run: {}", run.display());
            std::process::ExitCode::SUCCESS
        }
        Err(err) => {
            eprintln!("wgail-trainer: error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
