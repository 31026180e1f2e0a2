//! MuJoCo's messages, routed into the `log` crate (which tracing picks up).

use mujoco_rs::mujoco_c::mjtLogLevel as Level;
use mujoco_rs::wrappers::mj_logging::MjLogMessage;

/// Sends MuJoCo's messages to `log` under the target `mujoco`, except the compiler's
/// `settotalmass` deprecation notice, which every Gymnasium model triggers and which changes
/// nothing here: it goes to debug level.
///
/// # Safety
/// Call at the start of the program, before any thread loads a model or steps a simulation.
pub unsafe fn route_mujoco_messages_to_log() {
    // SAFETY: the caller guarantees no other thread uses MuJoCo yet.
    unsafe { mujoco_rs::logging::set_log_handler(forward) };
}

fn forward(message: &MjLogMessage) {
    let subject = message.subject();
    let level = if subject.contains("settotalmass") {
        log::Level::Debug
    } else {
        match message.level() {
            Level::mjLOG_ERROR => log::Level::Error,
            Level::mjLOG_WARNING => log::Level::Warn,
            Level::mjLOG_INFO => log::Level::Info,
            _ => log::Level::Debug,
        }
    };
    log::log!(target: "mujoco", level, "{subject}");
}
