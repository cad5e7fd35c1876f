"""Helpers of the graph fault tests and the graph benchmark: malformed-message injection and fault counts.

- ``Malformed``: one kind of bad message for one input topic: the node that must drop it, the
  ``topic:fault`` key it must count it under on its ``~/input_faults``, and how to build it.
- ``MALFORMED_KINDS``: every kind, per input topic of the standard graph, read off each node's
  validation code (sim_node ``_on_cmd``, perception_node ``on_scan``/``on_wind``, agent_node
  ``_on_state``/``_on_reward``/``_on_odom``).
- ``Injector``: a node with a reliable publisher on every input topic of every boat; it sends
  malformed messages and keeps the ledger of what each node must have counted.
- ``FaultWatch``: subscribes to every node's ``~/input_faults`` and keeps the latest JSON counts.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
import json
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP
from sail_perception.core import NAN_RANGE, NEGATIVE_RANGE, WRONG_RAY_COUNT
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float32, Float32MultiArray, String

N_RAYS = 360
STATE_SIZE = 72
SIM = "/sail_sim"
AGENT = "/sail_agent"
AUTOPILOT = "/sail_autopilot"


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


def _twist(rate: float) -> Twist:
    msg = Twist()
    msg.angular.z = rate
    return msg


def _wind(stamp: Time, x: float, y: float) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.vector.x, msg.vector.y = x, y
    return msg


def _state(values: list[float]) -> Float32MultiArray:
    return Float32MultiArray(data=values)


def _odom_nan(stamp: Time) -> Odometry:
    """NaN in what each odom consumer checks: the agent the yaw rate, the autopilot the pose and velocity."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = "map"
    msg.pose.pose.position.x = math.nan
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.angular.z = math.nan
    return msg


Drops = Callable[[str, str], list[tuple[str, str]]]  # (boat, teacher boat) -> [(node, 'topic:fault')]


@dataclass(frozen=True)
class Malformed:
    """One kind of malformed message on one input topic (under /<boat>/, or a world topic)."""

    leaf: str  # the topic under /<boat>/, or the absolute name of a world topic
    name: str  # what is wrong, for messages
    drops: Drops  # every node that must drop it (fully qualified name) and the key it counts it under
    build: Callable[[Time], object]  # stamp -> the message


def _by(node: str | Callable[[str], str], key: Callable[[str], str]) -> Drops:
    """One node drops it, under a key that may name the boat."""
    return lambda boat, _teacher: [(node(boat) if callable(node) else node, key(boat))]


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
    ]


def _odom_drops(boat: str, teacher: str) -> list[tuple[str, str]]:
    drops = [(AGENT, f"{boat}/odom:non-finite yaw rate")]
    if boat == teacher:  # the autopilot drives the teacher boat from its odom
        drops.append((AUTOPILOT, f"{boat}/odom:non-finite pose or velocity"))
    return drops


# Every kind, by input topic (the leaf under /<boat>/). The stamps the injector gives scans and wind are the
# current frame's: validation must reject them before they can reach perception's pairing buffer.
MALFORMED_KINDS: dict[str, list[Malformed]] = {
    "cmd_vel": [
        Malformed("cmd_vel", f"angular.z {v}", _by(SIM, lambda b: f"{b}/cmd_vel:non-finite angular.z"),
                  lambda _s, v=v: _twist(v))
        for v in (math.nan, math.inf, -math.inf)
    ],
    "scan/target": _scan_kinds("scan/target"),
    "scan/boundary": _scan_kinds("scan/boundary"),
    "apparent_wind": [
        Malformed("apparent_wind", name, _by(perception_node, lambda _b: "apparent_wind:non-finite apparent wind"),
                  lambda s, xy=xy: _wind(s, *xy))
        for name, xy in (("NaN x", (math.nan, 1.0)), ("inf y", (2.0, math.inf)), ("-inf x", (-math.inf, 0.0)))
    ],
    "state": [
        Malformed("state", "71 values", _by(AGENT, lambda b: f"{b}/state:length 71, expected {STATE_SIZE}"),
                  lambda _s: _state([0.1] * 71)),
        Malformed("state", "73 values", _by(AGENT, lambda b: f"{b}/state:length 73, expected {STATE_SIZE}"),
                  lambda _s: _state([0.1] * 73)),
        Malformed("state", "a NaN", _by(AGENT, lambda b: f"{b}/state:non-finite value"),
                  lambda _s: _state([0.1] * 40 + [math.nan] + [0.1] * 31)),
        Malformed("state", "an inf", _by(AGENT, lambda b: f"{b}/state:non-finite value"),
                  lambda _s: _state([0.1] * 71 + [math.inf])),
    ],
    "reward": [
        Malformed("reward", f"reward {v}", _by(AGENT, lambda b: f"{b}/reward:non-finite reward"),
                  lambda _s, v=v: Float32(data=v))
        for v in (math.nan, math.inf)
    ],
    # Stamp 0 (frame 0, long gone): the agent pairs state, reward and odom by order, and a triple whose odom
    # stamp is older than the last frame it stepped is discarded without costing any real frame.
    "odom": [Malformed("odom", "NaN pose and yaw rate", _odom_drops, lambda _s: _odom_nan(Time()))],
    # The true wind, which the autopilot reads.
    "/wind": [
        Malformed("/wind", name, _by(AUTOPILOT, lambda _b: "wind:non-finite wind"), lambda s, xy=xy: _wind(s, *xy))
        for name, xy in (("NaN x", (math.nan, 1.0)), ("inf y", (2.0, math.inf)))
    ],
}
WORLD_TOPICS = ("/wind",)

MSG_TYPES = {
    "cmd_vel": Twist, "scan/target": LaserScan, "scan/boundary": LaserScan, "apparent_wind": Vector3Stamped,
    "state": Float32MultiArray, "reward": Float32, "odom": Odometry, "/wind": Vector3Stamped,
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
        self.sent_by_topic: Counter[str] = Counter()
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
        self.sent_by_topic[topic] += 1
        return kind

    def expected_counts(self, node: str) -> dict[str, int]:
        return dict(self.expected.get(node, {}))


class FaultWatch:
    """The latest ``~/input_faults`` counts of each watched node (fully qualified names)."""

    def __init__(self, node: Node, nodes: Iterable[str]):
        self.latest: dict[str, dict[str, int]] = {}
        self.messages = Counter()
        for name in nodes:
            node.create_subscription(String, faults_topic(name), lambda m, n=name: self._on(n, m), LATCHED)

    def _on(self, name: str, msg: String) -> None:
        self.latest[name] = json.loads(msg.data)
        self.messages[name] += 1

    def counts(self, name: str) -> dict[str, int]:
        return dict(self.latest.get(name, {}))


def consumers(boats: Iterable[str], teacher_boat: str) -> dict[str, set[str]]:
    """The nodes (fully qualified names) that subscribe each topic the sim and the perceptions publish."""
    wanted: dict[str, set[str]] = {"/wind": {AUTOPILOT}}
    for b in boats:
        for leaf in ("scan/target", "scan/boundary", "apparent_wind"):
            wanted[f"/{b}/{leaf}"] = {perception_node(b)}
        wanted[f"/{b}/reward"] = {AGENT}
        wanted[f"/{b}/state"] = {AGENT}
        wanted[f"/{b}/odom"] = {AGENT, AUTOPILOT} if b == teacher_boat else {AGENT}
    return wanted


def missing_consumers(node: Node, wanted: dict[str, set[str]]) -> dict[str, set[str]]:
    """Of ``wanted``, the subscriptions that ``node`` does not see in the graph yet."""
    missing = {}
    for topic, names in wanted.items():
        seen = {(info.node_namespace.rstrip("/") + "/" + info.node_name)
                for info in node.get_subscriptions_info_by_topic(topic)}
        if names - seen:
            missing[topic] = names - seen
    return missing


def start_sim_last(specs, log_dir, probe: Node, executor, boats, teacher_boat, timeout_s: float = 120.0, **kwargs):
    """A ProcessGraph of ``specs`` whose sim starts only once every other node subscribes what it needs.

    Works around a start-up race of the standard graph: ProcessGraph starts the sim first, and the sim
    publishes frame 0 as soon as the robots' and the teacher's cmd_vel have publishers. A perception
    node that is still starting then misses frame 0's scans, publishes no state for it, and agent_node,
    which pairs state, reward and odom by order, stays one frame out of step for good (every frame then
    waits out missing_boat_timeout_s: about 2 frames/s).
    """
    import time

    from sail_bringup.graph import ProcessGraph

    sim_spec = next(s for s in specs if s.executable == "sim_node")
    graph = ProcessGraph([s for s in specs if s is not sim_spec], log_dir, **kwargs)
    try:
        wanted = consumers(boats, teacher_boat)
        deadline = time.monotonic() + timeout_s
        while missing_consumers(probe, wanted):
            if graph.dead() or time.monotonic() > deadline:
                raise RuntimeError(f"nodes not up: missing {missing_consumers(probe, wanted)}, dead {graph.dead()}")
            executor.spin_once(timeout_sec=0.05)
        graph.start(sim_spec)
    except BaseException:
        graph.stop()
        raise
    return graph
