"""Estimation and scheduling core: numpy/scipy only, never imports rclpy or message modules."""
