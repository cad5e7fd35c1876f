"""A template's patched bytes are the message itself: rclpy deserialises them to exactly the message built
field by field and sent (bytes are not compared: rclpy leaves CDR's alignment padding unset)."""

import array
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sail_common.records import REWARD, RecordLayout
from sail_common.wire_out import (
    ClockTemplate,
    OdometryTemplate,
    RecordTemplate,
    ScanTemplate,
    TwistTemplate,
    VectorTemplate,
)
from sensor_msgs.msg import LaserScan


def _is(data: bytes, msg) -> bool:
    """Whether ``data`` deserialise to ``msg`` as it arrives (its float32 fields rounded as rclpy sends them)."""
    return deserialize_message(data, type(msg)) == deserialize_message(serialize_message(msg), type(msg))


STAMPS = [Time(sec=0, nanosec=0), Time(sec=7, nanosec=25_000_000), Time(sec=2**31 - 1, nanosec=999_999_999)]


def _scan(frame_id: str, ranges) -> LaserScan:
    msg = LaserScan()
    msg.header.frame_id = frame_id
    msg.angle_increment, msg.angle_max, msg.range_max = math.radians(1.0), math.radians(359.0), 1e6
    msg.ranges = array.array("f", np.asarray(ranges, np.float32).tobytes())
    return msg


@pytest.mark.parametrize("frame_id", ["robot1/base_link", "", "abc"])
def test_scan_bytes_are_the_message(frame_id):
    template = ScanTemplate(_scan(frame_id, np.zeros(360)))
    for k, stamp in enumerate(STAMPS):
        ranges = np.random.default_rng(k).uniform(0, 50, 360).astype(np.float32)
        ranges[k] = math.inf
        msg = _scan(frame_id, ranges)
        msg.header.stamp = stamp
        assert _is(template.bytes_of(stamp, ranges), msg)


@pytest.mark.parametrize("child", ["robot2/base_link", "x"])
def test_odometry_bytes_are_the_message(child):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "map", child
    template = OdometryTemplate(msg)
    for stamp in STAMPS:
        msg.header.stamp = stamp
        p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        p.x, p.y, q.z, q.w = stamp.sec * 0.5, -1.25, math.sin(0.2), math.cos(0.2)
        t.linear.x, t.linear.y, t.angular.z = 3.0, -0.5, stamp.nanosec * 1e-9
        got = template.bytes_of(stamp, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w), (t.linear.x, t.linear.y, t.linear.z),
                                (t.angular.x, t.angular.y, t.angular.z))
        assert _is(got, msg)


@pytest.mark.parametrize("frame_id", ["map", "teacher/base_link"])
def test_vector_and_twist_bytes_are_the_message(frame_id):
    wind, twist = Vector3Stamped(), TwistStamped()
    wind.header.frame_id = twist.header.frame_id = frame_id
    wind_template, twist_template = VectorTemplate(wind), TwistTemplate(twist)
    for stamp in STAMPS:
        wind.header.stamp = twist.header.stamp = stamp
        wind.vector.x, wind.vector.y = -4.0, stamp.sec * 0.25
        twist.twist.angular.z = -0.0174 * stamp.sec
        assert _is(wind_template.bytes_of(stamp, wind.vector.x, wind.vector.y), wind)
        assert _is(twist_template.bytes_of(stamp, twist.twist.angular.z), twist)


def test_record_and_clock_bytes_are_the_message():
    state = RecordLayout([("target_coefficients", 35), ("boundary_coefficients", 35), ("apparent_wind", 2)])
    for layout, frame_id in ((state, "robot1/base_link"), (REWARD, "")):
        template = RecordTemplate(layout.message(np.zeros(layout.size), STAMPS[0], frame_id))
        for k, stamp in enumerate(STAMPS):
            values = np.linspace(-k, k, layout.size)
            assert _is(template.bytes_of(stamp, values), layout.message(values, stamp, frame_id))
        with pytest.raises(ValueError, match="values"):
            template.bytes_of(STAMPS[0], np.zeros(layout.size + 1))
    clock = ClockTemplate(Clock())
    for stamp in STAMPS:
        assert _is(clock.bytes_of(stamp), Clock(clock=stamp))
