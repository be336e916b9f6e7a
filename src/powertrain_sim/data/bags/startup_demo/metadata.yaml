rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 4000000000
  starting_time:
    nanoseconds_since_epoch: 1767225600000000000
  message_count: 4001
  topics_with_message_count:
  - topic_metadata:
      name: /flywheel/joint_states
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 5
        reliability: best_effort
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
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 4001
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - startup_demo_0.mcap
  files:
  - path: startup_demo_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1767225600000000000
    duration:
      nanoseconds: 4000000000
    message_count: 4001
  custom_data:
    powertrain_sim.version: 0.1.0
    powertrain_sim.synthetic: startup trace, 1000 Hz
  ros_distro: jazzy
