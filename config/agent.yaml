# Parameters of the dmv_sched agent (one per robot, namespace /robotN), with their
# defaults. Generated from dmv_sched/ros/params.py (test_config_matches_params checks it).
# Load: ros2 run dmv_sched agent --ros-args -r __ns:=/robot1 --params-file agent.yaml
# Units SI (m, s, rad), frames REP-105 (map). '/**' applies to every agent.
/**:
  ros__parameters:
    # Id of this robot (1-based, as in UTIAS). 0: the id whose entry of team_namespaces is this node's namespace (with the default naming, N of /robotN).
    robot_id: 0
    # Robot ids of the team; metadata and beliefs from other ids are rejected.
    team: [1, 2, 3, 4, 5]
    # Namespace of each robot of team, in the order of team (this robot included), e.g. ["/fleet/tb3_0", "/fleet/tb3_1"]; a teammate's trace and get_belief are found under its namespace. Relative entries are relative to the team's namespace (this node's namespace without its last part). [""]: robotN next to this robot (/robot1, /robot2, ...).
    team_namespaces: [""]
    # Measurement scheduler: dnn, sg, local_exact, metadata, random, optimal, all, none.
    scheduler: "dnn"
    # Budget q: teammate measurements processed per measurement step (>= 1).
    max_measurements: 2
    # ONNX surrogate for the dnn scheduler; empty: the model shipped in share/dmv_sched/models.
    model_path: ""
    # Metadata broadcast on trace: "trace" (the paper's scalar trace(P-)) or "position_cov" (the 3 unique entries of the 2x2 position covariance).
    metadata_variant: "trace"
    # Form of belief responses asked for: "full" (x, y, yaw, 3x3) or "compact" (x, y, 2x2).
    belief_form: "full"
    # Most metadata broadcasts per second [Hz of message time]; 0: after every event. It only matters at measurement times, so a low rate saves DDS traffic.
    metadata_rate: 10.0
    # Teammate metadata older than this [s] makes the teammate unavailable.
    metadata_max_age: 2.0
    # Timeout of one GetBelief request [s]; on timeout the next best teammate is tried.
    belief_timeout: 1.0
    # Length of the own-belief history kept to answer GetBelief for past stamps [s].
    belief_history: 20.0
    # Odometry linear-velocity noise: sigma_v = alpha_v * |v| [m/s per m/s].
    alpha_v: 2.253
    # Floor of sigma_v [m/s].
    sigma_v_min: 0.0
    # Odometry angular-velocity noise sigma_w [rad/s].
    sigma_w: 0.587
    # Range noise sigma of inter-robot measurements [m] (seed paper: 0.147).
    sigma_range: 0.147
    # Bearing noise sigma of inter-robot measurements [rad] (seed paper: 0.1).
    sigma_bearing: 0.1
    # Range noise sigma of landmark measurements [m]. The real UTIAS landmark ranges carry a slowly varying, range-dependent bias; 0.5 m keeps landmark-aided robots consistent (evidence in the README).
    landmark_sigma_range: 0.5
    # Bearing noise sigma of landmark measurements [rad].
    landmark_sigma_bearing: 0.03
    # Use the covariance carried by each RelativeMeasurement (when not all zeros) instead of the sigma parameters.
    use_message_covariance: false
    # Chi-square innovation gate (2 dof) probability; 0 disables gating.
    gate_probability: 0.997
    # Fuse measurements of the static landmarks (absolute aiding) from /landmarks.
    use_landmarks: false
    # Prior pose [x m, y m, yaw rad] in map, used unless init_from_ground_truth.
    initial_pose: [0.0, 0.0, 0.0]
    # Diagonal of the prior covariance [m^2, m^2, rad^2]; also the prior after a reset.
    initial_covariance: [0.01, 0.01, 0.01]
    # Initialize the pose from the first ground_truth message (UTIAS replays).
    init_from_ground_truth: true
    # Ignore input stamped before this time [ns]; the team runner passes the offline engine's start so both runs start alike. 0: start at the first input.
    start_time_ns: 0
    # An input this much older than the newest of its topic [s] means time jumped back (bag restarted): the agent resets to its prior and says so.
    time_jump_threshold: 2.0
    # Teammate metadata or belief requests stamped this much ahead of our own time [s] are rejected as bogus.
    max_future: 10.0
    # Retry policy: a teammate that has not processed up to the stamp asked answers "not_ready" and is asked again every 10 ms; after this long [s, wall] the request allows a prediction from its latest belief. Must be < belief_timeout.
    belief_wait: 0.3
    # Inputs are processed in stamp order once odometry has reached their stamp plus this much [s of message time], so a measurement delivered a little after later odometry (separate topics are not ordered) is not late. 0: no margin.
    reorder_window: 0.1
    # When no input at all has arrived for this long [s, wall] (end of data, or a source stopped), inputs still waiting for odometry are processed anyway.
    idle_flush: 1.0
    # A measurement step at t uses each measured teammate's latest metadata stamped before t; it waits for metadata stamped at or after t (so that choice is final) from teammates heard within metadata_max_age, at most this long [s, wall], then goes on with what it has.
    metadata_wait: 0.5
    # A measurement step waits this long at most [s, wall] for the first metadata of a teammate whose agent runs (discovered) but has not been heard from yet (it is initializing: at the start of a bag, or after a time jump), so the step sees the candidates the offline engine sees. Once per teammate: after that wait ran out, steps do not wait for it until it is heard from. At least metadata_wait.
    startup_wait: 20.0
    # A GetBelief request without any answer after this long [s, wall] is sent again (lost request or response), until belief_timeout. Must be < belief_timeout.
    belief_resend: 0.4
    # Rate of pose [Hz of message time]: at each multiple of 1/pose_rate after start_time_ns the latest estimate is published; 0: after every input.
    pose_rate: 10.0
    # Seed of the random scheduler (combined with robot_id).
    random_seed: 0
    # World frame of every output (pose, odometry, trace, schedule, the TF parent; REP-105), shared by the team: never prefixed.
    map_frame: "map"
    # The robot's odometry frame (REP-105), after frame_prefix: with publish_tf the agent publishes map -> odom_frame once an odom_frame -> base_frame chain is on /tf, else map -> base_frame.
    odom_frame: "odom"
    # The robot's body frame (REP-105), after frame_prefix: child_frame_id of odometry.
    base_frame: "base_link"
    # Prefix of odom_frame and base_frame, e.g. "tb3_0/" (several robots on one /tf). "auto": the last part of the node namespace and "/" (/fleet/tb3_0 -> "tb3_0/", none in the root namespace); "": no prefix.
    frame_prefix: "auto"
    # Publish the estimate on /tf (tf2_msgs/TFMessage): map -> odom when the robot publishes odom -> base on /tf (REP-105), else map -> base.
    publish_tf: true
    # For nav_msgs/Odometry on odom: use the twist covariance of each message (v variance at [0], w at [35] of the 6x6) as the motion noise instead of the model (alpha_v, sigma_v_min, sigma_w). A zero or invalid covariance falls back to the model (counted).
    use_odometry_covariance: false
    # Unless init_from_ground_truth: initialize from initial_pose at the first input. false: wait for a pose on initialpose or set_pose (live robots).
    init_from_parameter: true
    # No odometry for this long [s, wall] is an ERROR in /diagnostics.
    odom_timeout: 2.0
    # A teammate without metadata for this long [s, wall] is a WARN in /diagnostics.
    metadata_timeout: 5.0
    # Rates, rejections and timeouts in /diagnostics are counted over the last this many seconds [s, wall] (lifetime totals are kept beside them).
    diagnostics_window: 10.0
    # Publish path (nav_msgs/Path of the estimate) and markers (visualization_msgs/MarkerArray: 2-sigma ellipse, links to the teammates chosen, landmarks) for rviz2 / Foxglove; off on robots, on in replays (dmv-sched team, team.launch.py).
    publish_markers: false
    # At most this many path and marker publications per second [Hz, wall] (only while someone subscribes).
    marker_rate: 2.0
    # Period of /diagnostics status [s].
    diagnostics_period: 1.0
    # Executor serving the node's callbacks: events (rclpy.experimental.EventsExecutor, the default: about half the CPU per message) or single_threaded (rclpy SingleThreadedExecutor).
    executor: "events"

# Per-robot settings, e.g. absolute aiding (landmarks) for robots 1 and 2 only:
/robot1/agent:
  ros__parameters:
    use_landmarks: true
/robot2/agent:
  ros__parameters:
    use_landmarks: true
