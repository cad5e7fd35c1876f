"""odom_node (node ``sail_boat_odom``): GNSS fix, heading and ground velocity to the boat's ``odom`` in the map.

One nav_msgs/Odometry per valid fix (``sail_boat.core.odometry``), stamped with the fix's stamp: pose
in ``map`` (ENU metres about the course's datum), twist in ``<boat>/base_link`` (x surge, y sway;
``angular.z`` the yaw rate). Invalid input is dropped and counted on ``~/input_faults``. Parameters are
described in the package README.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import sys

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from sail_common.clock import NS_PER_S, stamp_ns
from sail_common.faults import FaultCounter
from sail_common.messages import pose_fault, set_yaw, yaw_of_quaternion
from sail_common.params import ParamSpec, declare
from sail_common.runtime import run
from sail_sim.core import Course, CourseError
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from sail_boat.core.odometry import BoatOdometry, OdomAssembler, OdomConfig
from sail_boat.nodes.common import QOS_CHOICES, QOS_DESCRIPTION, frame_prefix, stream_qos

MAX_SPEED_MPS = 100.0  # a ground velocity beyond this is no boat's

SPECS = [
    ParamSpec("course_file", "", "the course whose datum is the map's origin (YAML or GeoJSON)", read_only=True),
    ParamSpec("datum_lat_deg", math.nan, "the map's origin instead of a course's (with datum_lon_deg); NaN = the "
              "course's", read_only=True),
    ParamSpec("datum_lon_deg", math.nan, "see datum_lat_deg", read_only=True),
    ParamSpec("max_heading_age_s", 1.0, "a fix takes the newest heading this close to it, else gives no odom",
              low=1e-3, high=60.0, read_only=True),
    ParamSpec("max_velocity_age_s", 2.0, "a fix takes the newest ground velocity (else the previous fix) this "
              "close to it", low=1e-3, high=60.0, read_only=True),
    ParamSpec("max_distance_from_datum_m", 50_000.0, "a fix farther from the datum is dropped", low=1.0, high=1e6,
              read_only=True),
    ParamSpec("yaw_rate_window_s", 0.5, "the headings' yaw rate is their change over this window",
              low=1e-3, high=10.0, read_only=True),
    ParamSpec("frame_prefix", "", "prefix of the child frame (base_link); '' = the namespace's", read_only=True),
    ParamSpec("qos", "sensor_data", QOS_DESCRIPTION, choices=QOS_CHOICES, read_only=True),
]


@dataclass(frozen=True)
class OdomSettings:
    course_file: str
    datum_lat_deg: float
    datum_lon_deg: float
    max_heading_age_s: float
    max_velocity_age_s: float
    max_distance_from_datum_m: float
    yaw_rate_window_s: float
    frame_prefix: str
    qos: str


def datum_of(p: OdomSettings) -> tuple[float, float]:
    """The datum: the parameters' if given, else the course file's; InvalidParameterValueException otherwise."""
    given = [math.isfinite(p.datum_lat_deg), math.isfinite(p.datum_lon_deg)]
    if all(given):
        return p.datum_lat_deg, p.datum_lon_deg
    if any(given):
        raise InvalidParameterValueException("datum_lat_deg", (p.datum_lat_deg, p.datum_lon_deg),
                                             "give both datum_lat_deg and datum_lon_deg, or neither")
    if not p.course_file:
        raise InvalidParameterValueException("course_file", p.course_file,
                                             "the map's datum comes from a course_file or datum_lat_deg/datum_lon_deg")
    try:
        course = Course.from_yaml(p.course_file)
    except CourseError as exc:
        raise InvalidParameterValueException("course_file", p.course_file, str(exc)) from None
    if course.datum is None:
        raise InvalidParameterValueException("course_file", p.course_file, "the course has no datum")
    return course.datum


class OdomNode(Node):
    def __init__(self, **kwargs):
        super().__init__("sail_boat_odom", **kwargs)
        p = self.settings = declare(self, SPECS, OdomSettings)
        lat, lon = datum_of(p)
        try:
            config = OdomConfig(lat, lon, p.max_heading_age_s, p.max_velocity_age_s, p.max_distance_from_datum_m,
                                p.yaw_rate_window_s)
        except ValueError as exc:
            raise InvalidParameterValueException("datum_lat_deg", (lat, lon), str(exc)) from None
        self.assembler = OdomAssembler(config)
        self.base_frame = f"{frame_prefix(self, p.frame_prefix)}base_link"
        self.faults = FaultCounter(self)
        qos = stream_qos(p.qos)
        self.publisher = self.create_publisher(Odometry, "odom", qos)
        # In this order, messages read together are taken velocity and heading first, the fix last.
        self.create_subscription(TwistStamped, "vel", self._on_velocity, qos)
        self.create_subscription(Imu, "heading", self._on_heading, qos)
        self.create_subscription(NavSatFix, "fix", self._on_fix, qos)
        self.get_logger().info(f"odom in map about the datum {lat:.7f}, {lon:.7f} deg")

    def _on_heading(self, msg: Imu) -> None:
        fault = pose_fault_of_orientation(msg)
        if fault is not None:
            self.faults.drop("heading", fault)
            return
        rate = msg.angular_velocity.z if msg.angular_velocity_covariance[0] != -1.0 else None
        if rate is not None and not math.isfinite(rate):
            self.faults.drop("heading", "non-finite angular_velocity.z")
            return
        self._publish(self.assembler.heading(stamp_ns(msg.header.stamp), yaw_of_quaternion(msg.orientation), rate))

    def _on_velocity(self, msg: TwistStamped) -> None:
        east, north = msg.twist.linear.x, msg.twist.linear.y
        if not (math.isfinite(east) and math.isfinite(north)):
            self.faults.drop("vel", "non-finite velocity")
        elif math.hypot(east, north) > MAX_SPEED_MPS:
            self.faults.drop("vel", f"faster than {MAX_SPEED_MPS:.0f} m/s")
        else:
            self.assembler.velocity(stamp_ns(msg.header.stamp), east, north)

    def _on_fix(self, msg: NavSatFix) -> None:
        if msg.status.status < NavSatStatus.STATUS_FIX:
            self.faults.drop("fix", "no fix")
        elif not (math.isfinite(msg.latitude) and math.isfinite(msg.longitude)):
            self.faults.drop("fix", "non-finite position")
        elif abs(msg.latitude) > 90.0 or abs(msg.longitude) > 180.0:
            self.faults.drop("fix", "position out of range")
        else:
            self._publish(self.assembler.fix(stamp_ns(msg.header.stamp), msg.latitude, msg.longitude))

    def _publish(self, results: list[BoatOdometry | str]) -> None:
        for odom in results:
            if isinstance(odom, str):
                self.faults.drop("fix", odom)
            else:
                self.publisher.publish(self._message(odom))

    def _message(self, odom: BoatOdometry) -> Odometry:
        msg = Odometry()
        msg.header.stamp = Time(sec=odom.stamp_ns // NS_PER_S, nanosec=odom.stamp_ns % NS_PER_S)  # the fix's
        msg.header.frame_id = "map"
        msg.child_frame_id = self.base_frame
        msg.pose.pose.position.x, msg.pose.pose.position.y = odom.x_m, odom.y_m
        set_yaw(msg.pose.pose.orientation, odom.yaw_rad)
        msg.twist.twist.linear.x, msg.twist.twist.linear.y = odom.surge_mps, odom.sway_mps
        msg.twist.twist.angular.z = odom.yaw_rate_radps
        return msg


def pose_fault_of_orientation(msg: Imu) -> str | None:
    """Why an Imu's orientation is no heading (non-finite, not a unit quaternion), or None."""
    return pose_fault(Pose(orientation=msg.orientation))


def main(args=None):
    sys.exit(run(OdomNode, args))


if __name__ == "__main__":
    main()
