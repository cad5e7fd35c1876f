"""Other publishers of what only this sim may publish: ``/clock`` and each boat's ``odom``.

Two sims on one graph (one started by mistake, or an old one left running) interleave two frame
counts on ``/clock`` and two trajectories per boat: every node downstream would mix them. The sim
counts the publishers of those topics (the graph's own view, no message needed); more than its
own one is an error on ``/diagnostics``, logged, and in lockstep the sim holds its next frame
until it is the only one again.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.node import Node


class RivalWatch:
    """Which of ``topics`` (as resolved by the node's own publishers) have more than one publisher."""

    def __init__(self, node: Node, publishers: Sequence):
        self._node = node
        self.topics = [pub.topic_name for pub in publishers]
        self.rivals: dict[str, int] = {}  # topic -> publishers, where more than one

    @property
    def found(self) -> bool:
        return bool(self.rivals)

    def check(self) -> dict[str, int]:
        """Count the publishers now; log an error while another one exists."""
        counts = {topic: self._node.count_publishers(topic) for topic in self.topics}
        self.rivals = {topic: n for topic, n in counts.items() if n > 1}
        if self.rivals:
            self._node.get_logger().error(
                f"another publisher of {sorted(self.rivals)}: a second sim on this graph? (lockstep holds its "
                "next frame while there is one)", throttle_duration_sec=5.0)
        return self.rivals
