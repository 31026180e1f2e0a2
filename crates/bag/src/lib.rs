//! The demonstration bag format, with no ROS in it.
//!
//! A bag is a rosbag2 directory: `metadata.yaml` (format version 9) and `.mcap` files with
//! profile `ros2`, one `ros2msg` schema per type (the text `wgail_msgs::definitions::schema_text`
//! generates), `cdr` messages and zstd-compressed chunks, split by size or duration.

mod bag_writer;
mod dataset;
mod error;
mod mcap_writer;
pub mod metadata;
pub mod qos;
mod reader;
mod recover;
mod rewrite;
mod stages;
mod summary;
pub mod weights;

pub use bag_writer::{BagWriter, SplitPolicy, TopicId};
pub use dataset::{Dataset, Demonstration};
pub use error::BagError;
pub use mcap_writer::{ChannelId, Ros2McapWriter, Stamps};
pub use qos::QosProfile;
pub use reader::{Bag, BagMessage, ReadMode};
pub use recover::{recover, RecoverSummary};
pub use rewrite::{filter, merge, FilterSummary, Selection};
pub use stages::{compose_stage, stage_take, StageBag, StageMember};
pub use summary::{BagSummary, OperatorSummary, TopicSummary};
