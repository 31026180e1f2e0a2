//! Rust types of the `wgail_msgs` ROS 2 interfaces, and of the standard interfaces the stack
//! uses, together with their `.msg`/`.srv` definitions.
//!
//! Field order is the wire order: CDR has no field names, so each struct must list its fields
//! exactly as its definition does. `tests/drift.rs` checks that against the definition files.

pub mod cdr;
pub mod definitions;
pub mod idl;
mod standard;
mod wgail;

pub use standard::{
    builtin_interfaces, controller_manager_msgs, geometry_msgs, nav_msgs, rosgraph_msgs, sensor_msgs, std_msgs,
    std_srvs,
};
pub use wgail::*;

use serde::{de::DeserializeOwned, Serialize};

/// A ROS 2 message type: its package and name, and serde (CDR) support.
pub trait RosMessage: Serialize + DeserializeOwned + Clone + std::fmt::Debug + Send + 'static {
    /// The package, e.g. `wgail_msgs`.
    const PACKAGE: &'static str;
    /// The type name inside the package, e.g. `DemoWeights`.
    const NAME: &'static str;

    /// The full ROS 2 name, e.g. `wgail_msgs/msg/DemoWeights`.
    fn type_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }
}

/// A ROS 2 service type: its package, name, and request and response messages.
pub trait RosService {
    type Request: Serialize + DeserializeOwned + Clone + std::fmt::Debug + Send + 'static;
    type Response: Serialize + DeserializeOwned + Clone + std::fmt::Debug + Send + 'static;
    const PACKAGE: &'static str;
    const NAME: &'static str;

    /// The full ROS 2 name, e.g. `wgail_msgs/srv/Step`.
    fn type_name() -> String {
        format!("{}/srv/{}", Self::PACKAGE, Self::NAME)
    }
}

/// Implements [`RosMessage`] (and, with the `ros2` feature, ros2-client's marker trait).
macro_rules! ros_message {
    ($ty:ty, $package:literal, $name:literal) => {
        impl $crate::RosMessage for $ty {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
        }
        #[cfg(feature = "ros2")]
        impl ros2_client::Message for $ty {}
    };
}

/// Declares a service marker type and implements [`RosService`] for it.
macro_rules! ros_service {
    ($(#[$doc:meta])* $service:ident, $request:ty, $response:ty, $package:literal, $name:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy)]
        pub struct $service;
        impl $crate::RosService for $service {
            type Request = $request;
            type Response = $response;
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
        }
        #[cfg(feature = "ros2")]
        impl ros2_client::Message for $request {}
        #[cfg(feature = "ros2")]
        impl ros2_client::Message for $response {}
    };
}
pub(crate) use {ros_message, ros_service};
