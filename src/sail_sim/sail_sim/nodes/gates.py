"""What lockstep waits for besides the boats' answers: start signals before frame 0, pacers after it.

``StartSignals``: the latched ``std_msgs/Bool`` topics of ``lockstep_start_after``; frame 0 waits until
each has said true. ``Pacers``: the ``rosgraph_msgs/Clock`` topics of ``lockstep_paced_by``, on which a
node that takes every frame without answering (a bag recorder) says the newest frame it has taken all
of; ``sail_sim.core.Pacing`` decides when a frame may be published.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
import time

from rclpy.node import Node, NodeNameNonExistentError
from rosgraph_msgs.msg import Clock
from sail_common.clock import frame_of, stamp_ns
from sail_common.qos import LATCHED, PACING_WINDOW_FRAMES
from sail_common.world import TOPIC as WORLD_TOPIC
from std_msgs.msg import Bool

from sail_sim.core import Pacing

GRAPH_TOPICS = frozenset({"/rosout", "/parameter_events"})  # every rclpy node's own endpoints


def listens(name: str, topics: Iterable[str], world_topic: str = WORLD_TOPIC) -> bool:
    """Whether the node of fully qualified ``name``, which takes the world description, has made its frame
    endpoints: a topic besides the description, /rosout, /parameter_events and its own (under ``name``). A node
    makes them once it has taken the world (in ``WorldListener``'s callback, after compiling its kernels)."""
    own = name.rstrip("/") + "/"
    return any(t != world_topic and t not in GRAPH_TOPICS and not t.startswith(own) for t in topics)


def world_nodes(node: Node, world_topic: str = WORLD_TOPIC) -> dict[str, bool]:
    """The other nodes on the graph that subscribe to the world description, by fully qualified name, each with
    whether it ``listens``; one that does not yet is starting (it waits for the world, or compiles)."""
    found = {}
    for name, namespace in node.get_node_names_and_namespaces():
        qualified = f"{namespace.rstrip('/')}/{name}"
        if qualified == node.get_fully_qualified_name():
            continue
        try:
            subscribed = {t for t, _ in node.get_subscriber_names_and_types_by_node(name, namespace)}
            published = {t for t, _ in node.get_publisher_names_and_types_by_node(name, namespace)}
        except NodeNameNonExistentError:  # it left the graph meanwhile
            continue
        if world_topic in subscribed:
            found[qualified] = listens(qualified, subscribed | published, world_topic)
    return found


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
