//! The recorder node: captures what operators and sims publish into a rosbag2 MCAP bag.
//!
//! - Each topic gets a raw subscription matched to its publishers' offered QoS, as rosbag2
//!   does, and the QoS used is written into the bag (in `metadata.yaml` and the MCAP channel).
//! - Messages are stored as the CDR bytes that arrived; log time is the receive time, publish
//!   time the DDS source timestamp (or the log time when there is none).
//! - A writer thread owns the bag, so disk I/O never blocks a subscription; a full queue drops
//!   and counts, never silently. The open chunk is flushed every `--flush-interval` (1 s).
//! - Files split by size or duration; every file repeats the env spec and the open
//!   demonstration's start event, so each stands on its own.
//! - On SIGINT or SIGTERM it finishes the file, writes `metadata.yaml`, and exits 0.
//! - It serves `<ns>/mark_demo` (`wgail_msgs/srv/MarkDemo`), so that a person starts, ends and
//!   aborts demonstrations (`wgail demo`): START resets the environment into a new
//!   demonstration, END and ABORT park it, and each answer comes once the event is in the bag.

pub mod args;
pub mod marks;
mod node;
pub mod recording;

pub use args::RecorderArgs;
pub use node::run;
pub use recording::RecordingSummary;
