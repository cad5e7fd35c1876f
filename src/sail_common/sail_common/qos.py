"""Named QoS profiles of the sailing graph, chosen on purpose.

- ``LOCKSTEP``: reliable, keep-last 10. In lockstep the sim waits for answers,
  so a lost message would cost a timeout; reliability costs little on loopback.
- ``SENSOR``: the ROS sensor-data profile (best effort, keep-last 5). In
  realtime a late frame is worth less than the next one.
- ``LATCHED``: reliable, transient-local, keep-last 1, for slowly changing
  things a late joiner must still see (course markers, fault counts).
- ``COMMAND``: reliable, keep-last 1: only the newest command matters, and it
  must not be dropped (a zero command on shutdown is a safety message).
- ``SERVICE``: reliable, keep-last 1000, for both ends of every service (the
  sim's ``set_anchored`` and ``reset``, the agent's clients). A service's
  request reader and response writer keep its history depth: with ROS's
  default of 10, the eleventh request queued before the executor takes one
  (rclpy takes one request per service per wait, and a lockstep sim waits
  with dozens of messages ready) replaces the oldest, whose caller never gets
  a reply; a client's response reader loses replies the same way.
"""

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

LOCKSTEP = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
SENSOR = qos_profile_sensor_data
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

SERVICE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

STEPPING_MODES = ("realtime", "lockstep")


def stream_qos(mode: str) -> QoSProfile:
    """The QoS of per-frame streams (scans, wind, state, reward, odom) in a stepping mode."""
    if mode == "lockstep":
        return LOCKSTEP
    if mode == "realtime":
        return SENSOR
    raise ValueError(f"unknown stepping mode {mode!r}; expected one of {STEPPING_MODES}")
