"""autopilot_node (node ``sail_autopilot``): the scripted tacking teacher driving one boat on the graph.

Subscribes ``<boat>/odom`` (nav_msgs/Odometry: pose in map, twist in the body frame) and
``wind`` (geometry_msgs/Vector3Stamped, the true wind in map, the direction it flows to);
publishes ``<boat>/cmd_vel`` (geometry_msgs/Twist, ``angular.z`` = +max turn, 0 or -max turn).
It answers every odom with exactly one command (what lockstep waits for), computed by
``sail_teleop.core.Autopilot.act``, the same call the headless trainer makes. Until it has
heard the wind it holds its course (zero turn), still answering each odom; an odom it cannot
use (non-finite values) is counted on ``~/input_faults`` and answered with a zero turn.
Topic names are relative, so a namespace or remap applies.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
import sys

from geometry_msgs.msg import Twist, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from sail_common.faults import FaultCounter
from sail_common.params import ParamSpec, declare
from sail_common.qos import COMMAND, STEPPING_MODES, stream_qos
from sail_common.runtime import run
from sail_sim.core import Course, CourseError, WorldConfig, default_course

from sail_teleop.core import Autopilot, AutopilotConfig

_W = WorldConfig()
_A = AutopilotConfig()
WORLD_SPECS = [
    ParamSpec("frame_rate_hz", _W.frame_rate_hz, "the sim's frames per second", low=1.0, high=1000.0,
              read_only=True),
    ParamSpec("true_wind_speed_mps", _W.true_wind_speed_mps, "the sim's true wind speed, for the speed polar (m/s)",
              low=0.0, high=50.0, read_only=True),
    ParamSpec("max_turn_deg_per_frame", _W.max_turn_deg_per_frame, "the sim's maximum turn per frame (deg)",
              low=0.01, high=45.0, read_only=True),
    ParamSpec("dead_zone_half_angle_deg", _W.dead_zone_half_angle_deg,
              "the sim's dead zone: never head closer than this (plus a margin) to the wind (deg)",
              low=0.0, high=170.0, read_only=True),
    ParamSpec("contact_resets_to_start", _W.contact_resets_to_start,
              "whether the sim puts a boat back to its start on contact (then a jump is not a reset)", read_only=True),
]
AUTOPILOT_SPECS = [
    ParamSpec(f.name, getattr(_A, f.name), f"AutopilotConfig.{f.name} (see sail_teleop.core.autopilot)", low=0.0,
              high=1000.0, read_only=True)
    for f in fields(AutopilotConfig)
]
SPECS = [
    ParamSpec("boat", "teacher", "the boat to drive: its <boat>/odom in, <boat>/cmd_vel out", read_only=True),
    ParamSpec("course_file", "", "YAML course file; '' = sail_sim's default course", read_only=True),
    ParamSpec("mode", "realtime", "stepping mode of the sim (sets the QoS of odom and wind)", choices=STEPPING_MODES,
              read_only=True),
] + WORLD_SPECS + AUTOPILOT_SPECS


@dataclass(frozen=True)
class NodeConfig:
    boat: str
    course_file: str
    mode: str


class AutopilotNode(Node):
    def __init__(self, **kwargs):
        super().__init__("sail_autopilot", **kwargs)
        self.config = declare(self, SPECS, NodeConfig)
        try:
            course = Course.from_yaml(self.config.course_file) if self.config.course_file else default_course()
        except CourseError as exc:
            raise InvalidParameterValueException("course_file", self.config.course_file, str(exc)) from None
        values = {s.name: self.get_parameter(s.name).value for s in WORLD_SPECS + AUTOPILOT_SPECS}
        try:
            world_config = WorldConfig(**{s.name: values[s.name] for s in WORLD_SPECS})
            pilot_config = AutopilotConfig(**{s.name: float(values[s.name]) for s in AUTOPILOT_SPECS})
            self.autopilot = Autopilot(course, world_config, pilot_config)
        except ValueError as exc:
            raise InvalidParameterValueException("world or autopilot parameters", values, str(exc)) from None
        self.faults = FaultCounter(self)
        boat = self.config.boat
        qos = stream_qos(self.config.mode)
        self._odom_topic = f"{boat}/odom"
        self.publisher = self.create_publisher(Twist, f"{boat}/cmd_vel", COMMAND)
        self.create_subscription(Odometry, self._odom_topic, self._on_odom, qos)
        self.create_subscription(Vector3Stamped, "wind", self._on_wind, qos)
        self.true_wind_map: np.ndarray | None = None
        self.commands_sent = 0
        self._pose = np.zeros(3)
        self._velocity = np.zeros(2)
        self.get_logger().info(f"driving {boat} on a course with {len(course.targets)} targets ({self.config.mode})")

    def _on_wind(self, msg: Vector3Stamped) -> None:
        wind = np.array([msg.vector.x, msg.vector.y])
        if not np.isfinite(wind).all():
            self.faults.drop("wind", "non-finite wind")
            return
        self.true_wind_map = wind

    def _on_odom(self, msg: Odometry) -> None:
        p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        pose = self._pose
        pose[0], pose[1], pose[2] = p.x, p.y, yaw
        self._velocity[0], self._velocity[1] = t.x, t.y
        if not (np.isfinite(pose).all() and np.isfinite(self._velocity).all()):
            # No answer: the sim's own odom of this frame is still coming, and an extra answer would be
            # taken for the next frame's (a Twist carries no stamp), leaving the teacher a frame late.
            self.faults.drop(self._odom_topic, "non-finite pose or velocity")
        elif self.true_wind_map is None:
            self._send(0.0)  # no wind heard yet: hold the course
        else:
            action = self.autopilot.act(pose, self._velocity, self.true_wind_map)
            self._send(self.autopilot.yaw_rates_radps[action])

    def _send(self, yaw_rate_radps: float) -> None:
        msg = Twist()
        msg.angular.z = float(yaw_rate_radps)
        self.publisher.publish(msg)
        self.commands_sent += 1


def main(args=None):
    sys.exit(run(AutopilotNode, args))


if __name__ == "__main__":
    main()
