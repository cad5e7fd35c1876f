"""A node that watches the graph for the runner: frames, phase, rounds, contacts, rewards, tracks."""

from __future__ import annotations

from pathlib import Path
import time

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sail_common.clock import stamp_ns
from sail_common.description import WorldListener
from sail_common.messages import yaw_of_quaternion
from sail_common.qos import LATCHED, SENSOR, stream_qos
from std_msgs.msg import Float64MultiArray, String

TRACK_EVERY_FRAMES = 10


class Monitor(Node):
    """Counts what the graph reports; the runner prints and saves it. Frame rate and course are the
    world's (its description)."""

    def __init__(self, boats: list[str], teacher_boat: str, mode: str = "lockstep", **kwargs):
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
        self.create_subscription(Float64MultiArray, "/sail_agent/summed_reward", self._on_reward_row, LATCHED)
        for b in boats:
            # Events come on the sim's per-frame QoS (best effort in realtime): the subscription must match it.
            self.create_subscription(String, f"/{b}/event", lambda m, b=b: self._on_event(b, m), stream_qos(mode))
            self.create_subscription(Odometry, f"/{b}/odom", lambda m, b=b: self._on_odom(b, m), SENSOR)

    def _on_clock(self, msg: Clock) -> None:
        if self.world.description is not None:
            rate = self.world.description.frame_rate_hz
            self.frame = max(self.frame, round(stamp_ns(msg.clock) * rate / 1e9))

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


