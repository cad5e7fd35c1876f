"""Stamped records of named float32 blocks, carried as ``sensor_msgs/PointCloud2`` of one point.

common_interfaces has no stamped float array: ``Float32MultiArray`` has no header, and the
graph's per-frame messages must carry their frame's stamp. A PointCloud2 with ``height`` =
``width`` = 1 is a header plus one record whose ``fields`` name its blocks (``PointField``
name, byte offset, FLOAT32, count = the block's size): a self-describing, stamped float vector
that every ROS tool can read. ``state`` (the 72-value state, blocks target_coefficients,
boundary_coefficients, apparent_wind), ``reward`` (one block ``reward``) and ``takeover`` (the teacher's
takeover of a robot: ``in_control``, ``yaw_rate_radps``) use it.

``RecordLayout(blocks)``: ``message(values, stamp, frame_id)`` builds one, ``fill(msg, values,
stamp)`` refills one (a publisher reuses its message: publishing serialises it at once),
``fault(msg)`` says why a message does not have this layout (or None), ``values(msg)`` reads its
float32 values without a copy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField

FLOAT32_BYTES = 4


class RecordLayout:
    """The layout of one kind of record: its named float32 blocks, in order."""

    def __init__(self, blocks: Sequence[tuple[str, int]]):
        self.blocks = tuple((str(name), int(size)) for name, size in blocks)
        if not self.blocks or any(size < 1 for _, size in self.blocks):
            raise ValueError(f"a record needs blocks of size >= 1, got {self.blocks}")
        self.size = sum(size for _, size in self.blocks)
        self.point_step = self.size * FLOAT32_BYTES
        offsets = np.cumsum([0] + [size for _, size in self.blocks])[:-1]
        self.fields = tuple((name, int(off) * FLOAT32_BYTES, PointField.FLOAT32, size)
                            for (name, size), off in zip(self.blocks, offsets, strict=True))

    def message(self, values: np.ndarray, stamp, frame_id: str = "") -> PointCloud2:
        """A record of ``values`` (``size`` numbers, rounded to float32) stamped ``stamp``."""
        data = np.ascontiguousarray(values, dtype=np.float32)
        if data.shape != (self.size,):
            raise ValueError(f"a record of this layout has {self.size} values, got shape {data.shape}")
        fields = [PointField(name=n, offset=o, datatype=t, count=c) for n, o, t, c in self.fields]
        msg = PointCloud2(height=1, width=1, fields=fields, is_bigendian=False, point_step=self.point_step,
                          row_step=self.point_step, is_dense=True)
        msg.header.stamp = stamp
        msg.header.frame_id = frame_id
        msg.data = data.tobytes()
        return msg

    def fill(self, msg: PointCloud2, values: np.ndarray, stamp) -> PointCloud2:
        """Put ``values`` and ``stamp`` into ``msg``, a record of this layout made by ``message``."""
        data = np.ascontiguousarray(values, dtype=np.float32)
        if data.shape != (self.size,):
            raise ValueError(f"a record of this layout has {self.size} values, got shape {data.shape}")
        msg.header.stamp = stamp
        msg.data = data.tobytes()
        return msg

    def fault(self, msg: PointCloud2) -> str | None:
        """Why ``msg`` is not a record of this layout, or None when it is one."""
        if msg.height != 1 or msg.width != 1:
            return f"{msg.height} x {msg.width} points, expected one"
        if msg.is_bigendian:
            return "big-endian data"
        if msg.point_step != self.point_step or msg.row_step != self.point_step or len(msg.data) != self.point_step:
            return f"{len(msg.data)} bytes (point_step {msg.point_step}), expected {self.point_step}"
        if tuple((f.name, f.offset, f.datatype, f.count) for f in msg.fields) != self.fields:
            got = [(f.name, f.count) for f in msg.fields]
            return f"fields {got}, expected {list(self.blocks)} of float32"
        return None

    def values(self, msg: PointCloud2) -> np.ndarray:
        """The record's values as a read-only float32 view (check ``fault`` first)."""
        return np.frombuffer(msg.data, dtype=np.float32)


REWARD = RecordLayout([("reward", 1)])
# A teacher's takeover of a robot for one frame: in_control 1 when the teacher sails the robot this frame, with the
# yaw rate it commands (rad/s); 0 (and a yaw rate of 0) when it leaves the robot to the agent.
TAKEOVER = RecordLayout([("in_control", 1), ("yaw_rate_radps", 1)])
