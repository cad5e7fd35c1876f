"""The ROS-free core of sail_boat: NMEA parsing, line splitting and replay pacing, odometry about the course's
datum, the wind instrument's mounting, the yaw-rate estimate and the rudder's controller."""

from sail_boat.core.lines import LineSplitter, ReplayPacer
from sail_boat.core.nmea import (
    Fix,
    GroundVelocity,
    Heading,
    InstrumentWind,
    NmeaConfig,
    Parsed,
    checksum,
    parse_bytes,
    parse_line,
)
from sail_boat.core.odometry import BoatOdometry, OdomAssembler, OdomConfig
from sail_boat.core.rudder import RudderConfig, RudderController, RudderOutput
from sail_boat.core.wind import WindFrames, WindMount
from sail_boat.core.yaw_rate import YawRateEstimator

__all__ = [
    "BoatOdometry",
    "Fix",
    "GroundVelocity",
    "Heading",
    "InstrumentWind",
    "LineSplitter",
    "NmeaConfig",
    "OdomAssembler",
    "OdomConfig",
    "Parsed",
    "ReplayPacer",
    "RudderConfig",
    "RudderController",
    "RudderOutput",
    "WindFrames",
    "WindMount",
    "YawRateEstimator",
    "checksum",
    "parse_bytes",
    "parse_line",
]
