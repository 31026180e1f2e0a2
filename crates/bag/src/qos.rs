//! Offered QoS profiles as rosbag2 stores them: in `metadata.yaml` (format version 9, a list of
//! maps) and, as the same list in one YAML string, in each MCAP channel's metadata. The two
//! must agree, or rosbags silently reads no messages; both come from [`offered_qos_yaml`].

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum History {
    KeepLast,
    KeepAll,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reliability {
    Reliable,
    BestEffort,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Durability {
    TransientLocal,
    Volatile,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Liveliness {
    Automatic,
    ManualByTopic,
}

/// A duration as rosbag2 writes it; zero means "unspecified" (the middleware default).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RosDuration {
    pub sec: i64,
    pub nsec: i64,
}

/// One offered QoS profile, with rosbag2's keys in rosbag2's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosProfile {
    pub history: History,
    pub depth: u32,
    pub reliability: Reliability,
    pub durability: Durability,
    pub deadline: RosDuration,
    pub lifespan: RosDuration,
    pub liveliness: Liveliness,
    pub liveliness_lease_duration: RosDuration,
    pub avoid_ros_namespace_conventions: bool,
}

impl QosProfile {
    pub fn new(reliability: Reliability, durability: Durability, history: History, depth: u32) -> Self {
        QosProfile {
            history,
            depth,
            reliability,
            durability,
            deadline: RosDuration::default(),
            lifespan: RosDuration::default(),
            liveliness: Liveliness::Automatic,
            liveliness_lease_duration: RosDuration::default(),
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// The YAML text of a list of profiles, as MCAP channel metadata carries it.
pub fn offered_qos_yaml(profiles: &[QosProfile]) -> String {
    if profiles.is_empty() {
        return String::new();
    }
    serde_saphyr::to_string(&profiles).expect("QoS profiles serialize").trim_end().to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_the_yaml_text() {
        let profiles = [QosProfile::new(Reliability::Reliable, Durability::TransientLocal, History::KeepLast, 1)];
        let text = offered_qos_yaml(&profiles);
        assert!(text.contains("reliability: reliable") && text.contains("durability: transient_local"), "{text}");
        let back: Vec<QosProfile> = serde_saphyr::from_str(&text).unwrap();
        assert_eq!(back, profiles);
        assert_eq!(offered_qos_yaml(&[]), "");
    }
}
