"""Stamps from outside the graph's time, one process per node (colcon install), lockstep:

- a complete scan/scan/wind triple and an odom stamped 2^31 - 1 s on robot1: perception and the agent
  drop them as far ahead of the current frame, and the graph steps on with no lockstep timeout;
- sim_node stopped and started again: every node follows the new frame count (each lockstep boat
  answers again within one lockstep_timeout of 2 s) and logs it once. The sim is stopped (SIGTERM),
  not killed: a process killed while it pushes a message into a reader's Fast DDS shared-memory port
  leaves that port's lock held, and the next writer to the port, the new sim, hangs in its first
  publish (a limitation of that transport, not of the nodes).
"""

from __future__ import annotations

import signal

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sail_bringup.graph import ProcessGraph
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.clock import frame_of, stamp_ns
from sail_common.description import WorldListener
from sail_common.qos import LOCKSTEP, SENSOR
from sail_common.testing import spin_until
from sensor_msgs.msg import LaserScan

from tests.graph_helpers import AGENT, SIM, FaultWatch, _ranges_with, _scan, perception_node

FAR_FUTURE = Time(sec=2**31 - 1)
TIMEOUT_KEY = "cmd_vel:no answer within lockstep_timeout"


class ClockProbe:
    """The newest frame on /clock (a restarted sim's frames count from 0 again), at the world's frame rate."""

    def __init__(self, node: Node):
        self.world = WorldListener(node, lambda _description: None)
        self.frame = -1
        self.went_back = 0  # times the frame count went back (a new sim)
        node.create_subscription(Clock, "/clock", self._on_clock, SENSOR)

    def _on_clock(self, msg: Clock) -> None:
        if self.world.description is not None:
            frame = frame_of(stamp_ns(msg.clock), self.world.description.frame_rate_hz)
            self.went_back += frame < self.frame
            self.frame = frame


def inject_far_future(node: Node, executor, boat: str) -> list:
    """Publish the far-future messages; returns their publishers (destroy them: an odom publisher besides
    the sim's is reported as a rival)."""
    pubs = {leaf: node.create_publisher(kind, f"/{boat}/{leaf}", LOCKSTEP)
            for leaf, kind in (("scan/target", LaserScan), ("scan/boundary", LaserScan),
                               ("apparent_wind", Vector3Stamped), ("odom", Odometry))}
    for pub in pubs.values():
        spin_until(executor, lambda p=pub: p.get_subscription_count() >= 1, 20.0, f"subscribers of {pub.topic_name}")
    scan = _scan(FAR_FUTURE, _ranges_with(20.0))
    pubs["scan/target"].publish(scan)
    pubs["scan/boundary"].publish(scan)
    wind = Vector3Stamped()
    wind.header.stamp = FAR_FUTURE
    wind.vector.x = 1.0
    pubs["apparent_wind"].publish(wind)
    odom = Odometry()
    odom.header.stamp = FAR_FUTURE
    odom.pose.pose.orientation.w = 1.0
    pubs["odom"].publish(odom)
    return list(pubs.values())


def test_far_future_stamps_and_a_restarted_sim_never_stop_the_graph(colcon_install, ros_context, executor, tmp_path):
    cfg = GraphConfig(m=30, lockstep_timeout_s=2.0)
    specs = graph_specs(cfg)
    robots = [b for b in cfg.boats if b != cfg.teacher_boat]
    perception = perception_node(robots[0])
    probe_node = Node("stamp_probe", context=ros_context)
    executor.add_node(probe_node)
    clock = ClockProbe(probe_node)
    faults = FaultWatch(probe_node, [SIM, AGENT, perception])
    prefix_of = {s.package: colcon_install.install / s.package for s in specs}
    graph = ProcessGraph(specs, tmp_path / "logs", env=colcon_install.env, prefix_of=prefix_of)

    def timeouts() -> int:
        return sum(n for k, n in faults.counts(SIM).items() if k.endswith(TIMEOUT_KEY))

    def alive() -> bool:
        assert not graph.dead(), f"node processes ended: {graph.dead()}"
        return True

    try:
        spin_until(executor, lambda: alive() and clock.frame >= 100, 120.0, "100 frames")
        injectors = inject_far_future(probe_node, executor, robots[0])
        ahead = "stamp far ahead of the current frame"
        spin_until(executor, lambda: faults.counts(perception).get(f"scan/target:{ahead}") == 1
                   and faults.counts(perception).get(f"apparent_wind:{ahead}") == 1
                   and faults.counts(AGENT).get(f"{robots[0]}/odom:stamp far ahead") == 1, 20.0,
                   "the far-future messages counted")
        for pub in injectors:
            probe_node.destroy_publisher(pub)
        resumed_from = clock.frame
        spin_until(executor, lambda: alive() and clock.frame >= resumed_from + 200, 60.0, "200 more frames")
        assert timeouts() == 0, faults.counts(SIM)

        sim = next(s for s in specs if s.executable == "sim_node")
        graph.kill(sim.label, signal.SIGTERM)
        assert graph.processes[sim.label].wait(timeout=30) == 0
        faults.latest.pop(SIM, None)
        graph.start(sim)
        # went_back may count twice: a message of the killed sim still in flight can arrive after the new one's first
        spin_until(executor, lambda: alive() and clock.went_back >= 1 and clock.frame >= 200, 120.0,
                   lambda: f"200 frames of the restarted sim; /clock here at frame {clock.frame} (went back "
                           f"{clock.went_back} times), the sim's faults {faults.counts(SIM)}, its log's end:\n"
                           + graph.log_text(sim.label)[-3000:])
        per_boat = {b: faults.counts(SIM).get(f"{b}/{TIMEOUT_KEY}", 0) for b in cfg.boats}
        assert all(n <= 1 for n in per_boat.values()), per_boat  # at most its frame 0 before the nodes followed
        for label in (s.label for s in specs if s.executable in ("agent_node", "perception_node", "autopilot_node")):
            assert graph.log_text(label).count("a sim (re)started this world") == 1, label
    finally:
        graph.stop()
        executor.remove_node(probe_node)
        probe_node.destroy_node()
