"""dmv_sched: learning-based measurement scheduling for loosely-coupled cooperative localization.

Layout (the architecture is visible in the folders):

- :mod:`dmv_sched.core`: pure numpy/scipy estimation and scheduling math (no ROS import).
- :mod:`dmv_sched.io`: UTIAS MRCLAM reader and rosbag2 conversion (rosbags, no rclpy).
- :mod:`dmv_sched.learning`: training data, the MLP surrogate, ONNX export and inference.
- :mod:`dmv_sched.evaluation`: the offline team engine, metrics, plots.
- :mod:`dmv_sched.ros`: message conversions and thin rclpy nodes that call the core.
"""

__version__ = '0.1.0'
