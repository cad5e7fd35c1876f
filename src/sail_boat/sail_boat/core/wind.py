"""A masthead wind instrument's reading to the apparent wind in the boat's frame, and which frame it belongs to.

The instrument gives the air's velocity in its own axes (x its zero mark, y 90 deg to the left;
``nmea.InstrumentWind.air_velocity``). Mounted with its zero mark turned ``mount_offset_deg``
counter-clockwise from the bow (seen from above), the air velocity in ``base_link`` is that vector
turned by the same angle, times ``speed_scale`` (the instrument's speed calibration).

``WindFrames`` stamps the wind with the graph's frames: the newest reading within ``max_age_s`` of a
frame's stamp is that frame's apparent wind, so the wind pairs by stamp with the frame's other
messages; each frame gets it once.
"""

from __future__ import annotations

from dataclasses import dataclass
import math


@dataclass(frozen=True)
class WindMount:
    mount_offset_deg: float = 0.0
    speed_scale: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mount_offset_deg) and abs(self.mount_offset_deg) <= 180.0):
            raise ValueError(f"mount_offset_deg must lie within -180..180, got {self.mount_offset_deg}")
        if not (math.isfinite(self.speed_scale) and self.speed_scale > 0.0):
            raise ValueError(f"speed_scale must be > 0, got {self.speed_scale}")

    def to_base(self, x_mps: float, y_mps: float) -> tuple[float, float]:
        """The air velocity (instrument axes) in the boat's frame."""
        offset = math.radians(self.mount_offset_deg)
        cos, sin = math.cos(offset), math.sin(offset)
        return self.speed_scale * (cos * x_mps - sin * y_mps), self.speed_scale * (sin * x_mps + cos * y_mps)


class WindFrames:
    """The newest wind reading, handed to each frame once, if it is recent enough (stamps in integer ns)."""

    def __init__(self, max_age_s: float):
        self.max_age_ns = round(max_age_s * 1e9)
        self._reading: tuple[int, float, float] | None = None  # (stamp ns, x m/s, y m/s) in base_link
        self._last_frame_ns: int | None = None

    def reading(self, stamp_ns: int, x_mps: float, y_mps: float) -> None:
        self._reading = (stamp_ns, x_mps, y_mps)

    def frame(self, stamp_ns: int) -> tuple[float, float] | str:
        """The apparent wind of the frame stamped ``stamp_ns``, or why it gets none."""
        if self._last_frame_ns is not None and stamp_ns <= self._last_frame_ns:
            return "frame stamp not after the last frame's"
        self._last_frame_ns = stamp_ns
        if self._reading is None or abs(stamp_ns - self._reading[0]) > self.max_age_ns:
            return "no wind reading within max_age_s"
        return self._reading[1], self._reading[2]
