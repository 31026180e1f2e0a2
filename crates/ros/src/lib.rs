//! The ROS 2 plumbing every wgail-ros node shares: how a DDS participant is built (and kept on
//! loopback in tests), the QoS of each topic, topic names, and typed topic helpers.
//!
//! Nodes stay thin adapters: the logic lives in ROS-free libraries, and this crate is the only
//! place that knows how ros2-client is set up.

mod dds;
pub mod qos;
pub mod topics;

pub use dds::{DdsConfig, DdsError, Network};

/// The log filter nodes start with when `RUST_LOG` is unset. RustDDS logs, at length, every
/// interface it skips (such as `lo`, which has no MULTICAST flag) and every multicast group it
/// cannot leave, so it is silent unless asked: `RUST_LOG=rustdds=warn` shows it.
pub const DEFAULT_LOG_FILTER: &str = "info,rustdds=off,ros2_client=error,mujoco=warn";

use ros2_client::{MessageTypeName, Name, Node, Publisher, QosProfile, Subscription};
use rustdds::Topic;
use wgail_msgs::RosMessage;

/// Splits a topic name such as `/wgail/demo_weights` or `sim0/step_record` into a ROS [`Name`].
pub fn ros_name(topic: &str) -> Result<Name, DdsError> {
    let bad = |reason: &str| DdsError::BadName { name: topic.to_owned(), reason: reason.to_owned() };
    let (namespace, base) = match topic.rsplit_once('/') {
        Some(("", base)) => ("/", base),
        Some((namespace, base)) => (namespace, base),
        None => ("", topic),
    };
    Name::new(namespace, base).map_err(|e| bad(&format!("{e:?}")))
}

/// The ROS 2 type name of a message type, as ros2-client wants it.
pub fn message_type_name<T: RosMessage>() -> MessageTypeName {
    MessageTypeName::new(T::PACKAGE, T::NAME)
}

/// Creates the topic `name` for message type `T`.
pub fn topic<T: RosMessage>(node: &Node, name: &str, qos: &QosProfile) -> Result<Topic, DdsError> {
    node.create_topic(&ros_name(name)?, message_type_name::<T>(), qos)
        .map_err(|e| DdsError::create(format!("topic {name}"), e))
}

/// Creates a publisher of `T` on `name` with the given QoS.
pub fn publisher<T: RosMessage>(node: &mut Node, name: &str, qos: &QosProfile) -> Result<Publisher<T>, DdsError> {
    let topic = topic::<T>(node, name, qos)?;
    node.create_publisher(&topic, Some(qos.clone()))
        .map_err(|e| DdsError::create(format!("publisher on {name}"), e))
}

/// Creates a subscription to `T` on `name` with the given QoS.
pub fn subscription<T: RosMessage>(
    node: &mut Node,
    name: &str,
    qos: &QosProfile,
) -> Result<Subscription<T>, DdsError> {
    let topic = topic::<T>(node, name, qos)?;
    node.create_subscription(&topic, Some(qos.clone()))
        .map_err(|e| DdsError::create(format!("subscription to {name}"), e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names_split_into_namespace_and_base() {
        assert_eq!(ros_name("/wgail/demo_weights").unwrap(), Name::new("/wgail", "demo_weights").unwrap());
        assert_eq!(ros_name("/clock").unwrap(), Name::new("/", "clock").unwrap());
        assert_eq!(ros_name("sim0/step_record").unwrap(), Name::new("sim0", "step_record").unwrap());
        let err = ros_name("/wgail/").unwrap_err();
        assert!(err.to_string().contains("'/wgail/'"), "{err}");
    }

    #[test]
    fn type_names_follow_ros2_conventions() {
        let name = message_type_name::<wgail_msgs::DemoWeights>();
        assert_eq!(name.dds_msg_type(), "wgail_msgs::msg::dds_::DemoWeights_");
    }
}
