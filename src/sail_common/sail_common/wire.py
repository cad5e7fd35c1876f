"""The graph's per-frame messages read straight from their serialised bytes (a subscription with ``raw=True``).

rclpy turns every message it takes into Python objects: each nested message, header and stamp is
built and checked field by field, which costs a node far more than the values it uses (an Odometry
is a dozen objects and two 36-value covariance arrays). ``reader(msg_type)`` gives a function that
reads the serialised form (CDR, little-endian, as Fast DDS writes it) of one of the hot per-frame
types into a light object with the same attribute names a node reads (``header.stamp``, ``ranges``,
``pose.pose.position.x`` ...), a stamp as a ``Stamp`` (``sec``, ``nanosec``: what ``stamp_ns`` and the
templates of ``sail_common.wire_out`` read; a ROS message's header takes a ``Time`` made of them); any
other encoding, or bytes that do not parse, go through rclpy's own ``deserialize_message``, so a
reader never changes what a node sees, only what it costs. The values are the message's own: float32
arrays as numpy views, float64 as Python floats. Bytes that rclpy cannot deserialise either (a
truncated or forged sample: any publisher may send bytes) read as None. ``subscribe`` makes such a
subscription and drops those, counted as ``UNREADABLE`` on the node's fault counter, where rclpy would
log and drop them for an ordinary subscription.
"""

from __future__ import annotations

from collections.abc import Callable
import struct
from types import SimpleNamespace

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import LaserScan, PointCloud2

CDR_LE = b"\x00\x01"  # encapsulation of plain little-endian CDR: alignment counted from byte 4
_BASE = 4
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_F32X7 = struct.Struct("<7f")
_F64X3 = struct.Struct("<3d")
_F64X6 = struct.Struct("<6d")
_F64X7 = struct.Struct("<7d")
_COVARIANCE_BYTES = 36 * 8


class Stamp:
    """A header's stamp as read from the bytes."""

    __slots__ = ("sec", "nanosec")

    def __init__(self, sec: int, nanosec: int):
        self.sec = sec
        self.nanosec = nanosec


def _align(pos: int, n: int) -> int:
    return pos + (-(pos - _BASE) % n)


def _string(data: bytes, pos: int) -> tuple[str, int]:
    pos = _align(pos, 4)
    (n,) = _U32.unpack_from(data, pos)
    if n == 0 or pos + 4 + n > len(data) or data[pos + 3 + n] != 0:
        raise ValueError("string out of bounds or not terminated")
    return data[pos + 4: pos + 3 + n].decode(), pos + 4 + n


def _header(data: bytes) -> tuple[SimpleNamespace, int]:
    sec, nanosec = _STAMP.unpack_from(data, _BASE)
    frame_id, pos = _string(data, _BASE + 8)
    return SimpleNamespace(stamp=Stamp(sec, nanosec), frame_id=frame_id), pos


def _floats(data: bytes, pos: int) -> tuple[np.ndarray, int]:
    """A sequence<float32> at ``pos``: a read-only view and the position after it."""
    pos = _align(pos, 4)
    (n,) = _U32.unpack_from(data, pos)
    end = pos + 4 + 4 * n
    if end > len(data):
        raise ValueError("sequence out of bounds")
    return np.frombuffer(data, dtype=np.float32, count=n, offset=pos + 4), end


def _vector(x: float, y: float, z: float) -> SimpleNamespace:
    return SimpleNamespace(x=x, y=y, z=z)


def read_laser_scan(data: bytes) -> SimpleNamespace:
    header, pos = _header(data)
    pos = _align(pos, 4)
    values = _F32X7.unpack_from(data, pos)
    ranges, pos = _floats(data, pos + _F32X7.size)
    intensities, _ = _floats(data, pos)
    return SimpleNamespace(header=header, angle_min=values[0], angle_max=values[1], angle_increment=values[2],
                           time_increment=values[3], scan_time=values[4], range_min=values[5],
                           range_max=values[6], ranges=ranges, intensities=intensities)


def read_vector3_stamped(data: bytes) -> SimpleNamespace:
    header, pos = _header(data)
    return SimpleNamespace(header=header, vector=_vector(*_F64X3.unpack_from(data, _align(pos, 8))))


def read_twist_stamped(data: bytes) -> SimpleNamespace:
    header, pos = _header(data)
    v = _F64X6.unpack_from(data, _align(pos, 8))
    return SimpleNamespace(header=header, twist=SimpleNamespace(linear=_vector(*v[:3]), angular=_vector(*v[3:])))


def read_odometry(data: bytes) -> SimpleNamespace:
    """Header, child frame, pose and twist; the covariances are not read (no node uses them)."""
    header, pos = _header(data)
    child_frame_id, pos = _string(data, pos)
    pos = _align(pos, 8)
    p = _F64X7.unpack_from(data, pos)
    pos += _F64X7.size + _COVARIANCE_BYTES
    t = _F64X6.unpack_from(data, pos)
    if pos + _F64X6.size + _COVARIANCE_BYTES > len(data):
        raise ValueError("twist covariance out of bounds")
    pose = SimpleNamespace(position=_vector(*p[:3]), orientation=SimpleNamespace(x=p[3], y=p[4], z=p[5], w=p[6]))
    twist = SimpleNamespace(linear=_vector(*t[:3]), angular=_vector(*t[3:]))
    return SimpleNamespace(header=header, child_frame_id=child_frame_id, pose=SimpleNamespace(pose=pose),
                           twist=SimpleNamespace(twist=twist))


def _point_fields(data: bytes, pos: int) -> tuple[list[SimpleNamespace], int]:
    pos = _align(pos, 4)
    (n,) = _U32.unpack_from(data, pos)
    pos += 4
    fields = []
    for _ in range(n):
        name, pos = _string(data, pos)
        pos = _align(pos, 4)
        (offset,) = _U32.unpack_from(data, pos)
        datatype = data[pos + 4]
        pos = _align(pos + 5, 4)
        (count,) = _U32.unpack_from(data, pos)
        fields.append(SimpleNamespace(name=name, offset=offset, datatype=datatype, count=count))
        pos += 4
    return fields, pos


def read_point_cloud2(data: bytes) -> SimpleNamespace:
    """Every field; ``data`` is the bytes of its points (a copy-free slice is not worth a view: records are small)."""
    header, pos = _header(data)
    pos = _align(pos, 4)
    height, width = struct.unpack_from("<II", data, pos)
    fields, pos = _point_fields(data, pos + 8)
    is_bigendian = bool(data[pos])
    pos = _align(pos + 1, 4)
    point_step, row_step, n = struct.unpack_from("<III", data, pos)
    pos += 12
    if pos + n + 1 > len(data):
        raise ValueError("data out of bounds")
    return SimpleNamespace(header=header, height=height, width=width, fields=fields, is_bigendian=is_bigendian,
                           point_step=point_step, row_step=row_step, data=data[pos: pos + n],
                           is_dense=bool(data[pos + n]))


READERS = {LaserScan: read_laser_scan, Vector3Stamped: read_vector3_stamped, TwistStamped: read_twist_stamped,
           Odometry: read_odometry, PointCloud2: read_point_cloud2}


UNREADABLE = "bytes that do not deserialise"


def reader(msg_type) -> Callable[[bytes], object]:
    """bytes -> the message's values, for a subscription with ``raw=True`` to ``msg_type`` (one of ``READERS``);
    None for bytes that neither this reader nor rclpy can deserialise."""
    fast = READERS[msg_type]

    def read(data: bytes):
        if data[:2] == CDR_LE:
            try:
                return fast(data)
            except (struct.error, ValueError, IndexError, UnicodeDecodeError):
                pass
        try:
            return deserialize_message(data, msg_type)  # another encoding, or bytes only rclpy can judge
        except RuntimeError:  # rclpy's RMWError: not a message of this type
            return None

    return read


def subscribe(node, msg_type, topic: str, callback: Callable[[object], None], qos,
              drop: Callable[[str, str], None], **kwargs):
    """``node``'s subscription to ``topic`` that reads each ``msg_type`` from its bytes (``reader``) and calls
    ``callback`` with it; unreadable bytes are ``drop(topic, UNREADABLE)``. ``kwargs`` go to
    ``create_subscription``."""
    read = reader(msg_type)

    def on_bytes(data: bytes) -> None:
        msg = read(data)
        if msg is None:
            drop(topic, UNREADABLE)
        else:
            callback(msg)

    return node.create_subscription(msg_type, topic, on_bytes, qos, raw=True, **kwargs)
