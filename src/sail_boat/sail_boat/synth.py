"""NMEA 0183 sentences of a known trajectory in a course's map: a GNSS, a compass and a wind instrument without noise.

For tests and bench runs of the drivers: ``circle_track`` samples a boat sailing at a constant speed
and yaw rate (with leeway: its course over ground differs from its heading), ``epoch_sentences``
writes one epoch of it as HDT, VTG, MWV and then GGA (the fix last, so that it finds that epoch's
heading). Positions carry 6 decimals of arc minutes (under 2 mm), angles 2 decimals of a degree.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from sail_boat.core.nmea import KNOT_MPS, checksum


@dataclass(frozen=True)
class TrackPoint:
    t_s: float  # UTC seconds of the day
    x_m: float
    y_m: float
    yaw_rad: float
    east_mps: float
    north_mps: float


def circle_track(n: int, dt_s: float, speed_mps: float, yaw_rate_radps: float, leeway_rad: float = 0.0,
                 start: tuple[float, float, float] = (0.0, 0.0, 0.0), t0_s: float = 43_200.0) -> list[TrackPoint]:
    """``n`` points ``dt_s`` apart of a boat at ``speed_mps`` over ground, its heading turning at ``yaw_rate_radps``
    from ``start`` (x m, y m, yaw rad) and its track ``leeway_rad`` counter-clockwise of its heading."""
    x0, y0, yaw0 = start
    points = []
    for k in range(n):
        t = k * dt_s
        yaw = yaw0 + yaw_rate_radps * t
        track = yaw + leeway_rad
        if yaw_rate_radps == 0.0:
            x = x0 + speed_mps * t * math.cos(track)
            y = y0 + speed_mps * t * math.sin(track)
        else:
            radius = speed_mps / yaw_rate_radps
            x = x0 + radius * (math.sin(track) - math.sin(yaw0 + leeway_rad))
            y = y0 - radius * (math.cos(track) - math.cos(yaw0 + leeway_rad))
        points.append(TrackPoint(t0_s + t, x, y, math.remainder(yaw, 2 * math.pi), speed_mps * math.cos(track),
                                 speed_mps * math.sin(track)))
    return points


def geodetic(point: TrackPoint, datum: tuple[float, float]) -> tuple[float, float]:
    """The point's latitude and longitude (deg) about ``datum``, by pymap3d's inverse of the map's conversion."""
    import pymap3d

    lat, lon, _ = pymap3d.enu2geodetic(point.x_m, point.y_m, 0.0, datum[0], datum[1], 0.0)
    return float(lat), float(lon)


def _time(t_s: float) -> str:
    t = t_s % 86_400.0
    hours, rest = divmod(t, 3600.0)
    minutes, seconds = divmod(rest, 60.0)
    return f"{int(hours):02d}{int(minutes):02d}{seconds:05.2f}"


def _angle(value_deg: float, width: int, positive: str, negative: str) -> tuple[str, str]:
    degrees, minutes = divmod(abs(value_deg), 1.0)
    return f"{int(degrees):0{width}d}{minutes * 60.0:09.6f}", positive if value_deg >= 0 else negative


def compass_deg(yaw_rad: float) -> float:
    """The heading clockwise from north (0 <= h < 360) of an ENU yaw."""
    return (90.0 - math.degrees(yaw_rad)) % 360.0


def gga(t_s: float, lat_deg: float, lon_deg: float, talker: str = "GP") -> str:
    lat, ns = _angle(lat_deg, 2, "N", "S")
    lon, ew = _angle(lon_deg, 3, "E", "W")
    return checksum(f"{talker}GGA,{_time(t_s)},{lat},{ns},{lon},{ew},1,09,0.8,12.0,M,40.0,M,,")


def rmc(t_s: float, lat_deg: float, lon_deg: float, speed_mps: float, course_deg: float) -> str:
    lat, ns = _angle(lat_deg, 2, "N", "S")
    lon, ew = _angle(lon_deg, 3, "E", "W")
    return checksum(f"GPRMC,{_time(t_s)},A,{lat},{ns},{lon},{ew},{speed_mps / KNOT_MPS:.3f},{course_deg:.2f},"
                    "010624,,,A")


def hdt(yaw_rad: float) -> str:
    return checksum(f"HEHDT,{compass_deg(yaw_rad):.2f},T")


def vtg(east_mps: float, north_mps: float) -> str:
    speed = math.hypot(east_mps, north_mps)
    course = math.degrees(math.atan2(east_mps, north_mps)) % 360.0
    return checksum(f"GPVTG,{course:.2f},T,,M,{speed / KNOT_MPS:.3f},N,{speed * 3.6:.3f},K,A")


def mwv(air_x_mps: float, air_y_mps: float) -> str:
    """MWV (relative) of the air velocity in the instrument's axes: the angle the wind comes from, clockwise."""
    angle = math.degrees(math.atan2(air_y_mps, -air_x_mps)) % 360.0
    return checksum(f"WIMWV,{angle:.2f},R,{math.hypot(air_x_mps, air_y_mps):.3f},M,A")


def epoch_sentences(point: TrackPoint, datum: tuple[float, float],
                    wind: tuple[float, float] | None = None) -> list[str]:
    """One epoch of ``point``: HDT, VTG, MWV of ``wind`` (the air velocity at the instrument, if given), then GGA."""
    lat, lon = geodetic(point, datum)
    lines = [hdt(point.yaw_rad), vtg(point.east_mps, point.north_mps)]
    if wind is not None:
        lines.append(mwv(*wind))
    return lines + [gga(point.t_s, lat, lon)]
