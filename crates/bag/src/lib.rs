//! The demonstration bag format, with no ROS in it.
//!
//! So far this writes MCAP files in the layout rosbag2 uses: profile `ros2`, one `ros2msg`
//! schema per type (the text `wgail_msgs::definitions::schema_text` generates), `cdr` messages,
//! and zstd-compressed chunks. The bag directory, `metadata.yaml` and the readers build on it.

mod mcap_writer;

pub use mcap_writer::{BagError, ChannelId, Ros2McapWriter, Stamps};
