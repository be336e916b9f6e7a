rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 2000000000
  starting_time:
    nanoseconds_since_epoch: 1767225600000000000
  message_count: 16008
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
    message_count: 2001
  - topic_metadata:
      name: /clutch_hub/joint_states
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
    message_count: 2001
  - topic_metadata:
      name: /truth/driveline/joint_states
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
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
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 2001
  - topic_metadata:
      name: /truth/driveline/clutch
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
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
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 2001
  - topic_metadata:
      name: /truth/driveline/gear_mesh
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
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
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 2001
  - topic_metadata:
      name: /truth/driveline/metrics/theta01_dot_pp
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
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
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 2001
  - topic_metadata:
      name: /truth/driveline/metrics/rattle_23
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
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
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 2001
  - topic_metadata:
      name: /truth/driveline/metrics/rattle_34
      type: std_msgs/msg/Float64
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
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
      type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
    message_count: 2001
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - truth_a_0.mcap
  files:
  - path: truth_a_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1767225600000000000
    duration:
      nanoseconds: 2000000000
    message_count: 16008
  custom_data:
    powertrain_sim.version: 0.1.0
    powertrain_sim.synthetic: 'vehicle truth .truth_a.yaml: start-up, 2 s, 1000 Hz'
    powertrain_sim.truth_params: '{"C01": 0.06, "C12": 0.45, "C23": 1200.0, "C34": 800.0, "H_I": 0.36, "H_II_c": 4.8, "H_II_d": 9.6, "I1": 0.00286385, "I2": 0.00330897, "I3": 0.0099328, "I4": 0.000563604, "K12": 18761.7, "K_I": 91.3995, "K_III": 36000.0, "K_II_c": 1080.0, "K_II_d": 1826.5, "Kg": 239397000.0, "T_D1": 0.12, "T_D2": 0.96, "T_D3": 0.6, "Tp": 6.0, "b": 0.0001, "eps_dtheta01": 0.05, "eps_theta01": 0.001, "mesh_damping": "always", "phi_II_c": 0.084, "phi_II_d": 0.168, "phi_I_c": 0.042, "phi_I_d": 0.072, "r_hi": 0.0488121, "r_ho": 0.0503567, "r_ui": 0.0207965, "r_uo": 0.0210206}'
    powertrain_sim.sensors: '{"clutch_hub": {"jitter_s": 2e-06, "seed": 1, "stamp": "middle", "teeth": 60, "timer_resolution_s": 1e-06}, "flywheel": {"jitter_s": 2e-06, "seed": 0, "stamp": "middle", "teeth": 60, "timer_resolution_s": 1e-06}, "grid_hz": 1000.0}'
    powertrain_sim.truth_metrics: '{"loss_fraction_23": 0.5041732220474121, "loss_fraction_34": 0.503293245513453, "n_samples": 37501, "rattle_23_pct": 56.23167521148742, "rattle_34_pct": 41.57548722501194, "t_max_s": 0.51876, "theta01_dot_max_rpm": 316.14948362546, "theta01_dot_min_rpm": -322.6809376930585, "theta01_dot_pp_rpm": 638.8304213185186}'
  ros_distro: jazzy
