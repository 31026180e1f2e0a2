//! The bridge node: a thin ROS 2 adapter over `wgail_control::bridge`. It turns a ros2_control
//! robot (`sensor_msgs/JointState` on the description's topic, a forward controller's
//! `std_msgs/Float64MultiArray` commands) into the streaming interface that the recorder, the
//! trainer (`--streaming`), the operators and the policy node use, under `<ns>`:
//!
//! - out: `env_spec` (from the description), `observation` and `step_record` every control
//!   period, `status` once a second with every safety intervention counted;
//! - in: `command`, forwarded to the robot through the safety rules; `reset`, which runs the
//!   description's reset; the emergency stop (`std_msgs/Bool`, `<ns>/emergency_stop` unless the
//!   description names another topic), cleared only by the `<ns>/clear_emergency_stop` service
//!   (`std_srvs/Trigger`).
//!
//! With an odometry or IMU topic in the description, it reads that too (`wgail_control::sensors`).
//! It refuses to start when the robot's joint names do not match the description.

mod args;
mod node;
pub mod sensors;

pub use args::BridgeArgs;
pub use node::run;

/// The leaves the bridge adds to the streaming interface's namespace.
pub mod leaf {
    pub const EMERGENCY_STOP: &str = "emergency_stop";
    pub const CLEAR_EMERGENCY_STOP: &str = "clear_emergency_stop";
}
