"""The robots the scripted teacher watches on the graph, and its offers to sail them (autopilot_node's part).

For ``takeover_boats``, autopilot_node pairs each watched robot's ``odom`` and the true wind by stamp
(``sail_common.frames.FrameAssembler``) and, for every frame that has them all, asks sail_teleop's
``Takeover`` (the headless trainer's call) which robot the teacher would sail and how; it publishes one
``<robot>/takeover`` record per watched robot and frame (``sail_common.records.TAKEOVER``, stamped with the
frame): in_control 1 and the teacher's yaw rate for the robot it would sail, 0 for the others. agent_node
(its ``takeover_boats``) takes the offer in ANCHOR and learns those frames as the teacher's. The robots' side of
that pairing (``subscribe_robots``, ``sight_robots``) is person_node's too.
"""

from __future__ import annotations

import time

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
import numpy as np
from sail_common.clock import stamp_ns
from sail_common.frames import FRAME_WINDOW_NS, FrameAssembler, offer_counted
from sail_common.messages import odometry_fault, yaw_of_quaternion
from sail_common.records import TAKEOVER
from sail_common.wire import subscribe
from sail_common.wire_out import RecordTemplate
from sensor_msgs.msg import PointCloud2

from sail_teleop.core.takeover import Sighting, Takeover, compile_kernels


def subscribe_robots(node, robots: list[str], qos, offer) -> None:
    """``node``'s subscriptions to each robot's ``<robot>/odom`` (robot i of ``robots``): a good message is
    ``offer(i, topic, stamp, (pose, velocity, stamp))`` for a ``FrameAssembler`` whose parts include 0..R-1, a faulty
    one (``odometry_fault``) counted on ``node.faults``."""
    for i, robot in enumerate(robots):
        topic = f"{robot}/odom"
        subscribe(node, Odometry, topic, lambda m, i=i, topic=topic: _on_robot_odom(node, i, topic, m, offer), qos,
                  node.faults.drop)


def _on_robot_odom(node, i: int, topic: str, msg: Odometry, offer) -> None:
    fault = odometry_fault(msg)
    if fault is not None:
        node.faults.drop(topic, fault)
        return
    p, t = msg.pose.pose.position, msg.twist.twist.linear
    pose = (p.x, p.y, yaw_of_quaternion(msg.pose.pose.orientation))
    offer(i, topic, msg.header.stamp, (pose, (t.x, t.y), msg.header.stamp))


def sight_robots(frame, pose: np.ndarray, velocity: np.ndarray):
    """The robots' parts 0..R-1 of a released ``frame`` into ``pose`` (R, 3) and ``velocity`` (R, 2), the rows of
    a ``Sighting``; returns the frame's stamp as the odom carried it."""
    stamp = None
    for i in range(pose.shape[0]):
        p, v, stamp = frame.parts[i]
        pose[i], velocity[i] = p, v
    return stamp


class TakeoverWatch:
    """Watched robots' odom and the wind in, each frame's takeover records out (see the module docstring)."""

    def __init__(self, node, robots: list[str], world_config, course, pilot_config, qos):
        self.node, self.robots = node, list(robots)
        n = len(self.robots)
        self.takeover = Takeover(course, world_config, range(n), pilot_config)
        compile_kernels(course, world_config, pilot_config)  # before it listens
        self.yaw_rates_radps = next(iter(self.takeover.pilots.values())).yaw_rates_radps
        self.pairing = FrameAssembler((*range(n), "wind"), time.monotonic, keep_incomplete=False,
                                      window_ns=FRAME_WINDOW_NS)
        self._pose, self._velocity = np.zeros((n, 3)), np.zeros((n, 2))
        record = RecordTemplate(TAKEOVER.message(np.zeros(TAKEOVER.size), Time()))
        self._record, self._values = record, np.zeros(TAKEOVER.size)
        self.publishers = [node.create_publisher(PointCloud2, f"{robot}/takeover", qos) for robot in self.robots]
        subscribe_robots(node, self.robots, qos, self._offer)
        self.offers = 0  # frames in which the teacher offered to sail a robot

    def on_wind(self, stamp, wind: np.ndarray) -> None:
        self._offer("wind", "wind", stamp, wind)

    def restart(self) -> None:
        self._answer(self.pairing.restart())

    def _offer(self, part, topic: str, stamp, value) -> None:
        self._answer(offer_counted(self.pairing, stamp_ns(stamp), part, value, self.node.faults.drop, topic))

    def _answer(self, frames) -> None:
        for frame in frames:
            stamp = sight_robots(frame, self._pose, self._velocity)
            boat, action = self.takeover.propose(Sighting(self._pose, self._velocity, frame.parts["wind"]))
            self.offers += int(boat >= 0)
            for i, pub in enumerate(self.publishers):
                self._values[:] = (1.0, self.yaw_rates_radps[action]) if i == boat else (0.0, 0.0)
                pub.publish(self._record.bytes_of(stamp, self._values))
