//! Subscriptions to a description's extra sensors (odometry, IMU, contact wrenches), shared by
//! the bridge and by `wgail doctor`'s check of a robot. Each is best effort, as sensor data is.

use ros2_client::{Node, Subscription};
use wgail_control::description::ObservationParts;
use wgail_msgs::geometry_msgs::WrenchStamped;
use wgail_msgs::nav_msgs::Odometry;
use wgail_msgs::sensor_msgs::Imu;
use wgail_ros::{qos, DdsError};

pub struct SensorSubscriptions {
    pub odometry: Option<Subscription<Odometry>>,
    pub imu: Option<Subscription<Imu>>,
    /// One per wrench topic, in the order of `wrench_topics`.
    pub wrenches: Vec<Subscription<WrenchStamped>>,
    pub wrench_topics: Vec<String>,
}

impl SensorSubscriptions {
    /// Subscribes to every sensor topic `parts` names.
    pub fn subscribe(node: &mut Node, parts: &ObservationParts) -> Result<Self, DdsError> {
        let odometry = parts
            .odometry
            .as_ref()
            .map(|p| wgail_ros::subscription::<Odometry>(node, &p.topic, &qos::sensor_data()))
            .transpose()?;
        let imu = parts
            .imu
            .as_ref()
            .map(|p| wgail_ros::subscription::<Imu>(node, &p.topic, &qos::sensor_data()))
            .transpose()?;
        let wrench_topics = parts.wrenches.as_ref().map_or_else(Vec::new, |w| w.topics.clone());
        let wrenches = wrench_topics
            .iter()
            .map(|topic| wgail_ros::subscription::<WrenchStamped>(node, topic, &qos::sensor_data()))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(SensorSubscriptions { odometry, imu, wrenches, wrench_topics })
    }
}
