"""rclpy nodes: thin adapters from messages to the ROS-free core."""
