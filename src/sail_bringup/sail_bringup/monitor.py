"""Nodes that watch the graph for the runner: frames, phase, rounds, contacts, rewards, tracks; and for a real
boat's replayed log the referee's rewards, the agent's commands, the rudder's angles and the nodes' faults."""

from __future__ import annotations

import json
from pathlib import Path
import time

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sail_common.clock import frame_of, stamp_ns
from sail_common.description import WorldListener
from sail_common.messages import yaw_of_quaternion
from sail_common.qos import LATCHED, SENSOR, stream_qos
from sail_common.records import REWARD
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64, Float64MultiArray, String, UInt64

TRACK_EVERY_FRAMES = 10
# The replay monitor counts every frame: best effort (it matches the realtime graph's publishers) with a deep queue,
# so a busy runner loses none it was slow to take.
COUNTING = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
COUNTING_COMMANDS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)  # cmd_vel and the rudder's


class Monitor(Node):
    """Counts what the graph reports; the runner prints and saves it. Frame rate and course are the
    world's (its description)."""

    def __init__(self, boats: list[str], teacher_boat: str, mode: str = "lockstep", agent_rows: bool = True,
                 streams: QoSProfile | None = None, **kwargs):
        """``agent_rows``: the summed-reward rows are the agent's (``/sail_agent/summed_reward``); ``streams``: the
        QoS of the boats' event and odom subscriptions (default: the stepping mode's)."""
        super().__init__("sail_monitor", **kwargs)
        self.boats = boats
        self.teacher_boat = teacher_boat
        self.world = WorldListener(self, lambda _description: None)
        self.frame = 0
        self.phase = "?"
        self.phase_changes: list[tuple[int, str]] = []  # (frame seen, phase)
        self.rounds = dict.fromkeys(boats, 0)
        self.contacts = dict.fromkeys(boats, 0)
        self.clean_rounds = dict.fromkeys(boats, 0)  # rounds completed without a contact since the last one
        self._contacts_at_round = dict.fromkeys(boats, 0)
        self.reached = dict.fromkeys(boats, "")  # the name of the target each boat entered last
        self.summed_reward_rows: list[tuple[float, float]] = []
        self.poses = {b: None for b in boats}
        self.tracks = {b: [] for b in boats}
        self._odom_frames = dict.fromkeys(boats, 0)
        self._rate_mark = (time.monotonic(), 0)
        self.create_subscription(Clock, "/clock", self._on_clock, SENSOR)
        self.create_subscription(String, "/sail_agent/phase", self._on_phase, LATCHED)
        if agent_rows:
            self.create_subscription(Float64MultiArray, "/sail_agent/summed_reward", self._on_reward_row, LATCHED)
        for b in boats:
            # Events come on the sim's per-frame QoS (best effort in realtime): the subscription must match it.
            self.create_subscription(String, f"/{b}/event", lambda m, b=b: self._on_event(b, m),
                                     streams or stream_qos(mode))
            self.create_subscription(Odometry, f"/{b}/odom", lambda m, b=b: self._on_odom(b, m), streams or SENSOR)

    def _on_clock(self, msg: Clock) -> None:
        if self.world.description is not None:
            rate = self.world.description.frame_rate_hz
            self.frame = max(self.frame, frame_of(stamp_ns(msg.clock), rate))

    def _on_phase(self, msg: String) -> None:
        if msg.data != self.phase:
            self.get_logger().info(f"phase: {self.phase} -> {msg.data} at frame {self.frame}")
            self.phase_changes.append((self.frame, msg.data))
        self.phase = msg.data

    def _on_reward_row(self, msg: Float64MultiArray) -> None:
        if len(msg.data) == 2 and (not self.summed_reward_rows or msg.data[0] > self.summed_reward_rows[-1][0]):
            self.summed_reward_rows.append((msg.data[0], msg.data[1]))

    def _on_event(self, boat: str, msg: String) -> None:
        kind, _, detail = msg.data.partition(":")
        if kind == "target_reached":
            self.reached[boat] = detail
        elif kind == "round_complete":
            self.rounds[boat] += 1
            self.clean_rounds[boat] += self.contacts[boat] == self._contacts_at_round[boat]
            self._contacts_at_round[boat] = self.contacts[boat]
        elif kind == "boundary_contact":
            self.contacts[boat] += 1

    def _on_odom(self, boat: str, msg: Odometry) -> None:
        p = msg.pose.pose.position
        self.poses[boat] = (p.x, p.y, yaw_of_quaternion(msg.pose.pose.orientation))
        self._odom_frames[boat] += 1
        if self._odom_frames[boat] % TRACK_EVERY_FRAMES == 0:
            self.tracks[boat].append((p.x, p.y))

    def progress_line(self) -> str:
        """One line: frames/s since the last line, phase, rounds and contacts, last summed reward."""
        now = time.monotonic()
        t0, f0 = self._rate_mark
        rate = (self.frame - f0) / max(now - t0, 1e-9)
        self._rate_mark = (now, self.frame)
        boats = "  ".join(f"{b}: {self.rounds[b]} rounds ({self.clean_rounds[b]} clean) {self.contacts[b]} contacts"
                          for b in self.boats)
        reward = (f"summed reward {self.summed_reward_rows[-1][1]:,.0f} at step {self.summed_reward_rows[-1][0]:,.0f}"
                  if self.summed_reward_rows else "summed reward: -")
        return f"[demo] frame {self.frame:>7,}  {rate:6.0f} frames/s  phase {self.phase:<8} {boats}  {reward}"

    def render_scene(self, path: Path) -> None:
        """The course with the boats at their last poses and their tracks (the paper's Fig. 1)."""
        from sail_sim.core import World, world_of
        from sail_sim.render import Tracks, render_scene

        if self.world.description is None:
            self.get_logger().warning(f"no world description received: {path} not drawn")
            return
        config, course = world_of(self.world.description)
        world = World(config, course, boat_names=tuple(self.boats))
        tracks = Tracks(len(self.boats), length=max(1, max(len(t) for t in self.tracks.values())))
        names = list(course.target_names)
        for b, name in enumerate(self.boats):
            if self.poses[name] is not None:
                current = (names.index(self.reached[name]) + 1) % len(names) if self.reached[name] in names else 0
                world.place_boat(b, *self.poses[name], target_index=current)
            tracks.points[b].extend(self.tracks[name])
        render_scene(world, path, tracks, title=f"frame {self.frame:,}, phase {self.phase}",
                     highlight_boats=[self.teacher_boat])


class ReplayMonitor(Monitor):
    """The monitor of one real boat's graph replaying a log (frames and time from the log's ``/clock``): the
    referee's rewards summed per ``window`` frames judged (the summed-reward rows), the agent's commands and
    the rudder's angles counted, the newest odom and command stamps, each node's fault counts
    (``fault_topics``), and the number of lines the replay read once it is done (``done_topic``)."""

    def __init__(self, boat: str, window: int, done_topic: str, fault_topics: list[str], **kwargs):
        super().__init__([boat], boat, mode="realtime", agent_rows=False, streams=COUNTING, **kwargs)
        self.window = window
        self.judged = 0  # rewards heard: frames the referee judged
        self.reward_total = 0.0
        self._window_sum = 0.0
        self.clock_ns = 0  # the newest /clock: the log's time
        self.commands = 0
        self.rudder_angles = 0
        self.newest_odom_ns: int | None = None
        self.newest_command_ns: int | None = None
        self.lines_replayed: int | None = None  # None until the replay is done
        self.faults: dict[str, dict[str, int]] = {}  # fault topic -> its counts
        self.create_subscription(PointCloud2, f"/{boat}/reward", self._on_reward, COUNTING)
        self.create_subscription(TwistStamped, f"/{boat}/cmd_vel", self._on_command, COUNTING_COMMANDS)
        self.create_subscription(Float64, f"/{boat}/rudder/command", self._on_rudder, COUNTING_COMMANDS)
        self.create_subscription(UInt64, done_topic, self._on_done, LATCHED)
        for topic in fault_topics:
            self.create_subscription(String, topic, lambda m, t=topic: self._on_faults(t, m), LATCHED)

    def _on_clock(self, msg: Clock) -> None:
        super()._on_clock(msg)
        self.clock_ns = max(self.clock_ns, stamp_ns(msg.clock))

    def _on_odom(self, boat: str, msg: Odometry) -> None:
        super()._on_odom(boat, msg)
        self.newest_odom_ns = stamp_ns(msg.header.stamp)

    def _on_reward(self, msg: PointCloud2) -> None:
        if REWARD.fault(msg) is not None:
            return
        reward = float(REWARD.values(msg)[0])
        self.judged += 1
        self.reward_total += reward
        self._window_sum += reward
        if self.judged % self.window == 0:
            self.summed_reward_rows.append((self.judged, self._window_sum))
            self._window_sum = 0.0

    def _on_command(self, msg: TwistStamped) -> None:
        self.commands += 1
        self.newest_command_ns = stamp_ns(msg.header.stamp)

    def _on_rudder(self, _msg: Float64) -> None:
        self.rudder_angles += 1

    def _on_done(self, msg: UInt64) -> None:
        self.lines_replayed = msg.data

    def _on_faults(self, topic: str, msg: String) -> None:
        self.faults[topic] = json.loads(msg.data)

    @property
    def answered_last_frame(self) -> bool:
        """Whether the agent's newest command answers the newest odom heard, the frame at the log's newest time."""
        return self.newest_command_ns == self.newest_odom_ns == self.clock_ns
