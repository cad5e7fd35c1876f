"""Sim-clock stamps: frame ``k`` of a world at ``rate_hz`` happens at ``k / rate_hz`` s."""

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000


def frame_stamp(frame: int, rate_hz: float) -> Time:
    """The stamp of frame ``frame``, exact in integer nanoseconds."""
    ns = round(frame * NS_PER_S / rate_hz)
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def frame_of(ns: int, rate_hz: float) -> int:
    """The frame whose stamp is ``ns`` nanoseconds (``frame_stamp``'s inverse, to the nearest frame)."""
    return round(ns * rate_hz / NS_PER_S)


def stamp_ns(stamp: Time) -> int:
    """A header stamp as integer nanoseconds (a hashable key for pairing messages)."""
    return stamp.sec * NS_PER_S + stamp.nanosec
