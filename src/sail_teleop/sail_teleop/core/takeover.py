"""The teacher taking over a robot in trouble, and sailing it until it is clear.

A person who teaches robots keeps an eye on them while they sail alone and takes one over when it heads
for the shore, steers it clear, and gives it back: the frames the teacher sails are demonstrations from
the states the robots themselves get into (HG-DAgger, Kelly et al. 2019: the expert takes control when it
judges the novice unsafe and hands it back once it is safe again). ``Takeover`` is that supervision, by the
scripted teacher's judgement and hands:

- A robot is in trouble when the shore is nearer than ``takeover_lookahead_s`` seconds of sailing at its
  speed, or than ``takeover_min_distance_m``, along any of ``TROUBLE_RAYS`` headings within
  +-``takeover_ahead_deg`` of its bow: what a person sees on the chart.
- A robot is lost when it has come no nearer to its current target (its aim point, within 1 m) for
  ``takeover_no_progress_s``: what a person sees when a boat sails away from where it should go.
- The teacher takes over one robot at a time (one person, one keyboard), only while it is ``allowed`` (its
  own boat anchored), the robot nearest the shore first, then a lost one. It sails that robot with an
  ``Autopilot`` of its own, aimed at the robot's current target, for at least ``takeover_hold_s`` and until
  the robot is out of trouble.

``act`` is called once per frame, after the robots have chosen; it replaces the chosen action of the robot in
control with the teacher's and returns which robots the teacher sailed this frame (the ``taught`` mask the
agent takes with the next frame's states).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from sail_sim.core import Course, WorldConfig
from sail_sim.core.kernels import first_crossing

from sail_teleop.core.autopilot import Autopilot, AutopilotConfig

TROUBLE_RAYS = 5  # headings checked across the bow, evenly from -takeover_ahead_deg to +takeover_ahead_deg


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
def progress_frames(poses, rows, target_index, aims, best, since):
    """Per robot row r: frames since it last came 1 m nearer its target's aim point than ever on this leg
    (``since[r]``, with the nearest so far in ``best[r]``, both restarted when its target changes, in
    ``since``'s last column the target seen)."""
    for r in range(rows.shape[0]):
        b = rows[r]
        i = target_index[b]
        d = math.hypot(poses[b, 0] - aims[i, 0], poses[b, 1] - aims[i, 1])
        if since[r, 1] != i or d < best[r] - 1.0:
            best[r] = d
            since[r, 0] = 0
            since[r, 1] = i
        else:
            since[r, 0] += 1


class Takeover:
    """The teacher's supervision of the robots (see the module docstring); ``act`` once per frame."""

    def __init__(self, course: Course, world_config: WorldConfig, robots, config: AutopilotConfig | None = None):
        self.config = config or AutopilotConfig()
        c = self.config
        self.robots = np.array(sorted(int(b) for b in robots), dtype=np.int64)
        if len(self.robots) == 0:
            raise ValueError("a takeover needs at least one robot to watch")
        self.pilots = {int(b): Autopilot(course, world_config, c) for b in self.robots}
        self.boundary = np.ascontiguousarray(course.boundary)
        self.hold_frames = max(1, round(c.takeover_hold_s * world_config.frame_rate_hz))
        self._limits = (c.takeover_lookahead_s, c.takeover_min_distance_m, math.radians(c.takeover_ahead_deg))
        self._margins = np.zeros(len(self.robots))
        self.no_progress_frames = max(1, round(c.takeover_no_progress_s * world_config.frame_rate_hz))
        self.aims = next(iter(self.pilots.values())).aim_points
        self.best_m = np.full(len(self.robots), np.inf)  # per robot: nearest to its target on this leg
        self.since = np.full((len(self.robots), 2), -1, dtype=np.int64)  # frames without progress, target seen
        self.in_control = -1  # the boat the teacher sails, or -1
        self.held_frames = 0  # frames it has sailed that boat
        self.takeovers = 0  # robots taken over so far
        self.frames_in_control = 0  # frames the teacher sailed a robot so far

    def margins(self, obs) -> np.ndarray:
        """(R,) each watched robot's margin to the shore, metres (negative: in trouble)."""
        shore_margins(obs.pose, obs.velocity_body, self.robots, self.boundary, self._limits, TROUBLE_RAYS,
                      self._margins)
        return self._margins

    def act(self, obs, allowed: bool, actions: np.ndarray, taught: np.ndarray) -> None:
        """Take over, keep or give back a robot for this frame; the teacher's action replaces the robot's own in
        ``actions`` (B,), and ``taught`` (B,) is set to which robots the teacher sailed."""
        taught[:] = False
        progress_frames(obs.pose, self.robots, obs.target_index, self.aims, self.best_m, self.since)
        if not allowed:
            self.in_control = -1
            return
        if self.in_control >= 0 and self.held_frames >= self.hold_frames and \
                not self._in_trouble(self.margins(obs))[self._row(self.in_control)]:
            self.in_control = -1
        if self.in_control < 0:
            margins = self.margins(obs)
            trouble = self._in_trouble(margins) & ~obs.anchored[self.robots]
            if not trouble.any():
                return
            worst = int(np.argmin(np.where(trouble, margins, np.inf)))
            self._take(obs, int(self.robots[worst]))
        b = self.in_control
        actions[b] = self.pilots[b].act(obs, b)
        taught[b] = True
        self.held_frames += 1
        self.frames_in_control += 1

    def _in_trouble(self, margins: np.ndarray) -> np.ndarray:
        """(R,) bool: the shore too near, or no progress for takeover_no_progress_s."""
        return (margins < 0.0) | (self.since[:, 0] >= self.no_progress_frames)

    def restarted(self, boat: int) -> None:
        """The world put ``boat`` at a new start: its progress is measured from there."""
        row = self._row(boat)
        self.best_m[row], self.since[row, 0] = np.inf, 0

    def _row(self, boat: int) -> int:
        return int(np.searchsorted(self.robots, boat))

    def _take(self, obs, boat: int) -> None:
        pilot = self.pilots[boat]
        pilot.reset()
        pilot.target_index = int(obs.target_index[boat])
        self.in_control, self.held_frames = boat, 0
        self.takeovers += 1
        self.restarted(boat)  # the teacher sails the leg anew

    def state(self) -> dict:
        """What the supervision remembers between frames, as JSON values (``restore`` takes them back)."""
        best = [v if math.isfinite(v) else None for v in self.best_m.tolist()]
        return {"in_control": self.in_control, "held_frames": self.held_frames, "takeovers": self.takeovers,
                "frames_in_control": self.frames_in_control, "best_m": best,
                "since": self.since.tolist(),
                "pilots": {str(b): pilot.state() for b, pilot in self.pilots.items()}}

    def restore(self, state: dict) -> None:
        """Undo ``state()``; the caller has checked the values."""
        self.in_control, self.held_frames = int(state["in_control"]), int(state["held_frames"])
        self.takeovers, self.frames_in_control = int(state["takeovers"]), int(state["frames_in_control"])
        self.best_m[:] = [math.inf if v is None else v for v in state["best_m"]]
        self.since[:] = state["since"]
        for b, pilot in self.pilots.items():
            pilot.restore(state["pilots"][str(b)])
