//! MuJoCo environments for wgail-ros, with no ROS in them.
//!
//! This crate so far locates and loads the task models; the Gymnasium-exact
//! environments build on it.

mod models;

pub use models::{load_model, model_path, models_dir, ModelError, Task};

/// The version of the libmujoco this process runs on, e.g. `"3.17.0"`.
pub fn mujoco_version() -> &'static str {
    mujoco_rs::mujoco_version()
}
