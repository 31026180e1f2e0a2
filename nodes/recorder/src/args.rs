//! The recorder node's command line.

use std::path::PathBuf;

use wgail_ros::DdsArgs;

/// Record demonstrations from the ROS 2 graph into a rosbag2 MCAP bag.
#[derive(Debug, Clone, clap::Args)]
pub struct RecorderArgs {
    /// The bag directory to create (must not exist, or be empty).
    #[arg(long, short)]
    pub output: PathBuf,
    /// The sim namespace whose default topics are recorded: step_record, observation, command,
    /// episode_events, env_spec and joint_states.
    #[arg(long, default_value = "/sim0")]
    pub namespace: String,
    /// Extra topics, as TOPIC=TYPE (e.g. /clock=rosgraph_msgs/msg/Clock).
    #[arg(long = "topic", value_name = "TOPIC=TYPE")]
    pub topics: Vec<String>,
    /// Start a new file past this many bytes (like `ros2 bag record -b`).
    #[arg(long, value_name = "BYTES")]
    pub max_bag_size: Option<u64>,
    /// Start a new file past this many seconds (like `ros2 bag record -d`).
    #[arg(long, value_name = "SECONDS")]
    pub max_bag_duration: Option<f64>,
    /// Seconds between flushes of the open chunk: at most this much is lost in a crash.
    #[arg(long, default_value_t = 1.0, value_parser = wgail_ros::seconds)]
    pub flush_interval: f64,
    /// Seconds to wait for a topic's first publisher, whose QoS the subscription then matches;
    /// after that it subscribes reliable and volatile and adapts to nothing.
    #[arg(long, default_value_t = 5.0, value_parser = wgail_ros::seconds)]
    pub discovery_timeout: f64,
    /// Messages the queue to the writer holds; beyond it messages are dropped and counted.
    #[arg(long, default_value_t = 100_000)]
    pub queue_capacity: usize,
    #[command(flatten)]
    pub dds: DdsArgs,
}

impl RecorderArgs {
    /// The (topic, type) pairs to record.
    pub fn topic_list(&self) -> Result<Vec<(String, String)>, String> {
        let ns = |leaf: &str| wgail_ros::topics::under(&self.namespace, leaf);
        use wgail_ros::topics::sim;
        let mut topics = vec![
            (ns(sim::STEP_RECORD), "wgail_msgs/msg/StepRecord".to_owned()),
            (ns(sim::OBSERVATION), "wgail_msgs/msg/Observation".to_owned()),
            (ns(sim::COMMAND), "std_msgs/msg/Float64MultiArray".to_owned()),
            (ns(sim::EPISODE_EVENTS), "wgail_msgs/msg/EpisodeEvent".to_owned()),
            (ns(sim::ENV_SPEC), "wgail_msgs/msg/EnvSpec".to_owned()),
            (ns(sim::JOINT_STATES), "sensor_msgs/msg/JointState".to_owned()),
        ];
        for spec in &self.topics {
            let (topic, type_name) =
                spec.split_once('=').ok_or_else(|| format!("--topic '{spec}': expected TOPIC=TYPE"))?;
            wgail_msgs::definitions::message_file(type_name).map_err(|e| format!("--topic '{spec}': {e}"))?;
            topics.push((topic.to_owned(), type_name.to_owned()));
        }
        if !(self.flush_interval > 0.0 && self.flush_interval.is_finite()) {
            return Err(format!("--flush-interval {} must be a positive number of seconds", self.flush_interval));
        }
        Ok(topics)
    }
}
