"""Count dropped inputs by fault and publish the counts, so tests and users can audit them.

Every node that validates input owns one ``FaultCounter``. ``drop(topic, fault)``
adds one to its count, publishes all counts as JSON on ``~/input_faults`` (std_msgs/String,
transient-local, so a late subscriber sees the current totals) and warns, naming the topic
and the fault: through ``summary`` (``sail_common.summary.Summary``), the first at once and the
ones after it as one line per SUMMARY_EVERY_S with their counts, so that a fault that repeats
every frame does not flood the log. ``count`` does the same for a fault of an input that is not
a dropped message (a service reply that never came, a state another node changed). The node's
other repeated warnings go through ``summary`` too, so they share its lines.
"""

from __future__ import annotations

from collections import Counter
import json
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import String

from sail_common.qos import LATCHED
from sail_common.summary import SUMMARY_EVERY_S, Summary

TICK_EVERY_S = 1.0  # how often the summary is asked to say what it has counted


class FaultCounter:
    """Counts and reports dropped messages per ``topic:fault``."""

    def __init__(self, node: Node, publish_every: int = 1, summary_every_s: float = SUMMARY_EVERY_S):
        self._node = node
        self._counts: Counter[str] = Counter()
        self._publisher = node.create_publisher(String, "~/input_faults", LATCHED)
        self._publish_every = max(1, publish_every)
        self.summary = Summary(summary_every_s, time.monotonic, node.get_logger().warning)
        node.create_timer(TICK_EVERY_S, self.summary.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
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

    def count(self, topic: str, fault: str, warning: str | None) -> None:
        """Record one ``topic:fault`` that is not a dropped message (a lost reply, a change made by another
        node), warning ``warning`` through the summary (None: the caller warns, once for several counts)."""
        self._counts[f"{topic}:{fault}"] += 1
        if warning is not None:
            self.summary.add(warning)
        if self.total % self._publish_every == 0:
            self.publish()

    def publish(self) -> None:
        """Publish the current counts as a JSON object."""
        self._publisher.publish(String(data=json.dumps(dict(sorted(self._counts.items())))))
