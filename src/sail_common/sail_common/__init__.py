"""Shared rclpy plumbing of the sailing nodes.

Everything here is ROS glue that every node needs the same way: named QoS
profiles, ranged parameter declaration read into frozen dataclasses, counting
and reporting of dropped inputs, sim-clock stamps, and the standard ``main()``.
The numerical cores of the other packages never import this package.
"""
