"""autopilot_node (node ``sail_autopilot``): the scripted tacking teacher driving one boat on the graph.

It answers every frame of its boat with one TwistStamped stamped with that frame's stamp, computed
by ``sail_teleop.core.Autopilot.act`` (the headless trainer's call) from the frame's odom and true
wind, paired by stamp (``sail_common.frames.FrameAssembler``). Topics, parameters and the
decisions are described in the package README.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import sys
import time

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from sail_common.clock import stamp_ns
from sail_common.description import WorldListener
from sail_common.faults import FaultCounter
from sail_common.frames import FRAME_WINDOW_NS, FrameAssembler, offer_counted
from sail_common.hops import hop_log
from sail_common.messages import odom_pose_velocity
from sail_common.params import ParamSpec, declare
from sail_common.qos import COMMAND, STEPPING_MODES, stream_qos
from sail_common.runtime import run
from sail_common.wire import subscribe
from sail_common.wire_out import TwistTemplate
from sail_common.world import WorldDescription, WorldMismatch
from sail_sim.core import world_of

from sail_teleop.core import Autopilot, AutopilotConfig
from sail_teleop.nodes.takeover_watch import TakeoverWatch

_A = AutopilotConfig()
AUTOPILOT_SPECS = [
    ParamSpec(f.name, getattr(_A, f.name), f"AutopilotConfig.{f.name} (see the sail_teleop README)", low=0.0,
              high=1000.0, read_only=True)
    for f in fields(AutopilotConfig)
]
SPECS = [
    ParamSpec("boat", "teacher", "the boat to drive: its <boat>/odom in, <boat>/cmd_vel out", read_only=True),
    ParamSpec("mode", "realtime", "stepping mode of the sim (sets the QoS of odom and wind)", choices=STEPPING_MODES,
              read_only=True),
    ParamSpec("takeover_boats", [], "robots the teacher watches: each frame it offers to sail the one in trouble, "
              "on <robot>/takeover (agent_node takes the offer in ANCHOR); [] = none", read_only=True),
] + AUTOPILOT_SPECS


@dataclass(frozen=True)
class AutopilotSettings:
    boat: str
    mode: str
    takeover_boats: list


class AutopilotNode(Node):
    def __init__(self, **kwargs):
        super().__init__("sail_autopilot", **kwargs)
        self.settings = declare(self, SPECS, AutopilotSettings)
        values = {s.name: float(self.get_parameter(s.name).value) for s in AUTOPILOT_SPECS}
        try:
            self.pilot_config = AutopilotConfig(**values)
        except ValueError as exc:
            raise InvalidParameterValueException("autopilot parameters", values, str(exc)) from None
        self.faults = FaultCounter(self)
        self.autopilot: Autopilot | None = None
        self.true_wind_map: np.ndarray | None = None
        self.publisher = None
        self.pairing = FrameAssembler(("odom", "wind"), time.monotonic, keep_incomplete=False,
                                      window_ns=FRAME_WINDOW_NS)
        self.commands_sent = 0
        self.hops = hop_log(self.get_fully_qualified_name())
        self._pose = np.zeros(3)
        self._velocity = np.zeros(2)
        self.watch: TakeoverWatch | None = None
        self.world = WorldListener(self, self._on_world, self.faults, on_restart=self._on_restart)

    def _on_restart(self) -> None:
        self._answer(self.pairing.restart())
        if self.watch is not None:
            self.watch.restart()

    def _on_world(self, world: WorldDescription) -> None:
        boat, watched = self.settings.boat, list(self.settings.takeover_boats)
        if boat not in world.boats or boat in watched or not set(watched) <= set(world.boats):
            raise WorldMismatch(f"boat, takeover_boats: the world has boats {list(world.boats)}, autopilot_node "
                                f"drives {boat!r} and watches {watched}")
        try:
            world_config, course = world_of(world)
            self.autopilot = Autopilot(course, world_config, self.pilot_config)
        except ValueError as exc:
            raise WorldMismatch(f"autopilot_node cannot sail the world described: {exc}") from None
        # Compile (or load from numba's cache) its kernels now, before it listens: one decision at its start.
        self.autopilot.act(course.starts[world.boats.index(boat)], np.zeros(2), world_config.true_wind_map())
        self.autopilot.reset()
        qos = stream_qos(self.settings.mode)
        self._odom_topic = f"{boat}/odom"
        command = TwistStamped()
        command.header.frame_id = f"{boat}/base_link"
        self._command = TwistTemplate(command)  # serialised once, stamp and yaw rate patched in (sail_common.wire_out)
        # raw: each message read from its bytes (sail_common.wire)
        subscribe(self, Odometry, self._odom_topic, self._on_odom, qos, self.faults.drop)
        subscribe(self, Vector3Stamped, "wind", self._on_wind, qos, self.faults.drop)
        if watched:
            self.watch = TakeoverWatch(self, watched, world_config, course, self.pilot_config, qos)
        # Created after the subscriptions: the sim's lockstep start gate waits for this publisher.
        self.publisher = self.create_publisher(TwistStamped, f"{boat}/cmd_vel", COMMAND)
        watching = f", watching {watched} to take them over in trouble" if watched else ""
        self.get_logger().info(
            f"driving {boat} on a course with {len(course.targets)} targets ({self.settings.mode}){watching}")

    def _on_wind(self, msg: Vector3Stamped) -> None:
        wind = np.array([msg.vector.x, msg.vector.y])
        if not np.isfinite(wind).all():
            self.faults.drop("wind", "non-finite wind")
            return
        self._offer("wind", "wind", msg.header.stamp, wind)
        if self.watch is not None:
            self.watch.on_wind(msg.header.stamp, wind)

    def _on_odom(self, msg: Odometry) -> None:
        fault, parts = odom_pose_velocity(msg)
        if fault is not None:
            self.faults.drop(self._odom_topic, fault)
            return
        self.hops.mark(stamp_ns(msg.header.stamp), "odom")
        self._offer("odom", self._odom_topic, msg.header.stamp, (*parts, msg))

    def _offer(self, part: str, topic: str, stamp, value) -> None:
        """Offer a part to the pairing; count a stamp far from the current frame's; answer what it releases."""
        self._answer(offer_counted(self.pairing, stamp_ns(stamp), part, value, self.faults.drop, topic))

    def _answer(self, frames) -> None:
        """Act on every frame whose odom and wind both came (a frame missing one is dropped: no answer)."""
        for frame in frames:
            pose, velocity, odom = frame.parts["odom"]
            self.true_wind_map = frame.parts["wind"]
            self._pose, self._velocity = pose, velocity
            action = self.autopilot.act(pose, velocity, self.true_wind_map)
            self._send(self.autopilot.yaw_rates_radps[action], odom)

    def _send(self, yaw_rate_radps: float, odom: Odometry) -> None:
        self.publisher.publish(self._command.bytes_of(odom.header.stamp, float(yaw_rate_radps)))  # the frame answered
        self.hops.mark(stamp_ns(odom.header.stamp), "command")
        self.get_logger().debug(f"frame stamped {stamp_ns(odom.header.stamp)} ns answered with "
                                f"{yaw_rate_radps:+.4f} rad/s")
        self.commands_sent += 1


def main(args=None):
    sys.exit(run(AutopilotNode, args))


if __name__ == "__main__":
    main()
