"""Input/output: the UTIAS MRCLAM reader and rosbag2 conversion (rosbags; no rclpy)."""
