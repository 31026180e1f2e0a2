//! `wgail msgs`: the interface definitions, as ROS tools and bags see them.

use anyhow::Result;
use clap::Subcommand;
use wgail_msgs::definitions::{self, InterfaceKind, INTERFACE_FILES};

#[derive(Subcommand)]
pub enum Command {
    /// List every interface the stack defines or uses.
    List,
    /// Print an interface's definition, e.g. `wgail msgs show wgail_msgs/msg/DemoWeights`.
    Show { type_name: String },
    /// Print a message's ros2msg schema text, as bags embed it (rosbag2's layout).
    Schema { type_name: String },
}

pub fn run(command: Command) -> Result<()> {
    match command {
        Command::List => {
            for file in INTERFACE_FILES {
                println!("{}", full_name(file));
            }
        }
        Command::Show { type_name } => {
            let file = INTERFACE_FILES
                .iter()
                .find(|f| full_name(f) == type_name || format!("{}/{}", f.package, f.name) == type_name)
                .ok_or_else(|| anyhow::anyhow!("unknown interface '{type_name}' (see `wgail msgs list`)"))?;
            print!("{}", file.text);
        }
        Command::Schema { type_name } => println!("{}", definitions::schema_text(&type_name)?),
    }
    Ok(())
}

fn full_name(file: &definitions::InterfaceFile) -> String {
    let kind = match file.kind {
        InterfaceKind::Msg => "msg",
        InterfaceKind::Srv => "srv",
    };
    format!("{}/{kind}/{}", file.package, file.name)
}
