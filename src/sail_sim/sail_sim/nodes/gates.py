"""What lockstep waits for besides the boats' answers: start signals before frame 0, pacers after it.

``StartSignals``: the latched ``std_msgs/Bool`` topics of ``lockstep_start_after``; frame 0 waits until
each has said true. ``Pacers``: the ``rosgraph_msgs/Clock`` topics of ``lockstep_paced_by``, on which a
node that takes every frame without answering (a bag recorder) says the newest frame it has taken all
of; ``sail_sim.core.Pacing`` decides when a frame may be published.
"""

from __future__ import annotations

from collections.abc import Callable
import time

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sail_common.clock import frame_of, stamp_ns
from sail_common.qos import LATCHED, PACING_WINDOW_FRAMES
from std_msgs.msg import Bool

from sail_sim.core import Pacing


class StartSignals:
    """The latched Bool topics frame 0 waits for (``lockstep_start_after``), and what each said last."""

    def __init__(self, node: Node, topics: list):
        self._said = dict.fromkeys(topics, False)
        for topic in topics:
            node.create_subscription(Bool, topic, lambda m, t=topic: self._said.update({t: m.data}), LATCHED)

    def waiting(self) -> list[str]:
        """The topics that have not said true."""
        return [topic for topic, said in self._said.items() if not said]


class Pacers:
    """The pacers' progress (``lockstep_paced_by``) into ``Pacing``, a frame at most PACING_WINDOW_FRAMES
    ahead of each; ``on_progress`` runs after each report (the sim steps a frame held for it)."""

    def __init__(self, node: Node, topics: list, rate_hz: float, timeout_s: float, qos,
                 on_progress: Callable[[], None]):
        self.pacing = Pacing(topics, PACING_WINDOW_FRAMES, timeout_s, time.monotonic)
        self._node = node
        self._rate_hz = rate_hz
        self._on_progress = on_progress
        self._silence = f"no progress from a pacer of {topics} within {timeout_s} s"
        for topic in topics:
            node.create_subscription(Clock, topic, lambda m, t=topic: self._report(t, m), qos)

    @property
    def timeouts(self) -> int:
        """Times a pacer was passed over: it held a frame for the timeout."""
        return self.pacing.timeouts

    def _report(self, topic: str, msg: Clock) -> None:
        self.pacing.report(topic, frame_of(stamp_ns(msg.clock), self._rate_hz))
        self._on_progress()

    def may_publish(self, frame: int) -> bool:
        """Whether ``frame`` may be published now (warns when a pacer is passed over)."""
        passed_over = self.pacing.timeouts
        if not self.pacing.may_publish(frame):
            return False
        if self.pacing.timeouts > passed_over:
            self._node.get_logger().warning(
                f"lockstep: {self._silence} at frame {frame}; going on without it until it catches up "
                f"({self.pacing.timeouts} times so far)", throttle_duration_sec=2.0)
        return True
