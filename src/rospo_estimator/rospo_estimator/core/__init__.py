"""The estimator core: plain Python, no ROS. One module per stage or building block."""
