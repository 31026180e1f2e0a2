//! The QoS of each kind of topic. Matching is what matters: a reliable reader never matches a
//! best-effort writer, so these are the one source both sides use.

use ros2_client::{
    qos::{Durability, History, Reliability, WhenFull},
    QosProfile,
};

fn reliable() -> Reliability {
    Reliability::Reliable { when_full: WhenFull::DEFAULT }
}

/// Latched state, such as `/wgail/demo_weights` and `<ns>/env_spec`: reliable,
/// transient-local, keep last 1, so a late subscriber gets the latest value.
pub fn latched() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(reliable())
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// A stream of messages: reliable, volatile, keep last `depth`. Depths, as `msgs/README.md`
/// lists them: 1000 for step records (every one counts), 100 for episode events, 10 for
/// observations, commands, joint states and `/clock`.
pub fn reliable_stream(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(reliable())
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// For a subscriber that wants only the latest sample, never a retransmitted old one:
/// best effort, keep last 5, like rclcpp's `SensorDataQoS`. It matches reliable publishers.
pub fn sensor_data() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

/// The QoS of `/wgail/demo_weights`.
pub fn demo_weights() -> QosProfile {
    latched()
}

/// Service requests and replies: reliable, volatile, keep last 10, like rclcpp's
/// `ServicesQoS`.
pub fn services() -> QosProfile {
    reliable_stream(10)
}
