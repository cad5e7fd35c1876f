"""Nearness Fourier state of the paper from range scans and apparent wind, and its ROS 2 node."""
