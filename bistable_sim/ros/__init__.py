"""The ROS 2 layer: the simulation node, its command-line client and message conversions (the only place that imports rclpy)."""
