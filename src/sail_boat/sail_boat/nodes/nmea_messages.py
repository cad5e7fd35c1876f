"""The NMEA readings as ROS messages (sensor_msgs/NavSatFix, sensor_msgs/Imu, TwistStamped, Vector3Stamped)."""

from __future__ import annotations

from dataclasses import dataclass
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from sail_common.messages import set_yaw
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from sail_boat.core.nmea import Fix, GroundVelocity, Heading, InstrumentWind

UNKNOWN_VARIANCE = 1e6  # roll and pitch of a heading-only sensor: unknown, not exact (rad^2)
STATUS_OF_QUALITY = {1: NavSatStatus.STATUS_FIX, 2: NavSatStatus.STATUS_SBAS_FIX, 3: NavSatStatus.STATUS_FIX,
                     4: NavSatStatus.STATUS_GBAS_FIX, 5: NavSatStatus.STATUS_GBAS_FIX}


@dataclass(frozen=True)
class MessageSettings:
    frame_prefix: str
    uere_m: float  # the receiver's range error: one HDOP is this many metres (1 sigma) horizontally
    heading_stddev_deg: float

    @property
    def gps_frame(self) -> str:
        return f"{self.frame_prefix}gps"

    @property
    def base_frame(self) -> str:
        return f"{self.frame_prefix}base_link"

    @property
    def wind_frame(self) -> str:
        return f"{self.frame_prefix}wind_sensor"


def fix_message(fix: Fix, stamp: Time, s: MessageSettings) -> NavSatFix:
    msg = NavSatFix()
    msg.header.stamp = stamp
    msg.header.frame_id = s.gps_frame
    msg.status.status = STATUS_OF_QUALITY[fix.quality]
    msg.status.service = NavSatStatus.SERVICE_GPS
    msg.latitude, msg.longitude, msg.altitude = fix.lat_deg, fix.lon_deg, fix.altitude_m
    if math.isfinite(fix.hdop):
        horizontal = (fix.hdop * s.uere_m) ** 2
        msg.position_covariance = [horizontal, 0.0, 0.0, 0.0, horizontal, 0.0, 0.0, 0.0, 4.0 * horizontal]
        msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_APPROXIMATED
    else:
        msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
    return msg


def heading_message(heading: Heading, stamp: Time, s: MessageSettings) -> Imu:
    """The heading as an orientation (ENU yaw; roll and pitch unknown); no angular velocity, no acceleration."""
    msg = Imu()
    msg.header.stamp = stamp
    msg.header.frame_id = s.base_frame
    set_yaw(msg.orientation, heading.yaw_rad)
    yaw_variance = math.radians(s.heading_stddev_deg) ** 2
    msg.orientation_covariance = [UNKNOWN_VARIANCE, 0.0, 0.0, 0.0, UNKNOWN_VARIANCE, 0.0, 0.0, 0.0, yaw_variance]
    msg.angular_velocity_covariance[0] = -1.0  # REP-145: not measured
    msg.linear_acceleration_covariance[0] = -1.0
    return msg


def velocity_message(velocity: GroundVelocity, stamp: Time, s: MessageSettings) -> TwistStamped:
    """The velocity over ground, ENU (x east, y north), m/s, as nmea_navsat_driver's ``vel``."""
    msg = TwistStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = s.gps_frame
    msg.twist.linear.x, msg.twist.linear.y = velocity.east_north_mps
    return msg


def wind_message(wind: InstrumentWind, stamp: Time, s: MessageSettings) -> Vector3Stamped:
    """The air velocity relative to the instrument in its own axes (x its zero mark, y left), m/s."""
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = s.wind_frame
    msg.vector.x, msg.vector.y = wind.air_velocity
    return msg
