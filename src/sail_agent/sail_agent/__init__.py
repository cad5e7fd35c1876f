"""Shared tabular Q-learning on a Voronoi/k-means partition with the paper's semi-autonomous schedule, and its ROS 2 node."""
