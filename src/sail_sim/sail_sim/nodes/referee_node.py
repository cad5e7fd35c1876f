"""referee_node (node ``sail_referee``): the sim's referee for boats the sim does not judge.

Each boat's ``reward`` and ``event`` from its ``odom``, its ``anchored`` report and ``/wind``, on
the course and rules of the world description, by ``sail_sim.core.Referee`` (the sim's own
referee code). Topics, parameters and validation: ``src/sail_sim/README.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import sys

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sail_common.clock import stamp_ns
from sail_common.description import WorldListener
from sail_common.faults import FaultCounter
from sail_common.messages import odometry_fault, yaw_of_quaternion
from sail_common.params import ParamSpec, declare
from sail_common.qos import LATCHED, STEPPING_MODES, stream_qos
from sail_common.runtime import run
from sail_common.world import WorldDescription
from std_msgs.msg import Bool

from sail_sim.core import world_of
from sail_sim.core.referee import Referee, TrueWinds, compile_referee
from sail_sim.nodes.frame_outputs import RefereeOutputs

TRUE_WIND_TOPIC = "/wind"

SPECS = [
    ParamSpec("mode", "realtime", "stepping mode: realtime = sensor-data QoS (best effort), lockstep = reliable; "
              "must match the sim", choices=STEPPING_MODES, read_only=True),
]


@dataclass(frozen=True)
class RefereeParams:
    mode: str


class RefereeNode(Node):
    """Judges every boat of the world from its odometry, one frame per valid odom, stamped as it."""

    def __init__(self, **kwargs):
        super().__init__("sail_referee", **kwargs)
        self.params = declare(self, SPECS, RefereeParams)
        self.faults = FaultCounter(self)
        self.referee: Referee | None = None
        self.frames_judged = 0
        self.world = WorldListener(self, self._on_world, self.faults, on_restart=self._on_restart)

    def _on_world(self, world: WorldDescription) -> None:
        config, course = world_of(world)
        self.boats = list(world.boats)
        compile_referee(config, course)  # before it listens: no frame waits for numba
        self.referee = Referee(config, course, self.boats)
        self.winds = TrueWinds(config.true_wind_map())
        self.anchored = [False] * len(self.boats)
        self._last_stamp: list[int | None] = [None] * len(self.boats)
        qos = stream_qos(self.params.mode)
        # Anchoring first: the sim reports a change before it steps the frame that holds the boat, and an executor
        # wait that finds both messages takes them in the order the subscriptions were made.
        for i, boat in enumerate(self.boats):
            self.create_subscription(Bool, f"{boat}/anchored", lambda m, i=i: self._on_anchored(i, m), LATCHED)
        self.outputs = [RefereeOutputs(self, f"{boat}/", qos) for boat in self.boats]
        self.create_subscription(Vector3Stamped, TRUE_WIND_TOPIC, self._on_true_wind, qos)
        for i, boat in enumerate(self.boats):
            self.create_subscription(Odometry, f"{boat}/odom", lambda m, i=i: self._on_odom(i, m), qos)
        self.get_logger().info(f"{self.params.mode}: judging boats {self.boats} on a course of "
                               f"{len(course.targets)} targets (contact resets to start: "
                               f"{config.contact_resets_to_start})")

    def _on_restart(self) -> None:
        """A sim (re)started this world: every boat starts anew, as the sim's do."""
        if self.referee is not None:
            self.referee.reset()
            self.winds.clear()
            self._last_stamp = [None] * len(self.boats)

    def _on_anchored(self, i: int, msg: Bool) -> None:
        self.anchored[i] = bool(msg.data)

    def _on_true_wind(self, msg: Vector3Stamped) -> None:
        x, y = msg.vector.x, msg.vector.y
        if not (math.isfinite(x) and math.isfinite(y)):
            self.faults.drop(TRUE_WIND_TOPIC, "non-finite true wind")
            return
        self.winds.add(stamp_ns(msg.header.stamp), (x, y))

    def _on_odom(self, i: int, msg: Odometry) -> None:
        fault = odometry_fault(msg)
        stamp = stamp_ns(msg.header.stamp)
        last = self._last_stamp[i]
        if fault is None and last is not None and stamp <= last:
            fault = "duplicate stamp" if stamp == last else "late stamp"
        if fault is not None:
            self.faults.drop(f"{self.boats[i]}/odom", fault)
            return
        pose, twist = msg.pose.pose, msg.twist.twist
        wind = self.winds.default if last is None else self.winds.at(last)  # the wind the frame was sailed in
        reward, events = self.referee.judge(
            i, (pose.position.x, pose.position.y, yaw_of_quaternion(pose.orientation)), (twist.linear.x,
                                                                                          twist.linear.y),
            wind, self.anchored[i])
        self._last_stamp[i] = stamp
        self.outputs[i].publish(reward, events, msg.header.stamp)
        self.frames_judged += 1
        self.get_logger().debug(f"{self.boats[i]}: frame stamped {stamp} ns judged, reward {reward}")


def main(args=None):
    sys.exit(run(RefereeNode, args))


if __name__ == "__main__":
    main()
