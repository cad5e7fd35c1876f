"""sim_node's services under concurrent clients while lockstep steps, and each boat's `<boat>/anchored` report."""

import time

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sail_common.qos import COMMAND, LATCHED, SERVICE, stream_qos
from sail_common.testing import MessageCollector, spin_until
from sail_sim.nodes.sim_node import SimNode
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

BOATS = ("a", "b")
GIVE_UP_S = 10.0  # far beyond any reply's time (lockstep steps meanwhile), so only a lost one is given up
# A late joiner's latched report, then every later one (depth 1 could overwrite one not yet taken).
EVERY_REPORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def lockstep_sim(ros_context, executor) -> SimNode:
    """A lockstep sim of BOATS that keeps stepping: a peer answers every odom at once, stamped with its frame."""
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter("boats", value=list(BOATS)), Parameter("mode", value="lockstep"),
        Parameter("lockstep_timeout", value=30.0)])
    peer = Node("echo_peer", context=ros_context)
    executor.add_node(sim)
    executor.add_node(peer)
    qos = stream_qos("lockstep")
    commands = {b: peer.create_publisher(TwistStamped, f"{b}/cmd_vel", COMMAND) for b in BOATS}

    def answer(boat: str, odom: Odometry) -> None:
        msg = TwistStamped()
        msg.header.stamp = odom.header.stamp
        commands[boat].publish(msg)

    for b in BOATS:
        peer.create_subscription(Odometry, f"{b}/odom", lambda m, b=b: answer(b, m), qos)
        for kind, leaf in ((Vector3Stamped, "apparent_wind"), (LaserScan, "scan/target"),
                           (LaserScan, "scan/boundary"), (PointCloud2, "reward")):
            peer.create_subscription(kind, f"{b}/{leaf}", lambda _m: None, qos)
    spin_until(executor, lambda: sim.frames_published >= 5, 30.0, "5 lockstep frames answered by the peer")
    return sim


class Hammer:
    """A client node of its own: ``calls`` requests, alternately set_anchored of its boat and reset, with
    ``in_flight`` of them outstanding at any time (each answer sends the next). A request unanswered after
    ``GIVE_UP_S`` is given up: lost."""

    def __init__(self, ros_context, executor, boat: str, calls: int, in_flight: int):
        self.node = Node(f"hammer_{boat}", context=ros_context)
        executor.add_node(self.node)
        self.boat, self.calls, self.in_flight = boat, calls, in_flight
        self.anchor = self.node.create_client(SetBool, f"/{boat}/set_anchored", qos_profile=SERVICE)
        self.reset = self.node.create_client(Trigger, "/sail_sim/reset", qos_profile=SERVICE)
        self.sent: list[tuple[bool | None, object]] = []  # (set_anchored's data, or None for reset; future)
        self.lost: list[int] = []  # indices into sent
        self._outstanding: list[tuple[int, float]] = []  # (index, sent at)

    def ready(self) -> bool:
        return self.anchor.service_is_ready() and self.reset.service_is_ready()

    def pump(self) -> bool:
        """Send what the window allows; True once every request is sent and answered or lost."""
        now = time.monotonic()
        self.lost += [k for k, t in self._outstanding if not self.sent[k][1].done() and now - t > GIVE_UP_S]
        self._outstanding = [(k, t) for k, t in self._outstanding
                             if not self.sent[k][1].done() and now - t <= GIVE_UP_S]
        while len(self.sent) < self.calls and len(self._outstanding) < self.in_flight:
            k = len(self.sent)
            if k % 2 == 0:
                data = k % 4 == 0
                future = self.anchor.call_async(SetBool.Request(data=data))
            else:
                data, future = None, self.reset.call_async(Trigger.Request())
            self.sent.append((data, future))
            self._outstanding.append((k, now))
        return len(self.sent) == self.calls and not self._outstanding

    def last_anchoring(self) -> bool:
        return next(data for data, _ in reversed(self.sent) if data is not None)


def test_two_clients_hammering_both_services_in_lockstep_get_every_reply(ros_context, executor):
    sim = lockstep_sim(ros_context, executor)
    hammers = [Hammer(ros_context, executor, b, calls=1000, in_flight=40) for b in BOATS]
    spin_until(executor, lambda: all(h.ready() for h in hammers), 10.0, "both clients matched")
    frames_before = sim.frames_published
    spin_until(executor, lambda: all([h.pump() for h in hammers]), 300.0, "every reply or its loss")
    assert [(h.boat, h.lost) for h in hammers] == [(b, []) for b in BOATS]
    for h in hammers:
        assert len(h.sent) == 1000
        replies = [(data, f.result().success, f.result().message) for data, f in h.sent]
        expected = [(data, True, f"{h.boat} {'anchored' if data else 'released'}") for data, _ in h.sent
                    if data is not None]
        assert [r for r in replies if r[0] is not None] == expected
        resets = [r for r in replies if r[0] is None]
        assert len(resets) == 500
        assert all(ok and message.startswith("every boat back to its start") for _, ok, message in resets)
    # Each client's requests are served in the order it sent them: its last anchoring holds.
    assert list(sim.world.anchored) == [h.last_anchoring() for h in hammers]
    assert sim.frames_published > frames_before  # lockstep went on stepping meanwhile


def test_each_boat_reports_its_anchoring_latched_on_every_change(ros_context, executor):
    sim = lockstep_sim(ros_context, executor)
    client_node = Node("anchor_client", context=ros_context)
    executor.add_node(client_node)
    clients = {b: client_node.create_client(SetBool, f"/{b}/set_anchored", qos_profile=SERVICE) for b in BOATS}
    spin_until(executor, lambda: all(c.service_is_ready() for c in clients.values()), 10.0, "set_anchored")

    def call(boat: str, data: bool) -> None:
        future = clients[boat].call_async(SetBool.Request(data=data))
        spin_until(executor, future.done, 10.0, f"set_anchored({data}) of {boat}")
        assert future.result().success

    call("a", True)
    call("a", True)  # no change, no report
    call("a", False)
    call("b", True)
    # A subscriber that joins late hears each boat's current state.
    late = {b: MessageCollector(client_node, Bool, f"/{b}/anchored", LATCHED) for b in BOATS}
    spin_until(executor, lambda: all(late[b].messages for b in BOATS), 10.0, "the latched reports")
    assert [m.data for m in late["a"].messages] == [False]
    assert [m.data for m in late["b"].messages] == [True]
    assert list(sim.world.anchored) == [False, True]
    # Every change in order, none for a request that changes nothing.
    history = MessageCollector(client_node, Bool, "/a/anchored", EVERY_REPORT)
    spin_until(executor, lambda: history.messages, 10.0, "a's report")
    for data in (True, True, False, False, True):
        call("a", data)
    spin_until(executor, lambda: len(history.messages) >= 4, 10.0, "a's changes")
    assert [m.data for m in history.messages] == [False, True, False, True]
