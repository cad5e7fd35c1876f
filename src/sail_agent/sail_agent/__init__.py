"""Shared Q-learning on a Voronoi or k-means partition, the paper schedule, and its ROS 2 node."""
