"""ROS 2 nodes (the only layer with rclpy, with the terminal commands)."""
