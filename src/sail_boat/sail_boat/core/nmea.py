"""NMEA 0183 lines to readings: pynmea2 splits a sentence and verifies its checksum, every field used is checked here.

pynmea2 leaves a field it cannot convert as its text and reads an empty position as 0 deg, so each
field is converted again from its raw text: empty, non-numeric, non-finite (``nan``) or out-of-range
values drop the sentence with a short reason, which the node counts on ``~/input_faults``.

Readings (angles on the chart are NMEA's: degrees clockwise from true north):

- ``Fix`` from GGA or RMC: latitude, longitude (WGS 84), height above the ellipsoid (GGA's
  altitude plus its geoid separation; NaN when not given), HDOP (NaN when not given) and GGA's
  fix quality (RMC's valid fix counts as 1).
- ``Heading`` from HDT (true) or HDG (magnetic + deviation + variation, east positive; a missing
  variation is ``NmeaConfig.magnetic_variation_deg``): ``yaw_rad`` is the ENU yaw (REP-103).
- ``GroundVelocity`` from VTG or RMC: speed and course over ground, east and north components.
- ``InstrumentWind`` from MWV with reference R (relative: the apparent wind): the angle the wind
  comes from, clockwise from the instrument's zero mark, and its speed.

A sentence pynmea2 knows but that is not used here (GSV, ZDA, DBT, MWV with reference T, a fix or
velocity sentence not selected) is ignored, not a fault; one it does not know is a fault.
"""

from __future__ import annotations

from dataclasses import dataclass
import datetime
import math

import pynmea2

KNOT_MPS = 1852.0 / 3600.0
SPEED_UNITS_MPS = {"N": KNOT_MPS, "M": 1.0, "K": 1.0 / 3.6, "S": 1609.344 / 3600.0}  # MWV's units
STILL_SPEED_MPS = 0.1  # below this a receiver may leave the course empty: the velocity is taken as zero
FIX_SENTENCES = ("GGA", "RMC")
VELOCITY_SENTENCES = ("VTG", "RMC")
HEADING_SENTENCES = ("HDT", "HDG")
WIND_SENTENCES = ("MWV",)
USED = FIX_SENTENCES + VELOCITY_SENTENCES[:1] + HEADING_SENTENCES + WIND_SENTENCES
LINE_TOPIC = "nmea"  # the fault topic of a line that is no sentence of a type used here
MEASURED_GGA_QUALITIES = (1, 2, 3, 4, 5)  # GPS, DGPS, PPS, RTK fixed, RTK float; 6-8 are estimates or fakes


@dataclass(frozen=True)
class NmeaConfig:
    fix_sentences: tuple[str, ...] = FIX_SENTENCES
    velocity_sentences: tuple[str, ...] = VELOCITY_SENTENCES
    magnetic_variation_deg: float = 0.0  # east positive, for an HDG sentence without its own
    require_checksum: bool = True
    max_line_chars: int = 120  # NMEA 0183 allows 82; longer is garbage (a line that never ends, say)

    def __post_init__(self) -> None:
        for name, allowed in (("fix_sentences", FIX_SENTENCES), ("velocity_sentences", VELOCITY_SENTENCES)):
            unknown = set(getattr(self, name)) - set(allowed)
            if unknown:
                raise ValueError(f"{name}: {sorted(unknown)} not among {list(allowed)}")
        if not math.isfinite(self.magnetic_variation_deg) or abs(self.magnetic_variation_deg) > 180.0:
            raise ValueError(f"magnetic_variation_deg must lie within -180..180, got {self.magnetic_variation_deg}")


@dataclass(frozen=True)
class Fix:
    lat_deg: float
    lon_deg: float
    altitude_m: float  # above the WGS 84 ellipsoid; NaN when not given
    hdop: float  # NaN when not given
    quality: int  # GGA's fix quality (1 GPS, 2 DGPS, 3 PPS, 4 RTK fixed, 5 RTK float); 1 for RMC


@dataclass(frozen=True)
class Heading:
    true_deg: float  # clockwise from true north, 0 <= h < 360

    @property
    def yaw_rad(self) -> float:
        """The ENU yaw: counter-clockwise from east, in (-pi, pi]."""
        return wrap_rad(math.radians(90.0 - self.true_deg))


@dataclass(frozen=True)
class GroundVelocity:
    speed_mps: float
    course_deg: float | None  # clockwise from true north; None at rest when the receiver gives none

    @property
    def east_north_mps(self) -> tuple[float, float]:
        if self.course_deg is None:
            return 0.0, 0.0
        course = math.radians(self.course_deg)
        return self.speed_mps * math.sin(course), self.speed_mps * math.cos(course)


@dataclass(frozen=True)
class InstrumentWind:
    angle_deg: float  # where the wind comes from, clockwise from the instrument's zero mark
    speed_mps: float

    @property
    def air_velocity(self) -> tuple[float, float]:
        """The air's velocity (where it flows to) in the instrument's axes: x its zero mark, y 90 deg to the left."""
        angle = math.radians(self.angle_deg)
        return -self.speed_mps * math.cos(angle), self.speed_mps * math.sin(angle)


Reading = Fix | Heading | GroundVelocity | InstrumentWind


@dataclass(frozen=True)
class Parsed:
    """What one line gave: readings, or the reason it was dropped (``fault``, counted under ``fault_topic``)."""

    sentence_type: str = ""  # "GGA", "HDT", ...; "" when the line was no sentence
    readings: tuple[Reading, ...] = ()
    fault: str | None = None
    time_of_day_s: float | None = None  # the UTC time of day of a sentence that carries one (GGA, RMC, ZDA)

    @property
    def fault_topic(self) -> str:
        return self.sentence_type if self.sentence_type in USED else LINE_TOPIC


class _Fault(ValueError):
    """A field that drops its sentence; the message is the reason."""


def wrap_rad(angle: float) -> float:
    """``angle`` in (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def _raw(msg, name: str) -> str:
    index = msg.name_to_idx.get(name)
    return msg.data[index].strip() if index is not None and index < len(msg.data) else ""


def _number(msg, name: str, low: float = -math.inf, high: float = math.inf, optional: bool = False) -> float | None:
    text = _raw(msg, name)
    if not text:
        if optional:
            return None
        raise _Fault(f"empty {name}")
    try:
        value = float(text)
    except ValueError:
        raise _Fault(f"{name} not a number") from None
    if not math.isfinite(value):
        raise _Fault(f"non-finite {name}")
    if not low <= value <= high:
        raise _Fault(f"{name} out of range")
    return value


def _signed(msg, value_name: str, dir_name: str, positive: str, negative: str) -> float | None:
    value = _number(msg, value_name, 0.0, 180.0, optional=True)
    if value is None:
        return None
    direction = _raw(msg, dir_name)
    if direction not in (positive, negative):
        raise _Fault(f"{dir_name} not {positive} or {negative}")
    return value if direction == positive else -value


def _position(msg) -> tuple[float, float]:
    lat = _signed_coordinate(msg, "lat", "lat_dir", "N", "S", 90.0)
    lon = _signed_coordinate(msg, "lon", "lon_dir", "E", "W", 180.0)
    return lat, lon


def _signed_coordinate(msg, name: str, dir_name: str, positive: str, negative: str, limit: float) -> float:
    text, direction = _raw(msg, name), _raw(msg, dir_name)
    if not text:
        raise _Fault(f"empty {name}")
    if direction not in (positive, negative):
        raise _Fault(f"{dir_name} not {positive} or {negative}")
    try:
        degrees, minutes = divmod(float(text), 100.0)  # (d)ddmm.mmmm
    except ValueError:
        raise _Fault(f"{name} not a number") from None
    if not math.isfinite(degrees) or minutes >= 60.0 or degrees + minutes / 60.0 > limit:
        raise _Fault(f"{name} out of range")
    value = degrees + minutes / 60.0
    return value if direction == positive else -value


def _time_of_day(msg) -> float | None:
    stamp = getattr(msg, "timestamp", None)
    if isinstance(stamp, datetime.time):
        return stamp.hour * 3600.0 + stamp.minute * 60.0 + stamp.second + stamp.microsecond * 1e-6
    return None


def _gga(msg, config: NmeaConfig) -> tuple[Reading, ...]:
    if "GGA" not in config.fix_sentences:
        return ()
    quality = _number(msg, "gps_qual", 0.0, 9.0)
    if quality not in MEASURED_GGA_QUALITIES:
        raise _Fault("no fix" if quality == 0 else "fix quality not a measurement (estimated, manual or simulated)")
    lat, lon = _position(msg)
    hdop = _number(msg, "horizontal_dil", 0.0, 100.0, optional=True)
    altitude = _number(msg, "altitude", -1e4, 1e5, optional=True)
    separation = _number(msg, "geo_sep", -200.0, 200.0, optional=True)
    height = math.nan if altitude is None or separation is None else altitude + separation
    return (Fix(lat, lon, height, math.nan if hdop is None else hdop, int(quality)),)


def _rmc(msg, config: NmeaConfig) -> tuple[Reading, ...]:
    if _raw(msg, "status") != "A" or _raw(msg, "mode_indicator") == "N":
        raise _Fault("void (status V or mode N)")
    readings: list[Reading] = []
    if "RMC" in config.fix_sentences:
        lat, lon = _position(msg)
        readings.append(Fix(lat, lon, math.nan, math.nan, 1))
    knots = _number(msg, "spd_over_grnd", 0.0, 1000.0, optional=True)  # optional: its fix stands without it
    if "RMC" in config.velocity_sentences and knots is not None:
        readings.append(_velocity(msg, knots * KNOT_MPS, "true_course"))
    return tuple(readings)


def _velocity(msg, speed_mps: float, course_name: str) -> GroundVelocity:
    course = _number(msg, course_name, 0.0, 360.0, optional=True)
    if course is None and speed_mps > STILL_SPEED_MPS:
        raise _Fault(f"empty {course_name}")
    return GroundVelocity(speed_mps, None if course is None else course % 360.0)


def _vtg(msg, config: NmeaConfig) -> tuple[Reading, ...]:
    if "VTG" not in config.velocity_sentences:
        return ()
    if _raw(msg, "faa_mode") == "N":
        raise _Fault("void (mode N)")
    knots = _number(msg, "spd_over_grnd_kts", 0.0, 2000.0, optional=True)
    speed = knots * KNOT_MPS if knots is not None else _number(msg, "spd_over_grnd_kmph", 0.0, 4000.0) / 3.6
    return (_velocity(msg, speed, "true_track"),)


def _hdt(msg, config: NmeaConfig) -> tuple[Reading, ...]:
    return (Heading(_number(msg, "heading", 0.0, 360.0) % 360.0),)


def _hdg(msg, config: NmeaConfig) -> tuple[Reading, ...]:
    magnetic = _number(msg, "heading", 0.0, 360.0)
    deviation = _signed(msg, "deviation", "dev_dir", "E", "W") or 0.0
    variation = _signed(msg, "variation", "var_dir", "E", "W")
    variation = config.magnetic_variation_deg if variation is None else variation
    return (Heading((magnetic + deviation + variation) % 360.0),)


def _mwv(msg, config: NmeaConfig) -> tuple[Reading, ...]:
    reference = _raw(msg, "reference")
    if reference == "T":
        return ()  # the true wind relative to the bow, computed by the instrument: not the apparent wind
    if reference != "R":
        raise _Fault("reference not R or T")
    if _raw(msg, "status") != "A":
        raise _Fault("invalid (status V)")
    angle = _number(msg, "wind_angle", 0.0, 360.0)
    unit = SPEED_UNITS_MPS.get(_raw(msg, "wind_speed_units"))
    if unit is None:
        raise _Fault("wind_speed_units not K, M, N or S")
    return (InstrumentWind(angle % 360.0, _number(msg, "wind_speed", 0.0, 500.0) * unit),)


_READERS = {"GGA": _gga, "RMC": _rmc, "VTG": _vtg, "HDT": _hdt, "HDG": _hdg, "MWV": _mwv}


def _sentence(line: str, config: NmeaConfig):
    """The pynmea2 sentence of ``line``, or the Parsed fault of a line that is none."""
    if len(line) > config.max_line_chars:
        return Parsed(fault="line too long")
    if not line.startswith("$"):
        return Parsed(fault="no sentence (does not start with $)")
    try:
        return pynmea2.parse(line, check=config.require_checksum)
    except pynmea2.ChecksumError as exc:
        return Parsed(fault="no checksum" if "missing" in str(exc) else "bad checksum")
    except pynmea2.SentenceTypeError:
        return Parsed(fault="unknown sentence type")
    except (pynmea2.ParseError, ValueError, TypeError, AttributeError):
        return Parsed(fault="malformed sentence")


def parse_line(line: str, config: NmeaConfig) -> Parsed:
    """The readings of one line (without its line end), or why it is dropped; never raises."""
    msg = _sentence(line, config)
    if isinstance(msg, Parsed):
        return msg
    kind = str(getattr(msg, "sentence_type", "") or "")
    reader = _READERS.get(kind) if hasattr(msg, "name_to_idx") else None
    time_of_day = _time_of_day(msg)
    if reader is None:
        return Parsed(kind, time_of_day_s=time_of_day)  # known to pynmea2, not used here
    try:
        return Parsed(kind, reader(msg, config), time_of_day_s=time_of_day)
    except _Fault as exc:
        return Parsed(kind, fault=str(exc), time_of_day_s=time_of_day)


def checksum(body: str) -> str:
    """``$body*HH`` with NMEA's checksum (the XOR of the characters between ``$`` and ``*``)."""
    value = 0
    for char in body:
        value ^= ord(char)
    return f"${body}*{value:02X}"


def parse_bytes(raw: bytes | None, config: NmeaConfig) -> Parsed | None:
    """``parse_line`` of a line as read (``None``: a line dropped as too long by the splitter); None for a blank
    line, which is nothing."""
    if raw is None:
        return Parsed(fault="line too long")
    try:
        text = raw.decode("ascii").strip()
    except UnicodeDecodeError:
        return Parsed(fault="not ASCII")
    return parse_line(text, config) if text else None
