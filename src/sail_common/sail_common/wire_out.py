"""The graph's per-frame messages written as their serialised bytes (``Publisher.publish`` takes bytes too).

rclpy converts every Python message it publishes field by field into its C form before DDS
serialises it: for an Odometry, a dozen nested objects and two 36-value covariances, every frame.
A ``Template`` is one message of a publisher serialised once by rclpy itself (``serialize_message``:
the bytes are exactly rclpy's), with the offsets of the values that change from frame to frame;
``bytes_of(...)`` patches those into a copy. The fixed parts (frame ids, scan geometry, record
fields, zero covariances) stay as the template's message has them. Each template knows its
layout from the message: CDR, little-endian, alignment counted from byte 4 (after the
encapsulation), a header first (stamp at bytes 4..12).
"""

from __future__ import annotations

import numpy as np
from rclpy.serialization import serialize_message

from sail_common.wire import (  # the one description of the CDR layout, shared with the readers
    _BASE,
    _COVARIANCE_BYTES,
    _F64X3,
    _F64X6,
    _F64X7,
    _STAMP,
    _U32,
    CDR_LE,
    _align,
)


def _after_string(data: bytes, pos: int) -> int:
    pos = _align(pos, 4)
    return pos + 4 + _U32.unpack_from(data, pos)[0]


class Template:
    """A message serialised once; ``stamped(sec, nanosec)`` and the subclasses' writers patch a copy."""

    def __init__(self, msg):
        self.bytes = bytearray(serialize_message(msg))
        if self.bytes[:2] != CDR_LE:
            raise ValueError(f"rclpy serialised {type(msg).__name__} as {bytes(self.bytes[:2])!r}, not CDR_LE")
        self.after_header = _after_string(self.bytes, _BASE + 8)

    def _stamp(self, stamp) -> None:
        _STAMP.pack_into(self.bytes, _BASE, stamp.sec, stamp.nanosec)


class ScanTemplate(Template):
    """A LaserScan of a fixed geometry and ray count: stamp and ranges change."""

    def __init__(self, msg):
        super().__init__(msg)
        n = len(msg.ranges)
        self._ranges = len(self.bytes) - 4 - 4 * len(msg.intensities) - 4 * n
        self._n = n

    def bytes_of(self, stamp, ranges: np.ndarray) -> bytes:
        """Stamped ``stamp``, with float32 ``ranges`` (n_rays,)."""
        self._stamp(stamp)
        self.bytes[self._ranges: self._ranges + 4 * self._n] = np.ascontiguousarray(ranges, np.float32).tobytes()
        return bytes(self.bytes)


class VectorTemplate(Template):
    """A Vector3Stamped (or any header followed by three float64): stamp and x, y, z change."""

    def __init__(self, msg):
        super().__init__(msg)
        self._values = _align(self.after_header, 8)

    def bytes_of(self, stamp, x: float, y: float, z: float = 0.0) -> bytes:
        self._stamp(stamp)
        _F64X3.pack_into(self.bytes, self._values, x, y, z)
        return bytes(self.bytes)


class TwistTemplate(Template):
    """A TwistStamped: stamp and the yaw rate (``twist.angular.z``) change; the rest stays zero."""

    def __init__(self, msg):
        super().__init__(msg)
        self._values = _align(self.after_header, 8)

    def bytes_of(self, stamp, yaw_rate: float) -> bytes:
        self._stamp(stamp)
        _F64X6.pack_into(self.bytes, self._values, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_rate)
        return bytes(self.bytes)


class OdometryTemplate(Template):
    """An Odometry (frame ids fixed, covariances as the template has them): stamp, pose and twist change."""

    def __init__(self, msg):
        super().__init__(msg)
        self._pose = _align(_after_string(self.bytes, self.after_header), 8)
        self._twist = self._pose + _F64X7.size + _COVARIANCE_BYTES

    def bytes_of(self, stamp, position: tuple, orientation: tuple, linear: tuple, angular: tuple) -> bytes:
        """``position`` (x, y, z), ``orientation`` (x, y, z, w), ``linear`` and ``angular`` (x, y, z)."""
        self._stamp(stamp)
        _F64X7.pack_into(self.bytes, self._pose, *position, *orientation)
        _F64X6.pack_into(self.bytes, self._twist, *linear, *angular)
        return bytes(self.bytes)


class RecordTemplate(Template):
    """A record (``sail_common.records``: a PointCloud2 of one point): stamp and its float32 values change."""

    def __init__(self, msg):
        super().__init__(msg)
        self._size = len(msg.data)
        self._data = len(self.bytes) - 1 - self._size  # the data, then is_dense (one byte)

    def bytes_of(self, stamp, values: np.ndarray) -> bytes:
        data = np.ascontiguousarray(values, np.float32).tobytes()
        if len(data) != self._size:
            raise ValueError(f"a record of this layout has {self._size // 4} values, got {len(data) // 4}")
        self._stamp(stamp)
        self.bytes[self._data: self._data + self._size] = data
        return bytes(self.bytes)


class ClockTemplate(Template):
    """A rosgraph_msgs/Clock: one Time, no header."""

    def __init__(self, msg):
        self.bytes = bytearray(serialize_message(msg))
        if self.bytes[:2] != CDR_LE:
            raise ValueError(f"rclpy serialised Clock as {bytes(self.bytes[:2])!r}, not CDR_LE")

    def bytes_of(self, stamp) -> bytes:
        self._stamp(stamp)
        return bytes(self.bytes)
