//! `wgail`: the command-line face of wgail-ros.

mod bag;
mod collect;
mod demo;
mod doctor;
mod launch;
mod msgs;
mod ppo;
mod security;
mod train;

use clap::{Parser, Subcommand};

/// Learn robot policies from imperfect demonstrations (WGAIL), on ROS 2.
#[derive(Parser)]
#[command(name = "wgail", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Bring up the nodes of a launch description (by default the demo, configs/demo.yaml) and
    /// bring them down on Ctrl-C; a node that dies is reported and the rest stop cleanly.
    Launch(launch::Args),
    /// Check that libtorch, MuJoCo, the task models and DDS work on this machine.
    Doctor(doctor::Args),
    /// Inspect the wgail_msgs interfaces and the standard ones the stack uses.
    #[command(subcommand)]
    Msgs(msgs::Command),
    /// Look into demonstration bags.
    #[command(subcommand)]
    Bag(bag::Command),
    /// Start, end or abort a person's demonstration, through the recorder (`wgail demo start
    /// --operator alice`, `wgail demo end`, `wgail demo abort --note "dropped the cup"`).
    #[command(subcommand)]
    Demo(demo::Command),
    /// SROS2: make a keystore and enclaves from a policy, and check an enclave's credentials.
    #[command(subcommand)]
    Security(security::Command),
    /// Run the recorder node: record demonstrations into a rosbag2 MCAP bag.
    Record(wgail_recorder_node::RecorderArgs),
    /// Run the sim node: one MuJoCo environment over ROS 2, streaming or in lockstep.
    Sim(wgail_sim_node::SimArgs),
    /// Run the bridge node: serve a ros2_control robot (configs/robots/) as the streaming
    /// interface, with bounds, a rate limit, a watchdog and an emergency stop.
    Bridge(wgail_bridge_node::BridgeArgs),
    /// Run the teleop node: a person's gamepad (sensor_msgs/Joy) marks demonstrations on the
    /// recorder and, with axes in its map (configs/teleop/), commands the robot.
    Teleop(wgail_teleop_node::TeleopArgs),
    /// Run the operator node: drive a streaming sim with a PPO checkpoint, imperfectly, like a teleoperator.
    Operate(wgail_operator_node::OperatorArgs),
    /// Record the paper's Stage 1, 2 and 3 demonstration bags from three checkpoints of a task.
    Collect(wgail_collect::CollectArgs),
    /// Train and evaluate policies on the env reward (the experts behind the operators): PPO, or
    /// TRPO with `algorithm: trpo` in the config (configs/trpo.yaml).
    #[command(subcommand)]
    Ppo(ppo::Command),
    /// Run the trainer node: weighted GAIL (or a baseline) on demonstration bags; the weights go
    /// out on /wgail/demo_weights.
    Train(wgail_trainer_node::args::TrainerArgs),
    /// Run the policy node: drive a streaming sim or a robot bridge with a trained checkpoint,
    /// within the bounds, and evaluate it.
    Drive(wgail_policy_node::PolicyArgs),
    /// Watch /wgail/demo_weights as a table, without ROS installed.
    Weights(train::WeightsArgs),
    /// Redraw a trainer run's plots and print its summary: the weights per operator, the
    /// evaluations, and where the bag, the checkpoints and the report are.
    Report {
        /// The run directory.
        run: std::path::PathBuf,
        /// The checkpoint of the skill the run imitates (the best operator's): judge the run
        /// against it, in plain words, and fail when it misses.
        #[arg(long, value_name = "CHECKPOINT")]
        skill: Option<std::path::PathBuf>,
        /// Also open the run's last checkpoint (or --checkpoint) on its bags and print Eq. 19's
        /// two terms per operator, log π_θ(a|s) and −logit D(s,a): which one the weights follow.
        #[arg(long)]
        terms: bool,
        /// The checkpoint for --terms, instead of the last one.
        #[arg(long, value_name = "DIR", requires = "terms")]
        checkpoint: Option<std::path::PathBuf>,
    },
}

/// Runs a node's future on a multi-threaded runtime until it ends.
fn run_node(node: impl std::future::Future<Output = anyhow::Result<()>>) -> anyhow::Result<()> {
    tokio::runtime::Builder::new_multi_thread().enable_all().build()?.block_on(node)
}

fn main() -> std::process::ExitCode {
    // SAFETY: first thing in main, before any thread touches MuJoCo.
    unsafe { wgail_envs::route_mujoco_messages_to_log() };
    wgail_ros::init_logging();
    let result = match Cli::parse().command {
        Command::Launch(args) => {
            return launch::run(args).unwrap_or_else(|err| {
                eprintln!("wgail: error: {err:#}");
                std::process::ExitCode::FAILURE
            })
        }
        Command::Doctor(args) => doctor::run(args),
        Command::Msgs(command) => msgs::run(command),
        Command::Bag(command) => bag::run(command),
        Command::Demo(command) => demo::run(command),
        Command::Security(command) => security::run(command),
        Command::Record(args) => run_node(async {
            let summary = wgail_recorder_node::run(args, wgail_ros::shutdown_signal()).await?;
            println!(
                "recorded {} of {} messages received into {} file(s); {} dropped",
                summary.written, summary.received, summary.files, summary.dropped
            );
            Ok(())
        }),
        Command::Sim(args) => run_node(wgail_sim_node::run(args, wgail_ros::shutdown_signal())),
        Command::Bridge(args) => run_node(wgail_bridge_node::run(args, wgail_ros::shutdown_signal())),
        Command::Teleop(args) => run_node(wgail_teleop_node::run(args, wgail_ros::shutdown_signal())),
        Command::Operate(args) => run_node(async {
            let summary = wgail_operator_node::run(args, wgail_ros::shutdown_signal()).await?;
            println!("{summary}");
            Ok(())
        }),
        Command::Drive(args) => run_node(async {
            let evaluation = wgail_policy_node::run(args, wgail_ros::shutdown_signal()).await?;
            println!("{evaluation}");
            Ok(())
        }),
        Command::Collect(args) => collect::run(args),
        Command::Ppo(command) => ppo::run(command),
        Command::Train(args) => train::train(args),
        Command::Weights(args) => train::watch(args),
        Command::Report { run, skill, terms, checkpoint } => train::report(run, skill, terms, checkpoint),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("wgail: error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
