"""chart_ranger_node: one boat's ``scan/target`` and ``scan/boundary`` from its ``odom`` and the course chart.

The scans sim_node publishes, made from the boat's pose with the sim's ray kernel
(``sail_perception.core.chart_ranger.ChartRanger``), the current target following the referee's
``reward``; each frame's scans carry its odom's stamp. Topics, parameters and validation are
described in the package README.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import sys
import time

from nav_msgs.msg import Odometry
from rclpy.node import Node
from sail_common.clock import stamp_ns
from sail_common.description import WorldListener
from sail_common.faults import FaultCounter
from sail_common.frames import FRAME_WINDOW_NS, Frame, FrameAssembler, jump_message
from sail_common.messages import odometry_fault, yaw_of_quaternion
from sail_common.params import ParamSpec, declare
from sail_common.qos import STEPPING_MODES, stream_qos
from sail_common.records import REWARD
from sail_common.runtime import run
from sail_common.world import WorldDescription
from sail_sim.nodes.frame_outputs import ScanOutputs
from sensor_msgs.msg import PointCloud2

from sail_perception.core.chart_ranger import ChartRanger
from sail_perception.nodes.pairing import PairingFaults

TOPICS = {"odom": "odom", "reward": "reward"}

SPECS = [
    ParamSpec("mode", "realtime", "stepping mode: realtime = sensor-data QoS (best effort), "
              "lockstep = reliable; must match the sim", choices=STEPPING_MODES, read_only=True),
    ParamSpec("pairing_buffer", 8, "frames waiting for a missing part at most; opening one more drops the oldest",
              low=1, high=10000, read_only=True),
]


@dataclass(frozen=True)
class RangerSettings:
    mode: str
    pairing_buffer: int


class ChartRangerNode(Node):
    """Pairs one boat's odom and reward by stamp and publishes the frame's two scans with that stamp."""

    def __init__(self, **kwargs):
        super().__init__("sail_chart_ranger", **kwargs)
        self.settings = declare(self, SPECS, RangerSettings)
        self.faults = FaultCounter(self)
        self.ranger: ChartRanger | None = None
        self.pairing: FrameAssembler | None = None
        self.scans_published = 0
        self.world = WorldListener(self, self._on_world, self.faults, on_restart=self._on_restart)

    def _on_restart(self) -> None:
        if self.pairing is not None:
            self.ranger.reset()
            self._release_all(self.pairing.restart())

    def _on_world(self, world: WorldDescription) -> None:
        self.ranger = ChartRanger(world)
        start = self.ranger.chart.course.starts[0]
        self.ranger.scans(*start)  # compile (or load from numba's cache) now, not on the first frame
        # Incomplete frames too are handed back: a reward whose odom was lost still moves the target on.
        self.pairing = FrameAssembler(tuple(TOPICS), time.monotonic, keep_incomplete=True,
                                      capacity=self.settings.pairing_buffer, window_ns=FRAME_WINDOW_NS)
        self._pairing_faults = PairingFaults(self.pairing, self.faults)
        qos = stream_qos(self.settings.mode)
        self._frame_id = ""
        self.outputs = ScanOutputs(self, "", self._frame_id, world.n_rays, qos)
        self.create_subscription(Odometry, TOPICS["odom"], self.on_odom, qos)
        self.create_subscription(PointCloud2, TOPICS["reward"], self.on_reward, qos)
        self.get_logger().info(f"{self.settings.mode}: {world.n_rays}-ray scans of a course of "
                               f"{world.targets_per_round} targets")

    def on_odom(self, msg: Odometry) -> None:
        """The boat's pose: validate, then offer it as its frame's odom."""
        fault = odometry_fault(msg)
        if fault is not None:
            self.faults.drop(TOPICS["odom"], fault)
            return
        p = msg.pose.pose
        self._offer("odom", msg.header.stamp, (p.position.x, p.position.y, yaw_of_quaternion(p.orientation),
                                               msg.header.stamp, msg.child_frame_id))

    def on_reward(self, msg: PointCloud2) -> None:
        """The referee's reward: validate, then offer it as its frame's reward."""
        fault = REWARD.fault(msg)
        reward = math.nan if fault else float(REWARD.values(msg)[0])
        if fault is None and not math.isfinite(reward):
            fault = "non-finite reward"
        if fault is not None:
            self.faults.drop(TOPICS["reward"], fault)
            return
        self._offer("reward", msg.header.stamp, reward)

    def _offer(self, part: str, stamp, value) -> None:
        released = self.pairing.offer(stamp_ns(stamp), part, value)
        self._pairing_faults.report(TOPICS[part])
        self._release_all(released)

    def _release_all(self, released: list[Frame]) -> None:
        for frame in released:  # oldest first
            if frame.after_jump:
                self.get_logger().warning(jump_message(self.pairing))
            self._release(frame)

    def _release(self, frame: Frame) -> None:
        """The frame's reward moves the target on first: its scans aim at the target current after it."""
        if "reward" in frame.parts:
            self.ranger.follow(frame.parts["reward"])
        if not frame.complete:
            return
        x, y, yaw, stamp, frame_id = frame.parts["odom"]
        if frame_id != self._frame_id:  # the scans are in the body frame the odom names
            self._frame_id = frame_id
            self.outputs.set_frame_id(frame_id)
        self.outputs.publish(stamp, *self.ranger.scans(x, y, yaw))
        self.scans_published += 1
        self.get_logger().debug(f"scans of the frame stamped {frame.stamp} ns published")


def main(args=None):
    sys.exit(run(ChartRangerNode, args))


if __name__ == "__main__":
    main()
