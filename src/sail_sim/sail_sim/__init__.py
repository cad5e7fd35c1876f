"""The sailing world of the paper: wind, boats, course, range sensors, rewards, and its ROS 2 node."""
