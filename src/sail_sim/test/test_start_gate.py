"""sim_node's start: frame 0 waits for the graph it was started with (``nodes.gates.StartGate``) in either mode,
past its start timeout while a node of the graph is seen starting, and the world waits at frame 0 for the first
command of each boat of ``hold_until_command``."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sail_common.qos import COMMAND, LATCHED, stream_qos
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_common.world import TOPIC as WORLD_TOPIC
from sail_sim.nodes.gates import STARTING_EVERY_S, StartWait, listens, waiting_line
from sail_sim.nodes.sim_node import SimNode, unready_boats
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import String

OUTPUTS = (("odom", Odometry), ("apparent_wind", Vector3Stamped), ("scan/target", LaserScan),
           ("scan/boundary", LaserScan), ("reward", PointCloud2))


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_the_wait_opens_at_once_when_nothing_is_missing():
    wait = StartWait(30.0, FakeClock())
    assert wait.due([], lambda: pytest.fail("the graph is not asked"))
    assert wait.opened and not wait.gave_up
    assert not wait.due([], list)  # once only


def test_the_wait_gives_up_after_its_timeout_only_while_no_node_is_starting():
    clock = FakeClock()
    wait = StartWait(30.0, clock)
    assert not wait.due(["a publisher of /a/cmd_vel"], lambda: pytest.fail("asked before the timeout"))
    clock.now += 30.0
    assert not wait.due(["a publisher of /a/cmd_vel"], lambda: ["/sail_agent"])  # it will come
    clock.now += 600.0
    assert not wait.due(["a publisher of /a/cmd_vel"], lambda: ["/sail_agent"])  # still starting: no limit
    assert wait.due(["a publisher of /a/cmd_vel"], list)  # it left the graph: frame 0 goes out without it
    assert wait.opened and wait.gave_up


def test_the_wait_says_what_it_waits_for_every_interval_until_it_opens():
    clock = FakeClock()
    wait = StartWait(30.0, clock, report_every_s=5.0)
    said = []
    for _ in range(23):  # 11 s in steps of 0.5 s
        clock.now += 0.5
        said.append(wait.report_due())
    assert [i for i, s in enumerate(said) if s] == [9, 19]  # at 5 s and at 10 s
    wait.due([], list)
    clock.now += 60.0
    assert not wait.report_due()
    line = waiting_line("lockstep", ["a publisher of /robot1/cmd_vel", "a subscriber of /robot2/odom"],
                        ["/sail_agent"], 12.4)
    assert line == ("lockstep: frame 0 waits for a publisher of /robot1/cmd_vel, a subscriber of /robot2/odom; "
                    "starting: /sail_agent (12 s so far)")


def test_a_node_listens_once_it_has_a_topic_beyond_the_world_and_its_own():
    starting = {WORLD_TOPIC, "/rosout", "/parameter_events", "/sail_agent/phase", "/sail_agent/input_faults"}
    assert not listens("/sail_agent", starting)
    assert listens("/sail_agent", starting | {"/robot1/cmd_vel"})
    assert not listens("/teacher/sail_perception", {WORLD_TOPIC, "/teacher/sail_perception/input_faults"})
    assert listens("/teacher/sail_perception", {WORLD_TOPIC, "/teacher/scan/target"})
    assert listens("/sail_agent", {WORLD_TOPIC, "/sail_agent_two/x"})  # another node's, not its own


def sim_node(ros_context, executor, mode: str, boats: list[str], **params) -> SimNode:
    overrides = [Parameter("mode", value=mode), Parameter("boats", value=boats)]
    sim = SimNode(context=ros_context, parameter_overrides=overrides + [Parameter(k, value=v)
                                                                         for k, v in params.items()])
    executor.add_node(sim)
    return sim


def listen(node: Node, boat: str, mode: str) -> list:
    """``node`` subscribes to every per-frame output of ``boat``; returns the odometry it hears."""
    heard = {leaf: MessageCollector(node, kind, f"/{boat}/{leaf}", stream_qos(mode)).messages for leaf, kind in OUTPUTS}
    return heard["odom"]


def test_lockstep_frame_0_waits_past_its_timeout_for_a_node_still_starting(ros_context, executor):
    """A node that takes the world but has no frame endpoint yet (compiling) holds frame 0 past the start timeout;
    once it has them frame 0 goes out."""
    sim = sim_node(ros_context, executor, "lockstep", ["a"], lockstep_start_timeout=0.2, lockstep_timeout=30.0)
    starter = Node("starter", context=ros_context)
    executor.add_node(starter)
    starter.create_subscription(String, WORLD_TOPIC, lambda _m: None, LATCHED)
    spin_until(executor, lambda: sim.start_gate.wait.waited_s > 0.2 + STARTING_EVERY_S
               and sim.start_gate.starting() == ["/starter"], 10.0, "the gate past its timeout, seeing /starter")
    assert sim.frames_published == 0 and unready_boats(sim) == ["a"]
    assert sim.start_gate.missing(0) == ["a publisher of /a/cmd_vel"] + [
        f"a subscriber of /a/{leaf}" for leaf, _ in OUTPUTS]
    odom = listen(starter, "a", "lockstep")
    starter.create_publisher(TwistStamped, "/a/cmd_vel", COMMAND)
    spin_until(executor, lambda: sim.frames_published == 1 and odom, 10.0, "frame 0 once the starter is ready")
    assert not sim.start_gate.wait.gave_up and sim.lockstep_timeouts == 0


def test_lockstep_frame_0_goes_out_after_its_timeout_once_no_node_is_starting(ros_context, executor):
    sim = sim_node(ros_context, executor, "lockstep", ["a"], lockstep_start_timeout=0.2, lockstep_timeout=30.0)
    starter = Node("starter", context=ros_context)
    starter.create_subscription(String, WORLD_TOPIC, lambda _m: None, LATCHED)
    spin_until(executor, lambda: sim.start_gate.wait.waited_s > 0.2 and sim.start_gate.starting() == ["/starter"],
               10.0, "the gate past its timeout, seeing /starter")
    starter.destroy_node()  # it never came up
    spin_until(executor, lambda: sim.frames_published == 1, 10.0, "frame 0 without the starter")
    assert sim.start_gate.wait.gave_up


def test_realtime_frame_0_waits_for_every_boats_controller_and_listeners(ros_context, executor):
    sim = sim_node(ros_context, executor, "realtime", ["a", "b"], realtime_start_timeout=30.0)
    peer = Node("peer", context=ros_context)
    executor.add_node(peer)
    odom = listen(peer, "a", "realtime")
    listen(peer, "b", "realtime")
    peer.create_publisher(TwistStamped, "/a/cmd_vel", COMMAND)
    for b in range(2):
        for pub in sim.outputs.boats[b].per_frame:
            wait_for_count(executor, pub.get_subscription_count, 1)
    wait_for_count(executor, lambda: sim.count_publishers("/a/cmd_vel"), 1)
    assert unready_boats(sim) == ["b"] and sim.frames_published == 0  # b has no controller yet
    peer.create_publisher(TwistStamped, "/b/cmd_vel", COMMAND)
    spin_until(executor, lambda: len(odom) >= 10, 10.0, "realtime frames once b's controller is up")
    assert not sim.start_gate.wait.gave_up


def test_frame_0_waits_until_every_listener_on_the_graph_is_matched(ros_context, executor):
    """A subscriber the graph shows but the publisher has not matched (here a reliable one of a best-effort
    realtime output, which never matches) would lose frame 0: the gate waits for it."""
    sim = sim_node(ros_context, executor, "realtime", ["a"], realtime_start_timeout=30.0)
    peer = Node("peer", context=ros_context)
    executor.add_node(peer)
    odom = listen(peer, "a", "realtime")
    peer.create_publisher(TwistStamped, "/a/cmd_vel", COMMAND)
    reliable = peer.create_subscription(Odometry, "/a/odom", lambda _m: None, COMMAND)
    clock = peer.create_subscription(Clock, "/clock", lambda _m: None, COMMAND)
    spin_until(executor, lambda: sim.count_subscribers("/a/odom") == 2 and sim.count_subscribers("/clock") == 1
               and all(p.get_subscription_count() for p in sim.outputs.boats[0].per_frame)
               and sim.count_publishers("/a/cmd_vel") == 1, 10.0, "the peer's endpoints on the graph")
    assert sim.start_gate.missing(0) == [] and sim.start_gate.unmatched() == [
        "a match of every subscriber of /a/odom (1 of 2)", "a match of every subscriber of /clock (0 of 1)"]
    assert sim.frames_published == 0
    peer.destroy_subscription(reliable)
    peer.destroy_subscription(clock)
    spin_until(executor, lambda: odom, 10.0, "frame 0 once every listener is matched")


def stamped(stamp, yaw_rate: float) -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp = stamp
    msg.twist.angular.z = yaw_rate
    return msg


def test_realtime_the_world_holds_frame_0_until_the_held_boats_first_command(ros_context, executor, busy_loops):
    """hold_until_command [a]: frame 0 goes out once the graph is up and the world stays there (b's answers do not
    move it, no frame is given up) until a's first cmd_vel; then it steps on its schedule."""
    sim = sim_node(ros_context, executor, "realtime", ["a", "b"], realtime_start_timeout=30.0,
                   hold_until_command=["a"])
    peer = Node("peer", context=ros_context)
    executor.add_node(peer)
    cmd = {b: peer.create_publisher(TwistStamped, f"/{b}/cmd_vel", COMMAND) for b in ("a", "b")}
    odom = listen(peer, "a", "realtime")
    peer.create_subscription(Odometry, "/b/odom", lambda m: cmd["b"].publish(stamped(m.header.stamp, 0.5)),
                             stream_qos("realtime"))
    listen(peer, "b", "realtime")
    reports = MessageCollector(peer, DiagnosticArray, "/diagnostics").messages
    spin_until(executor, lambda: odom and sim.answers.commands[1] == 0.5, 30.0, "frame 0 and b's answer to it")
    out = len(reports)
    spin_until(executor, lambda: len(reports) >= out + 2, 10.0, "two reports with frame 0 out")
    assert sim.world.frame == 0 and sim.frames_published == 1 and len(odom) == 1
    assert all(kv.value == "0" for r in reports for kv in r.status[0].values
               if kv.key in ("frames", "realtime_given_up_frames", "realtime_late_frames")), reports[-1]
    cmd["a"].publish(stamped(odom[0].header.stamp, 0.0))
    spin_until(executor, lambda: sim.world.frame >= 40, 30.0, "the world stepping after a's first command")
    print(f"\n[hold] beside {busy_loops} busy loops: 0 frames given up before a's first command, "
          f"{sim.schedule.given_up_frames} in the {sim.world.frame} frames after it")


def test_lockstep_the_world_holds_frame_0_for_a_boat_it_does_not_wait_for(ros_context, executor):
    sim = sim_node(ros_context, executor, "lockstep", ["a", "b"], lockstep_boats=["a"], hold_until_command=["b"],
                   lockstep_timeout=30.0)
    peer = Node("peer", context=ros_context)
    executor.add_node(peer)
    cmd = {b: peer.create_publisher(TwistStamped, f"/{b}/cmd_vel", COMMAND) for b in ("a", "b")}
    odom = listen(peer, "a", "lockstep")
    listen(peer, "b", "lockstep")
    spin_until(executor, lambda: odom, 10.0, "frame 0")
    cmd["a"].publish(stamped(odom[0].header.stamp, 0.0))  # a's answer completes frame 0; b has not commanded
    spin_until(executor, lambda: sim._held, 10.0, "frame 0's step held for b")
    assert sim.frames_published == 1
    cmd["b"].publish(stamped(odom[0].header.stamp, 0.0))
    spin_until(executor, lambda: len(odom) == 2, 10.0, "frame 1 after b's first command")
    assert sim.lockstep_timeouts == 0


def test_a_held_boat_must_be_one_of_the_boats(ros_context):
    with pytest.raises(InvalidParameterValueException, match="hold_until_command"):
        SimNode(context=ros_context, parameter_overrides=[Parameter("boats", value=["a"]),
                                                          Parameter("hold_until_command", value=["z"])])
