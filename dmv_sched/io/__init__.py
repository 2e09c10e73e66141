"""Input/output: the UTIAS MRCLAM reader and rosbag2 conversion (rosbags; no rclpy).

Modules (import them directly; this package imports nothing, so the CLI stays fast):

- :mod:`dmv_sched.io.utias`: ``load_dataset(path, strict=False) -> Dataset`` and the
  ``Dataset``/``RobotData``/``Landmark``/``LoadReport`` records (int64 ns times);
- :mod:`dmv_sched.io.synthetic`: ``synthesize_measurements`` (the paper's numerical study);
- :mod:`dmv_sched.io.bag`: ``write_bag``, ``read_bag``, ``iter_raw``, ``bag_info`` and the
  topic layout of the bags;
- :mod:`dmv_sched.io.msgtypes`: the rosbags typestore with ``dmv_sched_interfaces``;
- :mod:`dmv_sched.io.embedded`: the shipped copy of MRCLAM Dataset 6;
- :mod:`dmv_sched.io.cli_utias2bag`: ``dmv-sched utias2bag``;
- :mod:`dmv_sched.io.errors`: ``DatasetError``, ``BagError``.
"""
