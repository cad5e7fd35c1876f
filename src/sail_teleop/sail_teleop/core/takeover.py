"""The teacher taking over a robot in trouble, and sailing it until it is clear.

A person who teaches robots keeps an eye on them while they sail alone and takes one over when it heads
for the shore or goes astray, steers it, and gives it back: the frames the teacher sails are demonstrations
from the states the robots themselves get into (HG-DAgger, Kelly et al. 2019: the expert takes control when
it judges the novice unsafe and hands it back once it is safe again). ``Takeover`` is that supervision, by the
scripted teacher's judgement and hands:

- A robot is in trouble when the shore is nearer than ``takeover_lookahead_s`` seconds of sailing at its
  speed, or than ``takeover_min_distance_m``, along any of ``TROUBLE_RAYS`` headings within
  +-``takeover_ahead_deg`` of its bow: what a person sees on the chart.
- A robot is astray when it has not come ``takeover_progress_m`` nearer to its current target (its aim point)
  within ``takeover_no_progress_s``: what a person sees when a boat sails away from where it should go, circles,
  or dawdles. Each robot's
  current target is followed from its poses as the referee does (on to the next once inside the current
  one), so the supervision needs nothing but the robots' odometry, the wind and the course.
- The teacher takes one robot at a time (one person, one keyboard), the one nearest the shore first, and
  sails it with an ``Autopilot`` of its own, aimed at that robot's target, for at least ``takeover_hold_s``
  and until it is out of trouble.

``propose`` is called once per frame with every boat's observation and says which robot the teacher sails
this frame and how; whoever runs the schedule takes the offer only while the teacher's own boat is anchored
(the agent's ANCHOR phase) and then learns those frames as the teacher's. The supervision itself runs on in
every phase, so its state depends on the robots' poses alone.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from sail_sim.core import Course, WorldConfig
from sail_sim.core.kernels import first_crossing, point_in_polygon

from sail_teleop.core.autopilot import Autopilot, AutopilotConfig

TROUBLE_RAYS = 5  # headings checked across the bow, evenly from -takeover_ahead_deg to +takeover_ahead_deg
NOBODY = (-1, -1)


class Sighting(NamedTuple):
    """What the supervision sees of every boat at a frame (a ``sail_sim.core.Observation`` is one too)."""

    pose: np.ndarray  # (B, 3) x m, y m, yaw rad in map
    velocity_body: np.ndarray  # (B, 2) surge, sway m/s
    true_wind_map: np.ndarray  # (2,) air velocity in map, m/s


@numba.njit(cache=True)
def shore_margins(poses, velocities, rows, boundary, limits, n_rays, margins):
    """Per robot row r of ``rows``: the free distance to the shore along ``n_rays`` headings across its bow,
    less the distance it needs, into ``margins[r]`` (negative: in trouble); ``limits`` is (lookahead s, least
    distance m, half angle across the bow rad): it needs lookahead x speed, at least the least distance."""
    lookahead_s, min_distance_m, ahead_rad = limits
    reach = 0.0
    for k in range(boundary.shape[0]):
        reach = max(reach, abs(boundary[k, 0]) + abs(boundary[k, 1]))
    reach = 4.0 * reach + 1.0
    for r in range(rows.shape[0]):
        b = rows[r]
        x, y, yaw = poses[b, 0], poses[b, 1], poses[b, 2]
        speed = math.sqrt(velocities[b, 0] ** 2 + velocities[b, 1] ** 2)
        need = max(min_distance_m, lookahead_s * speed)
        free = np.inf
        for i in range(n_rays):
            heading = yaw + ahead_rad * (2.0 * i / (n_rays - 1) - 1.0) if n_rays > 1 else yaw
            s = first_crossing(x, y, x + reach * math.cos(heading), y + reach * math.sin(heading), boundary)
            if s <= 1.0:
                free = min(free, s * reach)
        margins[r] = free - need


@numba.njit(cache=True)
def follow_and_progress(poses, rows, targets, aims, progress_m, target, mark, since):
    """Per robot row r of ``rows``: on to its next target once inside its current one (``target[r]``; ``targets``
    is ``Course.packed_targets``: vertices and offsets), then
    the frames since it last came ``progress_m`` nearer that target's aim point (``since[r]``, counted from the
    distance ``mark[r]``, which starts anew with each leg and with each such progress)."""
    verts, offsets = targets
    n_targets = offsets.shape[0] - 1
    for r in range(rows.shape[0]):
        b = rows[r]
        x, y = poses[b, 0], poses[b, 1]
        i = target[r]
        if point_in_polygon(x, y, verts, offsets[i], offsets[i + 1]):
            i = (i + 1) % n_targets
            target[r] = i
            mark[r] = np.inf
        d = math.hypot(x - aims[i, 0], y - aims[i, 1])
        if d <= mark[r] - progress_m or mark[r] == np.inf:
            mark[r] = d
            since[r] = 0
        else:
            since[r] += 1


@numba.njit(cache=True)
def watch(obs_arrays, rows, chart, limits, memory, no_progress_frames, current):
    """One frame of the supervision's judgement: follow every robot's target and progress, and its margin to the
    shore. ``obs_arrays`` is (poses, body velocities), ``chart`` (boundary, packed targets, aim points),
    ``limits`` the shore limits of ``shore_margins``, the progress needed (m) and the jump (m) that means the world
    put the boat elsewhere (a restart or a contact's reset: its progress is measured anew from there),
    ``memory`` (target, mark, since, margins, last position). Returns (whether row ``current`` is in trouble, the
    row in trouble nearest the shore or -1)."""
    poses, velocities = obs_arrays
    boundary, targets, aims = chart
    target, mark, since, margins, last_xy = memory
    for r in range(rows.shape[0]):
        x, y = poses[rows[r], 0], poses[rows[r], 1]
        if (x - last_xy[r, 0]) ** 2 + (y - last_xy[r, 1]) ** 2 > limits[4] ** 2:
            mark[r] = np.inf
        last_xy[r, 0], last_xy[r, 1] = x, y
    follow_and_progress(poses, rows, targets, aims, limits[3], target, mark, since)
    shore_margins(poses, velocities, rows, boundary, limits[:3], TROUBLE_RAYS, margins)
    worst = -1
    current_trouble = False
    for r in range(rows.shape[0]):
        trouble = margins[r] < 0.0 or since[r] >= no_progress_frames
        if trouble and (worst < 0 or margins[r] < margins[worst]):
            worst = r
        if r == current:
            current_trouble = trouble
    return current_trouble, worst


class Takeover:
    """The teacher's supervision of the robots (see the module docstring); ``propose`` once per frame."""

    def __init__(self, course: Course, world_config: WorldConfig, robots, config: AutopilotConfig | None = None,
                 make_pilot=None):
        self.config = config or AutopilotConfig()
        c = self.config
        self.robots = np.array(sorted(int(b) for b in robots), dtype=np.int64)
        if len(self.robots) == 0:
            raise ValueError("a takeover needs at least one robot to watch")
        # The hands that sail a robot taken over: ``make_pilot(robot)``, called as Autopilot (default: one).
        make_pilot = make_pilot or (lambda robot: Autopilot(course, world_config, c))
        self.pilots = {int(b): make_pilot(int(b)) for b in self.robots}
        self._rows = {int(b): row for row, b in enumerate(self.robots)}
        self.boundary = np.ascontiguousarray(course.boundary)
        self.targets = course.packed_targets
        self.aims = next(iter(self.pilots.values())).aim_points
        rate = world_config.frame_rate_hz
        self.hold_frames = max(1, round(c.takeover_hold_s * rate))
        self.no_progress_frames = max(1, round(c.takeover_no_progress_s * rate))
        self._limits = np.array([c.takeover_lookahead_s, c.takeover_min_distance_m, math.radians(c.takeover_ahead_deg),
                                 c.takeover_progress_m, c.reset_jump_m])
        n = len(self.robots)
        self._margins = np.zeros(n)
        self.target = np.zeros(n, dtype=np.int64)  # per robot: its current target, followed from its poses
        self.mark_m = np.full(n, np.inf)  # per robot: its distance to that target when it last made progress
        self.since = np.zeros(n, dtype=np.int64)  # per robot: frames since then
        self.last_xy = np.full((n, 2), np.nan)  # per robot: its position at the last frame
        self._chart = (self.boundary, self.targets, self.aims)
        self._memory = (self.target, self.mark_m, self.since, self._margins, self.last_xy)
        self.in_control = -1  # the boat the teacher sails, or -1
        self.held_frames = 0  # frames it has sailed that boat
        self.takeovers = 0  # takeovers whose frames were taken (``accepted``)
        self.frames_in_control = 0  # frames taken

    def margins(self, obs) -> np.ndarray:
        """(R,) each watched robot's margin to the shore, metres (negative: in trouble)."""
        shore_margins(obs.pose, obs.velocity_body, self.robots, self.boundary, self._limits[:3], TROUBLE_RAYS,
                      self._margins)
        return self._margins

    def in_trouble(self, obs) -> np.ndarray:
        """(R,) bool: the shore too near, or no progress for takeover_no_progress_s."""
        return (self.margins(obs) < 0.0) | (self.since >= self.no_progress_frames)

    def propose(self, obs) -> tuple[int, int]:
        """(boat, action) the teacher sails this frame, or (-1, -1); ``obs`` has every boat's pose,
        body velocity and the true wind (an Observation or a ``Sighting``)."""
        current = self._row(self.in_control) if self.in_control >= 0 else -1
        current_trouble, worst = watch((obs.pose, obs.velocity_body), self.robots, self._chart, self._limits,
                                       self._memory, self.no_progress_frames, current)
        if current >= 0 and self.held_frames >= self.hold_frames and not current_trouble:
            self.in_control = -1
        if self.in_control < 0:
            if worst < 0:
                return NOBODY
            self._take(int(self.robots[worst]))
        b = self.in_control
        self.held_frames += 1
        return b, self.pilots[b].act(obs, b)

    def accepted(self, boat: int, new: bool) -> None:
        """The frame proposed for ``boat`` was sailed by the teacher (counted; ``new``: the last frame was not)."""
        self.takeovers += int(new)
        self.frames_in_control += 1

    def _row(self, boat: int) -> int:
        return self._rows[boat]

    def _take(self, boat: int) -> None:
        row = self._row(boat)
        pilot = self.pilots[boat]
        pilot.reset()
        pilot.target_index = int(self.target[row])
        self.in_control, self.held_frames = boat, 0
        self.mark_m[row], self.since[row] = np.inf, 0  # the teacher sails the leg anew

    def state(self) -> dict:
        """What the supervision remembers between frames, as JSON values (``restore`` takes them back)."""
        return {"in_control": self.in_control, "held_frames": self.held_frames, "takeovers": self.takeovers,
                "frames_in_control": self.frames_in_control, "target": self.target.tolist(),
                "mark_m": [v if math.isfinite(v) else None for v in self.mark_m.tolist()],
                "since": self.since.tolist(),
                "last_xy": [None if math.isnan(row[0]) else row for row in self.last_xy.tolist()],
                "pilots": {str(b): pilot.state() for b, pilot in self.pilots.items()}}

    def restore(self, state: dict) -> None:
        """Undo ``state()``; the caller has checked the values."""
        self.in_control, self.held_frames = int(state["in_control"]), int(state["held_frames"])
        self.takeovers, self.frames_in_control = int(state["takeovers"]), int(state["frames_in_control"])
        self.target[:] = state["target"]
        self.mark_m[:] = [math.inf if v is None else v for v in state["mark_m"]]
        self.since[:] = state["since"]
        self.last_xy[:] = [(math.nan, math.nan) if row is None else row for row in state["last_xy"]]
        for b, pilot in self.pilots.items():
            pilot.restore(state["pilots"][str(b)])


def compile_kernels(course: Course, world_config: WorldConfig, config: AutopilotConfig | None = None) -> None:
    """Compile (or load from numba's cache) the supervision's kernels and its pilot's on a scratch ``Takeover``
    of one robot at the course's first start, astray so that the teacher takes it: no frame waits for numba."""
    scratch = Takeover(course, world_config, [0], config)
    scratch.since[:] = scratch.no_progress_frames
    pose = np.array([course.starts[0]], dtype=np.float64)
    scratch.propose(Sighting(pose, np.zeros((1, 2)), world_config.true_wind_map()))
