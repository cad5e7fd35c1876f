"""What the boat's nodes share: frame names from the namespace, the QoS of their streams, stamps in seconds."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from rclpy.node import Node
from sail_common.qos import LOCKSTEP, SENSOR

QOS_CHOICES = ("sensor_data", "reliable")
QOS_DESCRIPTION = ("sensor_data: ROS's sensor-data profile (best effort, keep-last 5), as drivers publish; reliable: "
                   "reliable keep-last 10 (recording, tests). A best-effort subscription hears either")


def stream_qos(name: str):
    """The QoS profile of a QOS_CHOICES name."""
    return {"sensor_data": SENSOR, "reliable": LOCKSTEP}[name]


def frame_prefix(node: Node, given: str) -> str:
    """``given``, or the node's namespace as a frame prefix: ``teacher/`` under ``/teacher``, ``''`` at the root."""
    if given:
        return given
    namespace = node.get_namespace().strip("/")
    return f"{namespace}/" if namespace else ""


def seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9
