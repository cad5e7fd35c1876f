"""Helpers of the graph fault tests: malformed-message injection and fault counts.

- ``Malformed``: one kind of bad message for one input topic: every node that must drop it, the
  ``topic:fault`` key each counts it under on its ``~/input_faults``, and how to build it.
- ``MALFORMED_KINDS``: every kind, per input topic of the standard graph, read off each node's
  validation (sim_node's answers, perception_node's scans and wind, agent_node's records and odom
  and its pairing by stamp, autopilot_node's odom and wind).
- ``Injector``: a node with a reliable publisher on every input topic of every boat; it sends
  malformed messages and keeps the ledger of what each node must have counted.
- ``FaultWatch``: subscribes to every node's ``~/input_faults`` and keeps the latest JSON counts.
- ``KernelsAtFrameZero``: the numba kernels typed anew while an in-process graph's frames run.

The stamps decide what a kind costs. Scans and wind carry the current frame's stamp: validation
must reject them before they reach perception's pairing. The agent's inputs carry frame 0's stamp,
stepped long before (the injection starts after the teacher's first round): each is counted for
what is wrong with it and, as a part of a frame far behind the agent's frame window, ``stamp far
behind`` (a malformed message with a valid stamp is still a part of its frame), so none costs a
real frame. An answer on cmd_vel for frame 0 is late at the sim, one stamped between frames answers no
frame the sim published: both are dropped without changing the boat's command.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
import json
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP
from sail_common.records import REWARD, RecordLayout
from sail_common.testing import compiled_kernels
from sail_common.wire import UNREADABLE
from sail_perception.core import NAN_RANGE, NEGATIVE_RANGE, WRONG_RAY_COUNT, NearnessFourier
from sensor_msgs.msg import LaserScan, PointCloud2, PointField
from std_msgs.msg import String

N_RAYS = 360
STATE = RecordLayout(NearnessFourier().layout)  # the state record perception publishes with its defaults
SIM = "/sail_sim"
AGENT = "/sail_agent"
AUTOPILOT = "/sail_autopilot"
FRAME_0 = Time()  # the stamp of frame 0: stepped before any injection
NO_FRAME = Time(sec=1_000_000, nanosec=1)  # a stamp of no frame at any frame rate the sim allows


def perception_node(boat: str) -> str:
    """The fully qualified name of a boat's perception node."""
    return f"/{boat}/sail_perception"


def faults_topic(node: str) -> str:
    """The ``~/input_faults`` topic of a node given by its fully qualified name (or a root name)."""
    return f"{node if node.startswith('/') else '/' + node}/input_faults"


def _scan(stamp: Time, ranges: Iterable[float], angle_min: float = 0.0,
          angle_increment: float = math.radians(1.0)) -> LaserScan:
    msg = LaserScan()
    msg.header.stamp = stamp
    msg.angle_min = angle_min
    msg.angle_increment = angle_increment
    msg.angle_max = angle_min + (N_RAYS - 1) * angle_increment
    msg.range_max = 1.0e6
    msg.ranges = [float(r) for r in ranges]
    return msg


def _ranges_with(bad: float) -> list[float]:
    """A plausible scan (misses everywhere, a wall at 20 m ahead) with one bad ray."""
    ranges = [math.inf] * N_RAYS
    ranges[0:30] = [20.0] * 30
    ranges[123] = bad
    return ranges


def _command(stamp: Time, rate: float) -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp = stamp
    msg.twist.angular.z = rate
    return msg


def _wind(stamp: Time, x: float, y: float) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.vector.x, msg.vector.y = x, y
    return msg


def _record(blocks: list[tuple[str, int]], values: list[float]) -> PointCloud2:
    """A record of frame 0 with the given blocks (not necessarily the state's)."""
    return RecordLayout(blocks).message(np.array(values), FRAME_0)


def _state_with(bad: float | None) -> PointCloud2:
    """A state record of frame 0, with one value replaced by ``bad`` (None: a valid state)."""
    values = np.full(STATE.size, 0.1)
    if bad is not None:
        values[40] = bad
    return STATE.message(values, FRAME_0)


def _float64_state() -> PointCloud2:
    """The state's blocks as float64: a record, but not of float32 blocks."""
    msg = _state_with(None)
    msg.fields = [PointField(name=f.name, offset=2 * f.offset, datatype=PointField.FLOAT64, count=f.count)
                  for f in msg.fields]
    msg.point_step = msg.row_step = 2 * STATE.point_step
    msg.data = np.full(STATE.size, 0.1).tobytes()
    return msg


def _odom_nan() -> Odometry:
    """NaN in what each odom consumer checks: the pose (both), the yaw rate (the agent), the velocity."""
    msg = Odometry()
    msg.header.stamp = FRAME_0
    msg.header.frame_id = "map"
    msg.pose.pose.position.x = math.nan
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.angular.z = math.nan
    return msg


def _truncated(msg) -> bytes:
    """A valid message's serialised bytes cut in half: what no reader, rclpy's included, can deserialise."""
    data = serialize_message(msg)
    return data[: len(data) // 2]


Drops = Callable[[str, str], list[tuple[str, str]]]  # (boat, teacher boat) -> [(node, 'topic:fault')]


@dataclass(frozen=True)
class Malformed:
    """One kind of malformed message on one input topic (under /<boat>/, or a world topic)."""

    leaf: str  # the topic under /<boat>/, or the absolute name of a world topic
    name: str  # what is wrong, for messages
    drops: Drops  # every node that must drop it (fully qualified name) and the keys it counts it under
    build: Callable[[Time], object]  # the current frame's stamp -> the message


def _by(node: str | Callable[[str], str], *faults: Callable[[str], str]) -> Drops:
    """One node drops it, counting it under each key (a key may name the boat)."""
    return lambda boat, _teacher: [(node(boat) if callable(node) else node, key(boat)) for key in faults]


def _scan_kinds(leaf: str) -> list[Malformed]:
    def drops(fault):
        return _by(perception_node, lambda _boat: f"{leaf}:{fault}")  # perception's topics are relative

    good = _ranges_with(20.0)
    return [
        Malformed(leaf, "NaN range", drops(NAN_RANGE), lambda s: _scan(s, _ranges_with(math.nan))),
        Malformed(leaf, "negative range", drops(NEGATIVE_RANGE), lambda s: _scan(s, _ranges_with(-3.0))),
        Malformed(leaf, "-inf range", drops(NEGATIVE_RANGE), lambda s: _scan(s, _ranges_with(-math.inf))),
        Malformed(leaf, "359 rays", drops(WRONG_RAY_COUNT), lambda s: _scan(s, good[:-1])),
        Malformed(leaf, "0.5 deg increment", drops("wrong angle_increment"),
                  lambda s: _scan(s, good, angle_increment=math.radians(0.5))),
        Malformed(leaf, "angle_min -pi", drops("wrong angle_min"), lambda s: _scan(s, good, angle_min=-math.pi)),
        Malformed(leaf, "truncated bytes", drops(UNREADABLE), lambda s: _truncated(_scan(s, good))),
    ]


def _agent(leaf: str, fault: str | None) -> Drops:
    """The agent counts a part of frame 0 for its fault (if any) and as far behind the current frame."""
    keys = [lambda b: f"{b}/{leaf}:{fault}"] if fault is not None else []
    return _by(AGENT, *keys, lambda b: f"{b}/{leaf}:stamp far behind")


def _odom_drops(boat: str, teacher: str) -> list[tuple[str, str]]:
    return _odom_fault(boat, teacher, "non-finite position", _agent("odom", "non-finite position"))


def _odom_fault(boat: str, teacher: str, fault: str, agent: Drops) -> list[tuple[str, str]]:
    drops = agent(boat, teacher)
    # The autopilot drives the teacher boat from its odom and watches the robots' (its takeover_boats).
    drops.append((AUTOPILOT, f"{boat}/odom:{fault}"))
    return drops


def _sim(fault: str) -> Drops:
    return _by(SIM, lambda b: f"{b}/cmd_vel:{fault}")


MALFORMED_KINDS: dict[str, list[Malformed]] = {
    "cmd_vel": [
        *(Malformed("cmd_vel", f"angular.z {v}", _sim("non-finite angular.z"), lambda s, v=v: _command(s, v))
          for v in (math.nan, math.inf, -math.inf)),
        Malformed("cmd_vel", "an answer to frame 0", _sim("late answer (its frame was stepped)"),
                  lambda _s: _command(FRAME_0, 0.0)),
        Malformed("cmd_vel", "an answer to no frame", _sim("answer to a frame never published"),
                  lambda _s: _command(NO_FRAME, 0.0)),
        Malformed("cmd_vel", "truncated bytes", _sim(UNREADABLE), lambda s: _truncated(_command(s, 0.0))),
    ],
    "scan/target": _scan_kinds("scan/target"),
    "scan/boundary": _scan_kinds("scan/boundary"),
    "apparent_wind": [
        Malformed("apparent_wind", name, _by(perception_node, lambda _b: "apparent_wind:non-finite apparent wind"),
                  lambda s, xy=xy: _wind(s, *xy))
        for name, xy in (("NaN x", (math.nan, 1.0)), ("inf y", (2.0, math.inf)), ("-inf x", (-math.inf, 0.0)))
    ] + [Malformed("apparent_wind", "truncated bytes", _by(perception_node, lambda _b: f"apparent_wind:{UNREADABLE}"),
                   lambda s: _truncated(_wind(s, 1.0, 1.0)))],
    "state": [
        Malformed("state", "71 values", _agent("state", f"71 values, expected {STATE.size}"),
                  lambda _s: _record(STATE.blocks[:2] + (("apparent_wind", 1),), [0.1] * 71)),
        Malformed("state", "73 values", _agent("state", f"73 values, expected {STATE.size}"),
                  lambda _s: _record(STATE.blocks[:2] + (("apparent_wind", 3),), [0.1] * 73)),
        Malformed("state", "a NaN", _agent("state", "non-finite value"), lambda _s: _state_with(math.nan)),
        Malformed("state", "an inf", _agent("state", "non-finite value"), lambda _s: _state_with(math.inf)),
        Malformed("state", "float64 blocks",
                  _agent("state", f"fields {[(n, c) for n, c in STATE.blocks]} are not float32 blocks"),
                  lambda _s: _float64_state()),
        Malformed("state", "a valid state of frame 0", _agent("state", None), lambda _s: _state_with(None)),
        Malformed("state", "truncated bytes", _by(AGENT, lambda b: f"{b}/state:{UNREADABLE}"),
                  lambda _s: _truncated(_state_with(None))),
    ],
    "reward": [
        *(Malformed("reward", f"reward {v}", _agent("reward", "non-finite reward"),
                    lambda _s, v=v: REWARD.message(np.array([v]), FRAME_0))
          for v in (math.nan, math.inf)),
        Malformed("reward", "two values", _agent("reward", f"8 bytes (point_step 8), expected {REWARD.point_step}"),
                  lambda _s: _record([("reward", 2)], [1.0, 2.0])),
        Malformed("reward", "a valid reward of frame 0", _agent("reward", None),
                  lambda _s: REWARD.message(np.array([-1.0]), FRAME_0)),
        Malformed("reward", "truncated bytes", _by(AGENT, lambda b: f"{b}/reward:{UNREADABLE}"),
                  lambda _s: _truncated(REWARD.message(np.array([-1.0]), FRAME_0))),
    ],
    "odom": [Malformed("odom", "NaN pose and yaw rate", _odom_drops, lambda _s: _odom_nan()),
             Malformed("odom", "truncated bytes",
                       lambda b, t: _odom_fault(b, t, UNREADABLE, _by(AGENT, lambda b: f"{b}/odom:{UNREADABLE}")),
                       lambda _s: _truncated(_odom_nan()))],
    # The true wind, which the autopilot reads.
    "/wind": [
        Malformed("/wind", name, _by(AUTOPILOT, lambda _b: "wind:non-finite wind"), lambda s, xy=xy: _wind(s, *xy))
        for name, xy in (("NaN x", (math.nan, 1.0)), ("inf y", (2.0, math.inf)))
    ] + [Malformed("/wind", "truncated bytes", _by(AUTOPILOT, lambda _b: f"wind:{UNREADABLE}"),
                   lambda s: _truncated(_wind(s, 1.0, 1.0)))],
}
WORLD_TOPICS = ("/wind",)

MSG_TYPES = {
    "cmd_vel": TwistStamped, "scan/target": LaserScan, "scan/boundary": LaserScan, "apparent_wind": Vector3Stamped,
    "state": PointCloud2, "reward": PointCloud2, "odom": Odometry, "/wind": Vector3Stamped,
}


def topic_leaf(topic: str) -> str:
    """'/robot1/scan/target' -> 'scan/target'; a world topic is its own leaf."""
    return topic if topic in WORLD_TOPICS else topic.split("/", 2)[2]


class Injector(Node):
    """Publishes malformed messages on every input topic of every boat; keeps the expected fault counts."""

    def __init__(self, boats: Iterable[str], teacher_boat: str, **kwargs):
        super().__init__("fault_injector", **kwargs)
        self.boats = list(boats)
        self.teacher_boat = teacher_boat
        self.expected: dict[str, Counter] = {}  # node -> Counter of 'topic:fault'
        self.sent = 0
        self.sent_by_kind: Counter[tuple[str, str]] = Counter()  # (leaf, kind name) -> messages sent
        self._cursor: Counter[str] = Counter()
        self._injectors = {}
        for topic in self.topics():
            leaf = topic_leaf(topic)
            qos = COMMAND if leaf == "cmd_vel" else LOCKSTEP  # what the nodes subscribe with, reliable
            self._injectors[topic] = self.create_publisher(MSG_TYPES[leaf], topic, qos)

    def topics(self) -> list[str]:
        """Every input topic of the graph that the injector can send on."""
        per_boat = [f"/{b}/{leaf}" for b in self.boats for leaf in MSG_TYPES if leaf not in WORLD_TOPICS]
        return per_boat + list(WORLD_TOPICS)

    def subscriber_count(self, topic: str) -> int:
        return self._injectors[topic].get_subscription_count()

    def send(self, topic: str, stamp: Time) -> Malformed:
        """Publish the next malformed kind (in turn) on ``topic``; record what it must cost."""
        leaf = topic_leaf(topic)
        boat = topic.split("/")[1] if leaf not in WORLD_TOPICS else ""
        kinds = MALFORMED_KINDS[leaf]
        kind = kinds[self._cursor[topic] % len(kinds)]
        self._cursor[topic] += 1
        self._injectors[topic].publish(kind.build(stamp))
        for node, key in kind.drops(boat, self.teacher_boat):
            self.expected.setdefault(node, Counter())[key] += 1
        self.sent += 1
        self.sent_by_kind[(leaf, kind.name)] += 1
        return kind

    def expected_counts(self, node: str) -> dict[str, int]:
        return dict(self.expected.get(node, {}))


class FaultWatch:
    """The latest ``~/input_faults`` counts of each watched node (fully qualified names)."""

    def __init__(self, node: Node, nodes: Iterable[str]):
        self.latest: dict[str, dict[str, int]] = {}
        for name in nodes:
            node.create_subscription(String, faults_topic(name), lambda m, n=name: self._on(n, m), LATCHED)

    def _on(self, name: str, msg: String) -> None:
        self.latest[name] = json.loads(msg.data)

    def counts(self, name: str) -> dict[str, int]:
        return dict(self.latest.get(name, {}))


class KernelsAtFrameZero:
    """Wraps the sim node's ``_publish`` to keep ``compiled_kernels()`` as the sim publishes frame 0 (its start
    gate waits for every node's subscriptions and publishers, which each makes after compiling its kernels)."""

    def __init__(self, sim):
        self.at_frame_zero = None
        self._publish, self._sim = sim._publish, sim
        sim._publish = self

    def __call__(self, result) -> None:
        if self.at_frame_zero is None:
            self.at_frame_zero = compiled_kernels()
        self._publish(result)

    def typed_since(self) -> dict[str, set]:
        """The kernels typed anew since frame 0 and their new types."""
        now = compiled_kernels()
        return {name: set(now[name]) - set(self.at_frame_zero.get(name, ())) for name in now
                if set(now[name]) - set(self.at_frame_zero.get(name, ()))}
