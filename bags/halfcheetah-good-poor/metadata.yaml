rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 20767433484
  starting_time:
    nanoseconds_since_epoch: 1797558426106662068
  message_count: 24329
  topics_with_message_count:
  - topic_metadata:
      name: /sim0/step_record
      type: wgail_msgs/msg/StepRecord
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10000
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: ""
    message_count: 6105
  - topic_metadata:
      name: /sim0/observation
      type: wgail_msgs/msg/Observation
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10000
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: ""
    message_count: 6109
  - topic_metadata:
      name: /sim0/env_spec
      type: wgail_msgs/msg/EnvSpec
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: ""
    message_count: 1
  - topic_metadata:
      name: /sim0/joint_states
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10000
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: ""
    message_count: 6103
  - topic_metadata:
      name: /sim0/episode_events
      type: wgail_msgs/msg/EpisodeEvent
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10000
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: ""
    message_count: 12
  - topic_metadata:
      name: /sim0/command
      type: std_msgs/msg/Float64MultiArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10000
        reliability: reliable
        durability: volatile
        deadline:
          sec: 0
          nsec: 0
        lifespan:
          sec: 0
          nsec: 0
        liveliness: automatic
        liveliness_lease_duration:
          sec: 0
          nsec: 0
        avoid_ros_namespace_conventions: false
      type_description_hash: ""
    message_count: 5999
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
  - bag_0.mcap
  files:
  - path: bag_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797558426106662068
    duration:
      nanoseconds: 20767433484
    message_count: 24329
  ros_distro: wgail-ros
