"""The world description on the graph: the sim publishes it latched, every other node reads it at start-up.

``publish_world(node, description)`` publishes it on ``/world_description`` (std_msgs/String
JSON, transient-local). ``WorldListener(node, on_world)`` subscribes and calls ``on_world``
once, with the first valid description; a node creates its per-frame subscriptions and
publishers there, so that it takes part in no frame before it knows the world. A malformed
description is counted on the node's fault counter (when given) and ignored; a later one that
differs from the first is logged as an error and ignored (a node never changes worlds mid-run).
A later one equal to the first comes from a sim that (re)started the same world, whose frame
count starts anew: it is logged once and ``on_restart()`` (when given) lets the node forget its
open frames at once instead of waiting for the new stamps to prove themselves, and take the new
sim's frames that came before the news (``FrameAssembler.restart``).
An exception of ``on_world`` (a ``WorldMismatch``: the node's own settings disagree with the
world) ends the node through ``sail_common.runtime.run`` with a one-line error.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node
from std_msgs.msg import String

from sail_common.qos import LATCHED
from sail_common.world import TOPIC, WorldDescription


def publish_world(node: Node, description: WorldDescription, topic: str = TOPIC):
    """Publish ``description`` latched on ``topic``; returns the publisher (keep it alive)."""
    publisher = node.create_publisher(String, topic, LATCHED)
    publisher.publish(String(data=description.to_json()))
    return publisher


class WorldListener:
    """Calls ``on_world(description)`` once, with the first valid world description."""

    def __init__(self, node: Node, on_world: Callable[[WorldDescription], None], faults=None, topic: str = TOPIC,
                 on_restart: Callable[[], None] | None = None):
        self._node = node
        self._on_world = on_world
        self._on_restart = on_restart
        self._faults = faults
        self.restarts = 0
        self.description: WorldDescription | None = None
        self.subscription = node.create_subscription(String, topic, self._on_message, LATCHED)

    def _on_message(self, msg: String) -> None:
        try:
            description = WorldDescription.from_json(msg.data)
        except ValueError as exc:
            if self._faults is not None:
                self._faults.drop(self.subscription.topic_name, "malformed world description")
            self._node.get_logger().error(f"ignored a malformed world description: {exc}")
            return
        if self.description is not None:
            if description != self.description:
                self._node.get_logger().error(
                    "ignored a world description that differs from the one this node started with "
                    "(another world on the same graph?); restart the node to follow it",
                    throttle_duration_sec=5.0)
            else:
                self.restarts += 1
                self._node.get_logger().warning("a sim (re)started this world: following its frames from its "
                                                "frame count")
                if self._on_restart is not None:
                    self._on_restart()
            return
        self.description = description
        self._on_world(description)
