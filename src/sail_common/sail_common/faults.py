"""Count dropped inputs by fault and publish the counts, so tests and users can audit them.

Every node that validates input owns one ``FaultCounter``. ``drop(topic, fault)``
logs a throttled warning naming the topic and the fault, adds one to its count,
and publishes all counts as JSON on ``~/input_faults`` (std_msgs/String,
transient-local, so a late subscriber sees the current totals). ``count`` does the
same for a fault of an input that is not a dropped message (a service reply that
never came, a state another node changed).
"""

from __future__ import annotations

from collections import Counter
import json

from rclpy.node import Node
from std_msgs.msg import String

from sail_common.qos import LATCHED

WARN_EVERY_S = 2.0


class FaultCounter:
    """Counts and reports dropped messages per ``topic:fault``."""

    def __init__(self, node: Node, publish_every: int = 1):
        self._node = node
        self._counts: Counter[str] = Counter()
        self._publisher = node.create_publisher(String, "~/input_faults", LATCHED)
        self._publish_every = max(1, publish_every)
        self.publish()

    @property
    def counts(self) -> dict[str, int]:
        """The counts so far, keyed ``topic:fault``."""
        return dict(self._counts)

    @property
    def total(self) -> int:
        """All dropped messages so far."""
        return sum(self._counts.values())

    def drop(self, topic: str, fault: str) -> None:
        """Record one dropped message on ``topic`` for ``fault`` (a short phrase)."""
        self.count(topic, fault, f"dropped a message on {topic}: {fault}")

    def count(self, topic: str, fault: str, warning: str) -> None:
        """Record one ``topic:fault`` that is not a dropped message (a lost reply, a change made by another
        node), logging ``warning``, throttled, with the count so far."""
        key = f"{topic}:{fault}"
        self._counts[key] += 1
        self._node.get_logger().warning(f"{warning} ({self._counts[key]} so far)", throttle_duration_sec=WARN_EVERY_S)
        if self.total % self._publish_every == 0:
            self.publish()

    def publish(self) -> None:
        """Publish the current counts as a JSON object."""
        self._publisher.publish(String(data=json.dumps(dict(sorted(self._counts.items())))))
