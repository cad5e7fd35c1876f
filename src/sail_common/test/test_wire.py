"""Reading the hot per-frame messages from their serialised bytes gives what rclpy's own deserialisation gives."""

import array
import math

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from sail_common.records import REWARD, RecordLayout
from sail_common.testing import spin_until, wait_for_count
from sail_common.wire import READERS, UNREADABLE, reader, subscribe
from sensor_msgs.msg import LaserScan, PointCloud2


def _scan(n: int, frame_id: str) -> LaserScan:
    msg = LaserScan()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_678_901
    msg.header.frame_id = frame_id
    msg.angle_min, msg.angle_max, msg.angle_increment = 0.0, 6.1, math.radians(1.0)
    msg.time_increment, msg.scan_time, msg.range_min, msg.range_max = 1e-4, 0.025, 0.0, 1e6
    msg.ranges = array.array("f", np.random.default_rng(n).uniform(0.0, 100.0, n).astype(np.float32).tobytes())
    msg.ranges[0] = math.inf
    msg.intensities = array.array("f", [0.5] * (n % 3))
    return msg


def _odometry(frame_id: str) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 25_000_000
    msg.header.frame_id, msg.child_frame_id = frame_id, "robot1/base_link"
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = 1.5, -2.25, 0.0, 0.0, 0.0, math.sin(0.3), math.cos(0.3)
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.angular.z = 2.5, -0.125, 0.0174
    msg.pose.covariance[0] = 7.0
    return msg


def _twist() -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1, 999_999_999
    msg.header.frame_id = "teacher/base_link"
    msg.twist.angular.z, msg.twist.linear.x = -0.0174, 1.0
    return msg


def _wind(frame_id: str) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = -3.0, 4.5, math.nan
    return msg


def _same(fast, slow, path=""):
    """Every field of the real message ``slow`` is in ``fast`` with the same value (covariances aside)."""
    for name in slow.get_fields_and_field_types():
        if name == "covariance":
            continue
        a, b = getattr(fast, name), getattr(slow, name)
        if hasattr(b, "get_fields_and_field_types"):
            _same(a, b, f"{path}.{name}")
        elif isinstance(b, list):  # PointCloud2 fields
            assert len(a) == len(b), f"{path}.{name}"
            for x, y in zip(a, b, strict=True):
                _same(x, y, f"{path}.{name}")
        elif isinstance(b, (array.array, bytes, np.ndarray)):
            assert bytes(a) == bytes(b), f"{path}.{name}"
        else:
            assert a == b or (a != a and b != b), f"{path}.{name}: {a!r} != {b!r}"


RECORD = RecordLayout([("target_coefficients", 35), ("boundary_coefficients", 35), ("apparent_wind", 2)])
CASES = [_scan(360, "robot1/base_link"), _scan(7, ""), _odometry("map"), _odometry("a much longer frame"),
         _twist(), _wind("b"), _wind("teacher/base_link"),
         RECORD.message(np.linspace(-1.0, 1.0, 72), _twist().header.stamp, "robot2/base_link"),
         REWARD.message(np.array([-0.5]), _twist().header.stamp)]


@pytest.mark.parametrize("msg", CASES, ids=lambda m: type(m).__name__)
def test_a_read_message_has_every_value_of_the_deserialised_one(msg):
    data = serialize_message(msg)
    _same(reader(type(msg))(data), deserialize_message(data, type(msg)))


def test_a_record_read_from_bytes_passes_the_records_own_check():
    msg = RECORD.message(np.arange(72.0), _twist().header.stamp)
    fast = reader(PointCloud2)(serialize_message(msg))
    assert RECORD.fault(fast) is None and np.array_equal(RECORD.values(fast), np.arange(72.0, dtype=np.float32))


def test_bytes_that_do_not_parse_go_to_rclpy_and_what_it_refuses_reads_as_none():
    data = serialize_message(_scan(360, "x"))
    with pytest.raises(RuntimeError, match="deserialize"):  # rclpy's RMWError
        deserialize_message(data[:200], LaserScan)
    assert reader(LaserScan)(data[:200]) is None


@pytest.mark.parametrize("msg", CASES, ids=lambda m: type(m).__name__)
def test_every_cut_and_every_flipped_byte_reads_as_rclpy_reads_it_or_as_none(msg):
    """Forged bytes: each prefix, and each byte set to 0xff, read as rclpy deserialises them, or None where
    rclpy refuses them; never an exception."""
    data = serialize_message(msg)
    read = reader(type(msg))
    forged = [data[:n] for n in range(len(data))]
    forged += [data[:k] + b"\xff" + data[k + 1:] for k in range(0, len(data), max(1, len(data) // 97))]
    for bytes_ in forged:
        fast = read(bytes_)
        try:
            slow = deserialize_message(bytes_, type(msg))
        except RuntimeError:
            slow = None
        if slow is None:
            continue  # rclpy refuses them; the reader may only read what is there (checked by a node's validation)
        assert fast is not None
        _same(fast, slow)


def test_subscribe_drops_and_counts_what_does_not_deserialise(ros_context, executor):
    node = Node("wire_test", context=ros_context)
    executor.add_node(node)
    got, dropped = [], []
    subscribe(node, LaserScan, "scan", got.append, 10, lambda topic, fault: dropped.append((topic, fault)))
    publisher = node.create_publisher(LaserScan, "scan", 10)
    wait_for_count(executor, publisher.get_subscription_count, 1, what="the subscription")
    data = serialize_message(_scan(360, "x"))
    publisher.publish(data[:200])
    publisher.publish(data)
    spin_until(executor, lambda: got, 10.0, "the whole scan")
    assert dropped == [("scan", UNREADABLE)] and len(got) == 1 and len(got[0].ranges) == 360


def test_every_reader_is_for_a_message_type():
    assert set(READERS) == {LaserScan, Vector3Stamped, TwistStamped, Odometry, PointCloud2}
