"""ROS 2 nodes of the simulator (plant, recorder, player): messages in, library call,
messages out."""
