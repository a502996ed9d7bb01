"""ROS 2 nodes (plant, recorder, player; with the terminal commands the only layer that imports
rclpy): messages in, library call, messages out."""
