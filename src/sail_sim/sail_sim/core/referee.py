"""The world's referee for boats it does not sail: rewards and events from each boat's observed poses.

``referee_node`` judges boats whose world is not a ``World`` here (a real boat's drivers, or
sim_node with ``publish_referee`` false) with the sim's own referee: ``kernels.referee_kernel``
calls ``kernels.referee_frame``, which ``World.step`` calls, so there is one set of rules
(``World``'s docstring). ``Referee`` keeps per boat what the sim keeps (current target, rounds,
contact and stall latches) and the boat's previous position; what the physics knew of a frame
is read off the poses:

- the move is from the previous position to this one; a contact is a move that meets the
  boundary, or a boat stopped dead (zero body velocity) where the sim leaves one after a contact:
  within the contact margin of the boundary, or with ``contact_resets_to_start`` at its start;
- the frame was sailed in the true wind of the frame it started from (the sim steps with the wind
  it published with that frame): ``TrueWinds.at(previous stamp)``;
- an anchored (held) boat gets reward 0 and no events, its latches unchanged.

A boat's first pose gets reward 0 and no events, as the sim's frame 0.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from sail_sim.core import kernels
from sail_sim.core.config import WorldConfig
from sail_sim.core.course import Course
from sail_sim.core.world import EVENT_NAMES


def wire_events(names: list[str], target_names: Sequence[str], current_target: int) -> list[str]:
    """Event names as ``event`` carries them: ``target_reached:<target>`` names the target reached, the one
    before ``current_target`` (the current one after the frame)."""
    if names and names[0] == EVENT_NAMES[0]:
        names[0] = f"{EVENT_NAMES[0]}:{target_names[(current_target - 1) % len(target_names)]}"
    return names


class Referee:
    """The sim's referee on each boat's stream of observed poses (see the module docstring)."""

    def __init__(self, config: WorldConfig, course: Course, boat_names: Sequence[str]):
        self.config = config
        self.course = course
        self.boat_names = tuple(boat_names)
        n = len(self.boat_names)
        self._physics = config.physics()
        self._polygons, self._offsets = course.packed_polygons
        self._starts = course.start_poses(n)
        self._istate = np.zeros((n, kernels.N_ISTATE), dtype=np.int64)
        self._events = np.zeros((kernels.N_EVENTS, n), dtype=np.bool_)
        self._previous: list[tuple[float, float] | None] = [None] * n

    def reset(self) -> None:
        """Every boat as at the start of a world: first target, no latches, no rounds, no previous pose."""
        self._istate[...] = 0
        self._previous = [None] * len(self._previous)

    @property
    def target_index(self) -> np.ndarray:
        """(B,) int: each boat's current target."""
        return self._istate[:, kernels.I_TARGET].copy()

    @property
    def rounds_completed(self) -> np.ndarray:
        """(B,) int: rounds completed since the last reset."""
        return self._istate[:, kernels.I_ROUNDS].copy()

    def judge(self, b: int, pose: tuple[float, float, float], velocity_body: tuple[float, float],
              true_wind: tuple[float, float], held: bool) -> tuple[float, list[str]]:
        """Boat ``b``'s reward and wire events for the frame that ended at ``pose`` (x m, y m, yaw rad in map)
        with ``velocity_body`` (surge, sway m/s), sailed in ``true_wind`` (air velocity in map, m/s) while
        ``held`` (anchored) or not. The inputs must be finite."""
        previous, self._previous[b] = self._previous[b], (pose[0], pose[1])
        if previous is None:
            return 0.0, []
        self._istate[b, kernels.I_ANCHORED] = 1 if held else 0
        self._events[:, b] = False
        frame = (previous[0], previous[1], float(pose[0]), float(pose[1]), float(pose[2]), float(velocity_body[0]),
                 float(velocity_body[1]), float(true_wind[0]), float(true_wind[1]))
        reward = kernels.referee_kernel(self._istate, b, frame, self._polygons, self._offsets, self._starts,
                                        self._physics, self._events)
        names = [name for e, name in enumerate(EVENT_NAMES) if self._events[e, b]]
        return float(reward), wire_events(names, self.course.target_names, int(self._istate[b, kernels.I_TARGET]))


class TrueWinds:
    """The true wind of the newest ``keep`` frames by stamp (ns), from a stream in stamp order; ``at(stamp)``
    is the newest stamped at or before ``stamp``, else ``default`` (the world's configured true wind)."""

    def __init__(self, default: Sequence[float], keep: int = 64):
        self.default = (float(default[0]), float(default[1]))
        self.keep = keep
        self._by_stamp: OrderedDict[int, tuple[float, float]] = OrderedDict()

    def add(self, stamp: int, wind: tuple[float, float]) -> None:
        self._by_stamp[stamp] = wind
        self._by_stamp.move_to_end(stamp)
        while len(self._by_stamp) > self.keep:
            self._by_stamp.popitem(last=False)

    def at(self, stamp: int) -> tuple[float, float]:
        wind = self._by_stamp.get(stamp)
        if wind is not None:
            return wind
        older = [s for s in self._by_stamp if s <= stamp]
        return self._by_stamp[max(older)] if older else self.default

    def clear(self) -> None:
        self._by_stamp.clear()



def compile_referee(config: WorldConfig, course: Course) -> None:
    """Compile (or load from numba's cache) the referee's kernel, on a scratch boat at the first start."""
    scratch = Referee(config, course, ("scratch",))
    x, y, yaw = (float(v) for v in course.starts[0])
    wind = TrueWinds(config.true_wind_map()).default
    for _ in range(2):  # the first pose only sets the previous one
        scratch.judge(0, (x, y, yaw), (0.0, 0.0), wind, False)
