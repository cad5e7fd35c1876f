"""bag_recorder_node (node ``sail_bag_recorder``): the session's topics into a rosbag2 file.

Subscribes to every topic of ``sail_bringup.session_bag.session_topics(boats)`` with its real type and
takes each message as the CDR bytes that were published (a raw subscription: the bytes
``rclpy.serialization.serialize_message`` gives for the message), written to the bag at the
message's sim-time stamp (``session_bag``). The subscriptions exist from the start, so a recorder made
before the sim hears frame 0. On shutdown (or when the node is destroyed) the bag is closed: its
storage file finished and metadata.yaml written. ``~/ready`` (latched ``std_msgs/Bool``) turns true once
every per-frame topic (a stream or a command) has a matched publisher: a lockstep sim given it in
``lockstep_start_after`` publishes frame 0 only then, so the bag has the session from frame 0 whatever
the order the nodes were discovered in. ``~/progress`` (``rosgraph_msgs/Clock``) is the newest frame whose
stamped streams the recorder has all taken: a lockstep sim given it in ``lockstep_paced_by`` publishes at
most a few frames ahead of it, so a recorder slower than the graph holds it back instead of losing
messages. (The commands are taken with the streams: one message per ready subscription per executor
pass, and a frame's command comes after its streams.) Parameters: ``path`` (a new folder), ``storage``
(``mcap`` or ``sqlite3``), ``compress`` (zstd MCAP chunks), ``boats``, ``mode`` (the streams' QoS).
"""

from __future__ import annotations

from dataclasses import dataclass
import importlib
import os
import sys

from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sail_common.faults import FaultCounter
from sail_common.params import ParamSpec, declare
from sail_common.qos import LATCHED, STEPPING_MODES, stream_qos
from sail_common.runtime import run
from std_msgs.msg import Bool

from sail_bringup.session_bag import STORAGES, SessionBagWriter, SessionTopic, cdr_stamp_ns, session_topics

SPECS = [
    ParamSpec("path", "", "the bag to write: a folder that does not exist yet", read_only=True,
              check=lambda v: None if v else "path must name the bag's folder"),
    ParamSpec("storage", "mcap", "the bag's storage", choices=tuple(STORAGES), read_only=True),
    ParamSpec("compress", True, "compress MCAP chunks with zstd (sqlite3 is never compressed)", read_only=True),
    ParamSpec("boats", ["teacher", "robot1", "robot2"], "the boats whose topics are recorded", read_only=True),
    ParamSpec("mode", "realtime", "stepping mode of the sim (the per-frame streams' QoS)", choices=STEPPING_MODES,
              read_only=True),
]
# Deep reader queues: the recorder shares the executor with the graph and must not lose a message it was
# slow to take (a reliable writer keeps only its own depth for an unacknowledged reader).
READER_DEPTH = 1000
PER_FRAME_KINDS = ("stream", "reliable")  # session_bag's QoS kinds of the topics written every frame
READY_CHECK_S = 0.02
NODE_NAME = "sail_bag_recorder"
READY_TOPIC = f"/{NODE_NAME}/ready"  # ~/ready as resolved without a namespace
PROGRESS_TOPIC = f"/{NODE_NAME}/progress"


@dataclass(frozen=True)
class RecorderSettings:
    path: str
    storage: str
    compress: bool
    boats: list
    mode: str


def message_class(msgtype: str):
    """The rclpy message class of a ROS 2 type name (``nav_msgs/msg/Odometry``)."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def reader_qos(kind: str, mode: str) -> QoSProfile:
    """A subscription that matches the publisher of a topic of ``kind`` (session_bag.QOS_KINDS) and queues deep."""
    best_effort = kind == "stream" and mode == "realtime"
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=READER_DEPTH,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if kind == "latched" else DurabilityPolicy.VOLATILE)


class BagRecorderNode(Node):
    """Raw subscriptions to the session's topics, each message into the bag at its sim-time stamp."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.settings = s = declare(self, SPECS, RecorderSettings)
        if os.path.lexists(s.path):
            raise InvalidParameterValueException("path", s.path, "exists already: a bag is written to a new folder")
        self.faults = FaultCounter(self)
        self.topics = session_topics(s.boats)
        self.bag = SessionBagWriter(s.path, s.storage, s.compress)
        self.clock_ns = 0  # the newest /clock: the timestamp of unstamped messages
        self._per_frame = []  # the subscriptions that must have a publisher before ~/ready is true
        # the newest stamp taken of each stamped stream (~/progress is their least), -1 before the first
        self._newest = {t.name: -1 for t in self.topics if t.qos == "stream" and t.stamped}
        self._progress_ns = -1
        for topic in self.topics:
            self.bag.add(topic, s.mode)
            sub = self.create_subscription(message_class(topic.msgtype), topic.name,
                                           lambda data, t=topic: self._on_message(t, data),
                                           reader_qos(topic.qos, s.mode), raw=True)
            if topic.qos in PER_FRAME_KINDS:
                self._per_frame.append(sub)
        self._ready_pub = self.create_publisher(Bool, "~/ready", LATCHED)
        self._ready_pub.publish(Bool(data=False))
        self._ready_timer = self.create_timer(READY_CHECK_S, self._check_ready)
        self._progress_pub = self.create_publisher(Clock, "~/progress", stream_qos(s.mode))
        self.get_logger().info(f"recording {len(self.topics)} topics of boats {s.boats} to {s.path} "
                               f"({s.storage}, {s.mode})")

    def _check_ready(self) -> None:
        if all(sub.get_publisher_count() > 0 for sub in self._per_frame):
            self._ready_pub.publish(Bool(data=True))
            self._ready_timer.cancel()
            self.get_logger().info(f"ready: each of the {len(self._per_frame)} per-frame topics has a publisher")

    def _on_message(self, topic: SessionTopic, data: bytes) -> None:
        if self.bag.closed:
            return
        if topic.stamped:
            try:
                stamp = cdr_stamp_ns(data)
            except ValueError as exc:
                self.faults.drop(topic.name, str(exc))
                return
            if topic.name == "/clock":
                self.clock_ns = stamp
        else:
            stamp = self.clock_ns
        self.bag.write(topic.name, stamp, data)
        if topic.name in self._newest:
            self._taken(topic.name, stamp)

    def _taken(self, name: str, stamp: int) -> None:
        """Publish ~/progress if ``stamp`` of ``name`` advances the least newest stamp of the streams."""
        previous = self._newest[name]
        self._newest[name] = max(previous, stamp)
        if previous == self._progress_ns:
            least = min(self._newest.values())
            if least > self._progress_ns:
                self._progress_ns = least
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = divmod(least, 1_000_000_000)
                self._progress_pub.publish(msg)

    @property
    def message_count(self) -> int:
        return sum(self.bag.counts.values())

    def close(self) -> None:
        """Finish the bag (a second call does nothing)."""
        if not self.bag.closed:
            self.bag.close()
            self.get_logger().info(f"wrote {self.message_count} messages to {self.settings.path}")

    def on_shutdown(self) -> None:
        self.close()

    def destroy_node(self):
        if hasattr(self, "bag"):
            self.close()
        return super().destroy_node()


def main(args=None):
    sys.exit(run(BagRecorderNode, args))


if __name__ == "__main__":
    main()
