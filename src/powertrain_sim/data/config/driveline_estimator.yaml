# Parameters of the driveline_estimator node (powertrain-sim node / ros2 run
# powertrain_sim_ros driveline_estimator), with their defaults. Load with
#   --ros-args --params-file config/driveline_estimator.yaml
# SI units (REP-103); rpm only where the name says so. The vehicle's parameter set is
# the file named by `config` (relative paths: to the working directory, else to the
# project root).
driveline_estimator:
  ros__parameters:
    # vehicle parameter YAML (config/truck_4dof.yaml); read-only
    config: "config/truck_4dof.yaml"
    # driveline model (4dof, 2dof); read-only
    model: "4dof"
    # open_loop: the model driven by the flywheel speed; observer: an ensemble Kalman filter that also fuses the measured hub speed (clutch_hub/joint_states) and publishes driveline/uncertainty (4dof model only; docs/node.md) (open_loop, observer); read-only
    estimator_mode: "open_loop"
    # observer: a flywheel sample is corrected with the latest hub sample stamped at most this much before it, else only predicted (s); read-only
    hub_max_age_s: 0.005
    # input-driven: each sample advances the model to its stamp; fixed-rate: a wall-clock timer at rate_hz steps with the latest input held (input-driven, fixed-rate); read-only
    mode: "input-driven"
    # fixed-rate mode: step and publish rate (Hz) [1, 10000]; read-only
    rate_hz: 1000.0
    # flywheel/joint_states as sensor_msgs/JointState, or std_msgs/Float64 (stamped by arrival) (joint_state, float64); read-only
    input_type: "joint_state"
    # units of a Float64 input (rad_s, rpm); read-only
    input_units: "rad_s"
    # QoS of the input subscription (sensor_data, reliable); read-only
    input_qos: "sensor_data"
    # joint name of the flywheel in the JointState input
    flywheel_joint: "flywheel"
    # clutch_hub/joint_states (optional measured clutch-hub speed) as sensor_msgs/JointState, or std_msgs/Float64 (stamped by arrival) (joint_state, float64); read-only
    hub_input_type: "joint_state"
    # units of a Float64 hub input (rad_s, rpm); read-only
    hub_input_units: "rad_s"
    # joint name of the clutch hub in its JointState input
    hub_joint: "clutch_hub_joint"
    # window of the running rms of the hub speed residual (driveline/residuals) (s) [0.001, 60]; read-only
    residual_window_s: 0.2
    # WARN when the windowed rms of the hub speed residual (measured - estimated) exceeds this (rad/s): a model or sensor fault [0, 100000]
    residual_warn_rad_s: 10.0
    # published states: mean over the substeps of each output interval (anti-aliased) or instantaneous (mean, none); read-only
    output_filter: "mean"
    # input gate: faster samples are rejected (rpm) [1, 100000]; read-only
    max_speed_rpm: 10000.0
    # input gate: longer gaps re-initialise the model (s) [0.0001, 60]; read-only
    max_gap_s: 0.05
    # WARN above this windowed dtheta01 peak-to-peak (rpm); left below 90 % of it [0, 100000]
    pp_warn_rpm: 400.0
    # ERROR above this windowed dtheta01 peak-to-peak (rpm); left below 90 % of it [0, 100000]
    pp_error_rpm: 800.0
    # WARN above this windowed rattle metric (%), left below 90 % of it; also the rattle episodes' threshold [0, 1000]
    rattle_warn_pct: 30.0
    # ERROR above this windowed rattle metric (%); left below 90 % of it [0, 1000]
    rattle_error_pct: 60.0
    # sliding window of the published metrics and the levels (s) [0.001, 3600]; read-only
    metrics_window_s: 1.5
    # a rattle episode: windowed rattle above rattle_warn_pct for at least this long (s) [0, 3600]; read-only
    episode_min_s: 0.5
    # order tracks on driveline/orders about this often (Hz, the nearest whole number of STFT hops); 0: order tracking off [0, 100]; read-only
    orders_rate_hz: 15.0
    # STALE when no input arrived for this long (s) [0.01, 3600]
    stale_after_s: 1.0
    # start-up event window after leaving rest (s) [0.1, 60]; read-only
    event_window_s: 1.5
    # input-driven mode: 0 steps on arrival, together with any samples queued behind it; > 0 steps what was received every this often (s), in one block (same output either way) [0, 1]; read-only
    batch_period_s: 0.0
    # period of /diagnostics (s) [0.05, 60]; read-only
    diagnostics_period_s: 1.0
    # record input and outputs to a new bag in this folder (empty: no recording); read-only
    record_dir: "bags/recordings"
    # split the recording into files of about this size (bytes; 0: no limit), as ros2 bag record --max-bag-size [0, 1e+15]; read-only
    max_bag_size: 0.0
    # split the recording into files of this log-time span (s; 0: no limit), as ros2 bag record --max-bag-duration [0, 1e+09]; read-only
    max_bag_duration: 0.0
    # MCAP chunk compression of the recording (one of: none, zstd); read-only
    record_compression: "none"
    # stop the recording cleanly when the disk has less free space than this (MB; WARN below twice it) [0, 1e+09]; read-only
    record_min_free_mb: 200.0
    # QoS of the high-rate outputs: reliable (depth 10) or sensor_data (best effort, depth 5; REP-2003) (one of: reliable, sensor_data); read-only
    output_qos: "reliable"
    # serve a Foxglove WebSocket (live view, no ROS on the viewer's side) on this TCP port; 0: off. The protocol has no authentication [0, 65535]; read-only
    foxglove_port: 0
    # address the Foxglove server binds to (0.0.0.0: every interface; prefer an SSH tunnel, see docs/node.md); read-only
    foxglove_host: "127.0.0.1"
