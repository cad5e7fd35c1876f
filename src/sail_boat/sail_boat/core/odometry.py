"""A boat's odometry in the course's map frame from its GNSS fixes, heading and ground velocity.

Each fix is one odometry: its position converted to the map's ENU metres about the course's datum
(``sail_sim.core.geo_course.enu_of_geodetic``: pymap3d, height 0), the heading nearest to it within
``max_heading_age_s`` (no heading, no odometry), the velocity over ground rotated into the
boat's frame (x surge, y sway) and the yaw rate. The velocity is the newest ground velocity within
``max_velocity_age_s`` of the fix; without one, the change from the previous fix if that is recent
enough; else zero. The yaw rate is a gyro's when the heading carries one, else the headings'
(``YawRateEstimator``), else zero. Stamps are integer nanoseconds on the drivers' clock (a header
stamp, exactly); the fix's is the odometry's.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

from sail_sim.core.geo_course import enu_of_geodetic, parse_datum

from sail_boat.core.yaw_rate import YawRateEstimator

VELOCITY_SOURCES = ("ground velocity", "fixes", "none")
NS_PER_S = 1_000_000_000
MAX_HEADINGS = 1000  # headings kept to pair fixes with (those of the last 2 max_heading_age_s, at most this many)


@dataclass(frozen=True)
class OdomConfig:
    datum_lat_deg: float
    datum_lon_deg: float
    max_heading_age_s: float = 1.0
    max_velocity_age_s: float = 2.0
    max_distance_from_datum_m: float = 50_000.0
    yaw_rate_window_s: float = 0.5

    def __post_init__(self) -> None:
        parse_datum({"lat_deg": self.datum_lat_deg, "lon_deg": self.datum_lon_deg})  # ValueError names the fault
        for name in ("max_heading_age_s", "max_velocity_age_s", "max_distance_from_datum_m", "yaw_rate_window_s"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def datum(self) -> tuple[float, float]:
        return self.datum_lat_deg, self.datum_lon_deg


@dataclass(frozen=True)
class BoatOdometry:
    stamp_ns: int
    x_m: float
    y_m: float
    yaw_rad: float
    surge_mps: float
    sway_mps: float
    yaw_rate_radps: float
    velocity_from: str  # one of VELOCITY_SOURCES


class OdomAssembler:
    """Takes headings, ground velocities and fixes as they come; each valid fix gives a ``BoatOdometry``.

    A fix is paired with the heading nearest to it in time: at once when a heading stamped at or after
    it has come, else when the next heading (or, failing that, the next fix) comes. The instruments'
    topics are independent streams, so a fix may well arrive a moment before the heading read with it.
    """

    def __init__(self, config: OdomConfig):
        self.config = config
        self._headings: deque[tuple[int, float]] = deque(maxlen=MAX_HEADINGS)  # (stamp ns, yaw rad)
        self._gyro: float | None = None  # the yaw rate (rad/s) of the newest heading, if it carried one
        self._velocity: tuple[int, float, float] | None = None  # (stamp ns, east m/s, north m/s)
        self._fix: tuple[int, float, float] | None = None  # (stamp ns, x m, y m) of the last fix paired
        self._pending: tuple[int, float, float] | None = None  # a fix waiting for its heading
        self._heading_age_ns = round(config.max_heading_age_s * NS_PER_S)
        self._velocity_age_ns = round(config.max_velocity_age_s * NS_PER_S)
        self._yaw_rate = YawRateEstimator(config.yaw_rate_window_s, config.max_heading_age_s)

    def heading(self, stamp_ns: int, yaw_rad: float, yaw_rate_radps: float | None = None) -> list[BoatOdometry | str]:
        """A heading (ENU yaw) and, from a sensor that measures it, its yaw rate; returns the odometry (or the
        fault) of a fix that waited for it."""
        self._headings.append((stamp_ns, yaw_rad))
        while stamp_ns - self._headings[0][0] > 2 * self._heading_age_ns:
            self._headings.popleft()
        self._yaw_rate.add(stamp_ns / NS_PER_S, yaw_rad)
        self._gyro = yaw_rate_radps
        return [self._pair()] if self._pending is not None and stamp_ns >= self._pending[0] else []

    def velocity(self, stamp_ns: int, east_mps: float, north_mps: float) -> None:
        self._velocity = (stamp_ns, east_mps, north_mps)

    def fix(self, stamp_ns: int, lat_deg: float, lon_deg: float) -> list[BoatOdometry | str]:
        """The odometry (or why there is none, a short phrase) of the fix that waited, if one did, and of this
        fix if its heading has come."""
        out = [self._pair()] if self._pending is not None else []
        x, y = (float(v) for v in enu_of_geodetic(lat_deg, lon_deg, self.config.datum)[0])
        if math.hypot(x, y) > self.config.max_distance_from_datum_m:
            return [*out, "farther from the datum than max_distance_from_datum_m"]
        self._pending = (stamp_ns, x, y)
        if self._headings and self._headings[-1][0] >= stamp_ns:
            out.append(self._pair())
        return out

    def _pair(self) -> BoatOdometry | str:
        """The pending fix with the heading nearest to it, if one is within max_heading_age_s."""
        (stamp_ns, x, y), self._pending = self._pending, None
        previous, self._fix = self._fix, (stamp_ns, x, y)
        nearest = min(self._headings, key=lambda h: abs(h[0] - stamp_ns), default=None)
        if nearest is None or abs(nearest[0] - stamp_ns) > self._heading_age_ns:
            return "no heading within max_heading_age_s"
        yaw = nearest[1]
        east, north, source = self._ground_velocity(stamp_ns, x, y, previous)
        cos, sin = math.cos(yaw), math.sin(yaw)
        return BoatOdometry(stamp_ns, x, y, yaw, cos * east + sin * north, -sin * east + cos * north,
                            self._current_yaw_rate(), source)

    def _ground_velocity(self, stamp_ns: int, x: float, y: float, previous) -> tuple[float, float, str]:
        max_age = self._velocity_age_ns
        if self._velocity is not None and abs(stamp_ns - self._velocity[0]) <= max_age:
            return self._velocity[1], self._velocity[2], "ground velocity"
        if previous is not None and 0 < stamp_ns - previous[0] <= max_age:
            dt = (stamp_ns - previous[0]) / NS_PER_S
            return (x - previous[1]) / dt, (y - previous[2]) / dt, "fixes"
        return 0.0, 0.0, "none"

    def _current_yaw_rate(self) -> float:
        if self._gyro is not None:
            return self._gyro
        rate = self._yaw_rate.rate()
        return 0.0 if rate is None else rate
