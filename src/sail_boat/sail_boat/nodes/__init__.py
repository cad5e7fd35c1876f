"""rclpy nodes: thin adapters from messages to the ROS-free core."""

from sail_common import stop_early

stop_early.install()  # before the nodes import their modules: a stop while they start ends the process
