"""ROS 2 side: message conversions, parameters and thin rclpy nodes calling the core."""
