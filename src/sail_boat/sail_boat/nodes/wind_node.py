"""wind_node (node ``sail_boat_wind``): the masthead wind instrument to the boat's ``apparent_wind`` in base_link.

Turns ``wind/instrument`` (Vector3Stamped, the air velocity in the instrument's axes) by the
instrument's mounting offset (``sail_boat.core.wind.WindMount``) and publishes it on ``apparent_wind``
(Vector3Stamped in ``<boat>/base_link``). With ``stamp_with: frame`` (the default) each ``odom`` is a
frame: the newest reading within ``max_age_s`` goes out once per odom, stamped with the odom's stamp,
so it pairs by stamp with that frame's other messages as the sim's does; with ``stamp_with: reading``
each reading goes out at once with its own stamp. Parameters are described in the package README.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import sys

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sail_common.clock import stamp_ns
from sail_common.faults import FaultCounter
from sail_common.params import ParamSpec, declare
from sail_common.runtime import run

from sail_boat.core.wind import WindFrames, WindMount
from sail_boat.nodes.common import QOS_CHOICES, QOS_DESCRIPTION, frame_prefix, stream_qos

STAMP_CHOICES = ("frame", "reading")
MAX_WIND_MPS = 100.0  # a reading beyond this is the instrument's fault, not the weather

SPECS = [
    ParamSpec("mount_offset_deg", 0.0, "the instrument's zero mark, counter-clockwise from the bow seen from above",
              low=-180.0, high=180.0, read_only=True),
    ParamSpec("speed_scale", 1.0, "the instrument's speed calibration factor", low=0.01, high=100.0, read_only=True),
    ParamSpec("stamp_with", "frame", "frame: once per odom with its stamp; reading: each reading with its own",
              choices=STAMP_CHOICES, read_only=True),
    ParamSpec("max_age_s", 2.0, "a frame takes the newest reading this close to its stamp, else none",
              low=1e-3, high=60.0, read_only=True),
    ParamSpec("frame_prefix", "", "prefix of the frame id (base_link); '' = the namespace's", read_only=True),
    ParamSpec("qos", "sensor_data", QOS_DESCRIPTION, choices=QOS_CHOICES, read_only=True),
]


@dataclass(frozen=True)
class WindSettings:
    mount_offset_deg: float
    speed_scale: float
    stamp_with: str
    max_age_s: float
    frame_prefix: str
    qos: str


class WindNode(Node):
    def __init__(self, **kwargs):
        super().__init__("sail_boat_wind", **kwargs)
        p = self.settings = declare(self, SPECS, WindSettings)
        self.mount = WindMount(p.mount_offset_deg, p.speed_scale)
        self.frames = WindFrames(p.max_age_s)
        self.base_frame = f"{frame_prefix(self, p.frame_prefix)}base_link"
        self.faults = FaultCounter(self)
        qos = stream_qos(p.qos)
        self.publisher = self.create_publisher(Vector3Stamped, "apparent_wind", qos)
        self.create_subscription(Vector3Stamped, "wind/instrument", self._on_reading, qos)
        if p.stamp_with == "frame":
            self.create_subscription(Odometry, "odom", self._on_frame, qos)

    def _on_reading(self, msg: Vector3Stamped) -> None:
        x, y = msg.vector.x, msg.vector.y
        if not (math.isfinite(x) and math.isfinite(y)):
            self.faults.drop("wind/instrument", "non-finite wind")
            return
        if math.hypot(x, y) > MAX_WIND_MPS:
            self.faults.drop("wind/instrument", f"faster than {MAX_WIND_MPS:.0f} m/s")
            return
        x, y = self.mount.to_base(x, y)
        if self.settings.stamp_with == "reading":
            self._publish(msg.header.stamp, x, y)
        else:
            self.frames.reading(stamp_ns(msg.header.stamp), x, y)

    def _on_frame(self, msg: Odometry) -> None:
        wind = self.frames.frame(stamp_ns(msg.header.stamp))
        if isinstance(wind, str):
            self.faults.drop("odom", wind)
        else:
            self._publish(msg.header.stamp, *wind)

    def _publish(self, stamp, x: float, y: float) -> None:
        out = Vector3Stamped()
        out.header.stamp = stamp
        out.header.frame_id = self.base_frame
        out.vector.x, out.vector.y = x, y
        self.publisher.publish(out)


def main(args=None):
    sys.exit(run(WindNode, args))


if __name__ == "__main__":
    main()
