"""Other publishers of what only this sim may publish: ``/clock`` and each boat's ``odom``.

Two sims on one graph (one started by mistake, or an old one left running) interleave two frame
counts on ``/clock`` and two trajectories per boat: every node downstream would mix them. The sim
counts the publishers of those topics (the graph's own view, no message needed); more than its
own one is an error on ``/diagnostics`` and logged. Two clocks mean two sims: lockstep holds its
next frame until it is the only one again. Another odom publisher may be a tool or an attacker
rather than a sim; it is reported, but stepping goes on (holding would hand any node a switch
that stops the world).
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.node import Node


class RivalWatch:
    """Which of ``topics`` (as resolved by the node's own publishers) have more than one publisher."""

    def __init__(self, node: Node, clock_publisher, publishers: Sequence):
        self._node = node
        self.clock_topic = clock_publisher.topic_name
        self.topics = [self.clock_topic, *(pub.topic_name for pub in publishers)]
        self.rivals: dict[str, int] = {}  # topic -> publishers, where more than one

    @property
    def two_clocks(self) -> bool:
        """Whether another node publishes the clock (another sim): lockstep must not step."""
        return self.clock_topic in self.rivals

    def check(self) -> dict[str, int]:
        """Count the publishers now; log an error while another one exists."""
        counts = {topic: self._node.count_publishers(topic) for topic in self.topics}
        self.rivals = {topic: n for topic, n in counts.items() if n > 1}
        if self.rivals:
            self._node.get_logger().error(
                f"another publisher of {sorted(self.rivals)}: a second sim on this graph?"
                + (" (lockstep holds its next frame while the clock has two)" if self.two_clocks else ""),
                throttle_duration_sec=5.0)
        return self.rivals


class CommandTypeWatch:
    """Publishers of a boat's ``cmd_vel`` whose message type is not the one the sim subscribes with.

    DDS matches a publisher only with subscriptions of its own type: a plain ``Twist`` sent to a boat
    that takes ``TwistStamped`` (or the other way round) would be ignored without a word. The sim
    looks at the types of its command topics' publishers and reports every mismatch."""

    def __init__(self, node: Node, subscriptions: Sequence):
        self._node = node
        self._wanted = {sub.topic_name: _type_name(sub.msg_type) for sub in subscriptions}
        self.mismatches: dict[str, list[str]] = {}  # topic -> the other types published on it

    def check(self) -> dict[str, list[str]]:
        found = {}
        for topic, wanted in self._wanted.items():
            others = sorted({info.topic_type for info in self._node.get_publishers_info_by_topic(topic)} - {wanted})
            if others:
                found[topic] = others
        self.mismatches = found
        for topic, others in found.items():
            self._node.get_logger().error(
                f"{topic} is published as {', '.join(others)}, but this boat takes {self._wanted[topic]}: those "
                "commands never arrive (a stamped command answers a frame; plain Twist boats are set by "
                "twist_boats)", throttle_duration_sec=5.0)
        return found


def _type_name(msg_type) -> str:
    """'geometry_msgs/msg/TwistStamped' of a message class, as the graph names types."""
    module = msg_type.__module__.split(".")
    return f"{module[0]}/{module[1]}/{msg_type.__name__}"
