"""What bench_graph watches of a running graph, from nodes of its own.

- ``GraphCounts``: the sim's latest stepping counts from ``/diagnostics`` and the agent's latest
  fault counts from ``/sail_agent/input_faults`` (a few messages a second: it costs the graph nothing).
- ``FrameTimes``: the monotonic arrival time of every frame on ``/clock`` (the frame rate is the
  world's, from ``/world_description``), and one robot's latency from its ``odom`` to the
  ``cmd_vel`` answering it: the command answering frame k carries frame k's stamp, so the two are
  paired by stamp.
"""

from __future__ import annotations

import json
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sail_common.clock import frame_of, stamp_ns
from sail_common.description import WorldListener
from sail_common.qos import COMMAND, LATCHED, SENSOR
from std_msgs.msg import String

AGENT = "/sail_agent"
SIM_STATUS = "sail_sim:"  # the sim's status on /diagnostics is named so
ODOM_KEPT = 400  # odom arrivals kept for pairing (10 s of frames): a command answers a recent frame


def count_of(counts: dict[str, int], prefix: str = "", suffix: str = "") -> int:
    """The sum of the counts whose key starts with ``prefix`` and ends with ``suffix``."""
    return sum(v for k, v in counts.items() if k.startswith(prefix) and k.endswith(suffix))


class GraphCounts(Node):
    """The sim's /diagnostics values and the agent's ~/input_faults, latest of each (key -> int)."""

    def __init__(self, **kwargs):
        super().__init__("bench_graph_counts", **kwargs)
        self.sim: dict[str, int] = {}
        self.agent: dict[str, int] = {}
        self.sim_reports = 0
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.create_subscription(String, f"{AGENT}/input_faults", self._on_agent_faults, LATCHED)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith(SIM_STATUS):
                self.sim = {kv.key: int(kv.value) for kv in status.values}
                self.sim_reports += 1

    def _on_agent_faults(self, msg: String) -> None:
        self.agent = json.loads(msg.data)


class FrameTimes(Node):
    """Frames on /clock and one robot's odom-to-command latency, stamped with the monotonic clock."""

    def __init__(self, robot: str = "robot1", **kwargs):
        super().__init__("bench_graph_frames", **kwargs)
        self.world = WorldListener(self, lambda _description: None)
        self.frames: list[tuple[int, float]] = []  # (frame, arrival): the newest only, all while recording
        self.recording = False
        self._stopped = False  # after a recording: its window stays as it was
        self.commands = 0
        self.latencies_s: list[float] = []  # recorded commands, paired with their frame's odom
        self.unpaired = 0  # recorded commands whose frame's odom did not arrive here (best effort)
        self._odom_arrivals: dict[int, float] = {}
        self.create_subscription(Clock, "/clock", self._on_clock, SENSOR)
        self.create_subscription(Odometry, f"/{robot}/odom", self._on_odom, SENSOR)
        self.create_subscription(TwistStamped, f"/{robot}/cmd_vel", self._on_cmd, COMMAND)

    def record(self) -> None:
        """Keep every frame and every command's latency from now on."""
        self.frames.clear()
        self.recording = True

    def stop(self) -> None:
        """End the recording: what arrives from now on changes nothing."""
        self.recording = False
        self._stopped = True

    @property
    def frame(self) -> int:
        """The newest frame published, -1 before the first."""
        return self.frames[-1][0] if self.frames else -1

    def _on_clock(self, msg: Clock) -> None:
        if self.world.description is None or self._stopped:
            return
        now = time.monotonic()
        frame = frame_of(stamp_ns(msg.clock), self.world.description.frame_rate_hz)
        if not self.frames or frame > self.frames[-1][0]:
            if self.recording or not self.frames:
                self.frames.append((frame, now))
            else:
                self.frames[-1] = (frame, now)

    def _on_odom(self, msg: Odometry) -> None:
        self._odom_arrivals[stamp_ns(msg.header.stamp)] = time.monotonic()
        if len(self._odom_arrivals) > ODOM_KEPT:
            del self._odom_arrivals[next(iter(self._odom_arrivals))]  # the oldest arrival

    def _on_cmd(self, msg: TwistStamped) -> None:
        now = time.monotonic()
        self.commands += 1
        if not self.recording:
            return
        arrival = self._odom_arrivals.get(stamp_ns(msg.header.stamp))
        if arrival is None:
            self.unpaired += 1
        else:
            self.latencies_s.append(now - arrival)
