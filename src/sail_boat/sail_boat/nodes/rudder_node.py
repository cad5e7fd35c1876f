"""rudder_node (node ``sail_rudder``): the boat's ``cmd_vel`` (a commanded yaw rate) to its rudder servo's angle.

At ``rate_hz`` on the steady clock it publishes ``rudder/command`` (std_msgs/Float64, radians, REP-103:
positive turns the blade counter-clockwise seen from above, which turns the boat to starboard) from
``sail_boat.core.rudder.RudderController``: a PI controller on the measured yaw rate (``odom``'s
``twist.angular.z``, or the yaw rate of ``heading``), limited and slewed, centred when commands stop
for ``command_timeout_s``, and centred once more on shutdown. Parameters are described in the
package README.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
import sys

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from sail_common.faults import FaultCounter
from sail_common.messages import yaw_of_quaternion
from sail_common.params import ParamSpec, declare
from sail_common.qos import COMMAND, SENSOR
from sail_common.runtime import LastCommandNode, run
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

from sail_boat.core.rudder import RudderConfig, RudderController
from sail_boat.core.yaw_rate import YawRateEstimator
from sail_boat.nodes.common import seconds

MEASUREMENTS = ("odom", "heading")
_D = RudderConfig()

SPECS = [
    ParamSpec("kff_rad_per_radps", _D.kff_rad_per_radps, "feedforward: rudder per commanded yaw rate",
              low=0.0, high=100.0),
    ParamSpec("kp_rad_per_radps", _D.kp_rad_per_radps, "proportional gain on the yaw-rate error", low=0.0, high=100.0),
    ParamSpec("ki_rad_per_rad", _D.ki_rad_per_rad, "integral gain on the integrated yaw-rate error",
              low=0.0, high=100.0),
    ParamSpec("max_angle_rad", _D.max_angle_rad, "the rudder's limit either side", low=1e-3, high=math.pi / 2),
    ParamSpec("max_rate_radps", _D.max_rate_radps, "the servo's slew rate", low=1e-3, high=100.0),
    ParamSpec("command_timeout_s", _D.command_timeout_s, "without a command this long the rudder is centred",
              low=1e-3, high=60.0),
    ParamSpec("measurement_timeout_s", _D.measurement_timeout_s, "a measurement older than this steers by the "
              "feedforward alone", low=1e-3, high=60.0),
    ParamSpec("rate_hz", 20.0, "how often the rudder angle is published", low=1.0, high=1000.0, read_only=True),
    ParamSpec("measured_yaw_rate", "odom", "odom: odom's twist.angular.z; heading: the yaw rate of the heading "
              "(its gyro's, or its change)", choices=MEASUREMENTS, read_only=True),
    ParamSpec("yaw_rate_window_s", 0.5, "the heading's change is taken over this window (measured_yaw_rate "
              "heading)", low=1e-3, high=10.0, read_only=True),
]
LIVE = tuple(f.name for f in fields(RudderConfig))


@dataclass(frozen=True)
class RudderSettings:
    rate_hz: float
    measured_yaw_rate: str
    yaw_rate_window_s: float


class RudderNode(LastCommandNode):
    def __init__(self, **kwargs):
        super().__init__("sail_rudder", **kwargs)
        p = self.settings = declare(self, SPECS, RudderSettings)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.controller = RudderController(self._config(), self._now_s)
        self.faults = FaultCounter(self)
        self.publisher = self.create_publisher(Float64, "rudder/command", COMMAND)
        self.create_subscription(TwistStamped, "cmd_vel", self._on_command, COMMAND)
        if p.measured_yaw_rate == "odom":
            self.create_subscription(Odometry, "odom", self._on_odom, SENSOR)  # best effort hears either QoS
        else:
            self.heading_rate = YawRateEstimator(p.yaw_rate_window_s, max_gap_s=_D.measurement_timeout_s)
            self.create_subscription(Imu, "heading", self._on_heading, SENSOR)
        self.mode = ""
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.timer = self.create_timer(1.0 / p.rate_hz, self.update, clock=self.steady)

    def _now_s(self) -> float:
        return self.steady.now().nanoseconds * 1e-9

    def _config(self) -> RudderConfig:
        return RudderConfig(**{name: self.get_parameter(name).value for name in LIVE})

    def _apply_parameters(self, params) -> None:
        if any(p.name in LIVE for p in params):
            self.controller.config = self._config()  # gains and limits apply from the next update

    def _on_command(self, msg: TwistStamped) -> None:
        if math.isfinite(msg.twist.angular.z):
            self.controller.command(msg.twist.angular.z)
        else:
            self.faults.drop("cmd_vel", "non-finite angular.z")

    def _on_odom(self, msg: Odometry) -> None:
        if math.isfinite(msg.twist.twist.angular.z):
            self.controller.measure(msg.twist.twist.angular.z)
        else:
            self.faults.drop("odom", "non-finite twist.angular.z")

    def _on_heading(self, msg: Imu) -> None:
        gyro = msg.angular_velocity_covariance[0] != -1.0
        value = msg.angular_velocity.z if gyro else yaw_of_quaternion(msg.orientation)
        if not math.isfinite(value):
            self.faults.drop("heading", "non-finite angular_velocity.z" if gyro else "non-finite orientation")
            return
        rate = value if gyro else self.heading_rate.add(seconds(msg.header.stamp), value)
        if rate is not None:
            self.controller.measure(rate)

    def update(self) -> None:
        out = self.controller.update()
        if out.mode != self.mode:
            if out.mode == "closed loop" or not self.mode:
                self.get_logger().info(f"rudder: {out.mode}")
            else:  # centred by the failsafe, or steering without a measurement
                self.get_logger().warning(f"rudder: {out.mode}")
            self.mode = out.mode
        self.publisher.publish(Float64(data=out.angle_rad))

    def last_command(self) -> Float64:
        """The rudder centred."""
        return Float64(data=0.0)


def main(args=None):
    sys.exit(run(RudderNode, args))


if __name__ == "__main__":
    main()
