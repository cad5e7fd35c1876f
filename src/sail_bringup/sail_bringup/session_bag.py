"""A session's topics as a rosbag2 file, written and read with ``rosbags`` (no rclpy here).

A bag is a rosbag2 folder: ``metadata.yaml`` and one storage file, MCAP (``<name>.mcap``, Jazzy's
default, its chunks zstd-compressed) or sqlite3 (``<name>.db3``), metadata version 9, as ``ros2 bag
record`` writes on Jazzy; ``ros2 bag info`` and ``ros2 bag play`` read it. Each topic is one
connection with its ROS 2 type, the type's message definition and RIHS01 hash (Jazzy's, from rosbags'
``ROS2_JAZZY`` typestore, which are the installed interfaces' hashes: tested) and the QoS its
publisher offers. Every message is stored as the CDR bytes that were published, so a reader gets
the messages bit for bit.

Each message's bag timestamp is sim time: a stamped message's own ``header.stamp`` (``/clock``: its
``clock``), an unstamped one (strings, Bool, MarkerArray) the newest ``/clock`` heard before it, which
is what ``ros2 bag record --use-sim-time`` does.

``session_topics(boats)`` is the graph's topic table: per boat its sim outputs, state, events,
commands and anchoring; the world's ``/clock``, ``/wind``, ``/world_description``, course markers
and the agent's phase and summed reward.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
import os
from pathlib import Path
import struct

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
BAG_VERSION = 9  # the metadata version Jazzy's rosbag2 writes
# QoS of a topic's publisher: ``stream`` is the per-frame streams' (reliable in lockstep, best effort in
# realtime), ``reliable`` reliable keep-last 10 (commands, diagnostics), ``latched`` transient-local keep-last 1.
QOS_KINDS = ("stream", "reliable", "latched")
# ROS 2's "infinite" duration as rosbag2 writes it in metadata.yaml.
_INFINITE = QosTime(9223372036, 854775807)


@dataclass(frozen=True)
class SessionTopic:
    """One topic of the session: its absolute name, ROS 2 type, publisher QoS kind, and whether its
    messages start with a stamp (a ``std_msgs/Header``, or ``rosgraph_msgs/Clock``'s time)."""

    name: str
    msgtype: str
    qos: str
    stamped: bool


# (relative name, type, QoS kind, stamped) per boat, under /<boat>/
BOAT_TOPICS = (
    ("odom", "nav_msgs/msg/Odometry", "stream", True),
    ("apparent_wind", "geometry_msgs/msg/Vector3Stamped", "stream", True),
    ("scan/target", "sensor_msgs/msg/LaserScan", "stream", True),
    ("scan/boundary", "sensor_msgs/msg/LaserScan", "stream", True),
    ("reward", "sensor_msgs/msg/PointCloud2", "stream", True),
    ("state", "sensor_msgs/msg/PointCloud2", "stream", True),
    ("event", "std_msgs/msg/String", "stream", False),
    ("cmd_vel", "geometry_msgs/msg/TwistStamped", "reliable", True),
    ("anchored", "std_msgs/msg/Bool", "latched", False),
)
WORLD_TOPICS = (
    SessionTopic("/clock", "rosgraph_msgs/msg/Clock", "stream", True),
    SessionTopic("/wind", "geometry_msgs/msg/Vector3Stamped", "stream", True),
    SessionTopic("/world_description", "std_msgs/msg/String", "latched", False),
    SessionTopic("/course/markers", "visualization_msgs/msg/MarkerArray", "latched", False),
    SessionTopic("/sail_agent/phase", "std_msgs/msg/String", "latched", False),
    SessionTopic("/sail_agent/summed_reward", "std_msgs/msg/Float64MultiArray", "latched", False),
)


def session_topics(boats: Iterable[str]) -> list[SessionTopic]:
    """The graph's topics for ``boats``: the world's, then each boat's."""
    topics = list(WORLD_TOPICS)
    for boat in boats:
        topics += [SessionTopic(f"/{boat}/{name}", msgtype, qos, stamped)
                   for name, msgtype, qos, stamped in BOAT_TOPICS]
    return topics


def cdr_stamp_ns(data: bytes | memoryview) -> int:
    """The stamp (ns) a CDR message starts with: its header's, or a Clock's time. The 4-byte encapsulation
    header says the byte order (0x0001 little-endian, 0x0000 big-endian); ``int32 sec`` and ``uint32 nanosec``
    follow it, aligned."""
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError(f"not a CDR message that starts with a stamp ({len(data)} bytes)")
    sec, nanosec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nanosec


def offered_qos(kind: str, mode: str) -> Qos:
    """The QoS a topic of ``kind`` is published with in stepping ``mode`` (sail_common.qos, as rosbags' Qos)."""
    if kind not in QOS_KINDS:
        raise ValueError(f"unknown QoS kind {kind!r}; expected one of {QOS_KINDS}")
    if kind == "latched":
        history, depth, reliability, durability = QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, \
            QosDurability.TRANSIENT_LOCAL
    elif kind == "stream" and mode == "realtime":
        history, depth, reliability, durability = QosHistory.KEEP_LAST, 5, QosReliability.BEST_EFFORT, \
            QosDurability.VOLATILE
    else:
        history, depth, reliability, durability = QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, \
            QosDurability.VOLATILE
    return Qos(history, depth, reliability, durability, _INFINITE, _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE,
               False)


class SessionBagWriter:
    """A new rosbag2 folder at ``path``; ``add`` a topic, ``write`` its CDR messages, ``close`` at the end.

    The folder must not exist (rosbags never overwrites). ``compress`` compresses MCAP chunks with zstd
    (storage-side, which ros2 bag reads natively); sqlite3 is written uncompressed.
    """

    def __init__(self, path: str | os.PathLike, storage: str = "mcap", compress: bool = True):
        if storage not in STORAGES:
            raise ValueError(f"storage must be one of {sorted(STORAGES)}, got {storage!r}")
        self.path = Path(path)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
        if compress and storage == "mcap":
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def add(self, topic: SessionTopic, mode: str) -> None:
        """A connection for ``topic`` with its type's definition and the QoS offered in ``mode``."""
        self._connections[topic.name] = self._writer.add_connection(
            topic.name, topic.msgtype, typestore=TYPESTORE, offered_qos_profiles=[offered_qos(topic.qos, mode)])
        self.counts[topic.name] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """One message of ``topic``: its CDR bytes at ``timestamp_ns`` (sim time)."""
        self._writer.write(self._connections[topic], timestamp_ns, data)
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the storage file and write metadata.yaml (a second call does nothing)."""
        if not self.closed:
            self.closed = True
            self._writer.close()
