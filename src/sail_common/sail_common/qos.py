"""Named QoS profiles of the sailing graph, chosen on purpose.

- ``LOCKSTEP``: reliable, keep-last 10. In lockstep the sim waits for answers,
  so a lost message would cost a timeout; a reliable one is sent again instead
  (on a link that loses packets, a frame pays the repair, not the timeout).
- ``SENSOR``: the ROS sensor-data profile (best effort, keep-last 5). In
  realtime a late frame is worth less than the next one.
- ``LATCHED``: reliable, transient-local, keep-last 1, for slowly changing
  things a late joiner must still see (course markers, fault counts).
- ``COMMAND``: reliable, keep-last 10, for commands and key events: a lost
  lockstep answer costs its frame the lockstep timeout, a lost key press is a
  turn never made, and a zero command on shutdown is a safety message. Ten
  keep the answers that arrive while the sim is busy (behind a stalled node, or
  a link that came back) until it takes them; it pairs them by stamp and drops
  the stale ones, counted.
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
# How many frames a lockstep pacer (a recorder) may be behind the newest frame: half the history a lockstep
# publisher keeps, so a reliable writer still holds every message such a reader has not taken.
PACING_WINDOW_FRAMES = LOCKSTEP.depth // 2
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
