"""Each boat's state, reward and odom of a frame, paired by stamp into the arrays of ``SharedAgent.step``.

One ``sail_common.frames.FrameAssembler`` over the parts (boat index, kind), kinds ``state``,
``reward`` and ``odom`` (and ``takeover``, the teacher's takeover record, for the robots a teacher
watches), keeps incomplete frames: a frame is released when all its parts have
come, when a newer frame is released, when ``timeout_s`` of the injected clock has passed since
its first part, or when more than ``capacity`` frames are open. A boat is present in a frame
when its three parts came and are valid (a robot whose takeover record is missing or malformed is
left to the agent); a malformed message (its fault is given, or its value
is not finite or of the wrong length) is an invalid part, so its frame still completes early.
Frames are bounded by ``sail_common.frames.FRAME_WINDOW_NS`` around the current one: a part far
ahead or behind is dropped, and once frames outside the window complete ``FOLLOW_AFTER`` times in
a row (the sim restarted) the pairing follows them; the first such frame comes with
``after_jump``, so that no transition is made across the break.
Every dropped or missing input is reported through ``on_fault(topic, fault)``: ``<boat>/<kind>``
with the fault, ``late``, ``duplicate``, ``stamp far ahead`` or ``stamp far behind``; ``frame``
with ``went on without <boats>`` or ``mispaired`` (a part whose own stamp is not its frame's).
Pure Python and numpy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
from sail_common.frames import AHEAD, BEHIND, DUPLICATE, FRAME_WINDOW_NS, LATE, Frame, FrameAssembler

from sail_agent.core.actions import STRAIGHT, action_of_yaw_rate
from sail_agent.core.takeover import NO_TEACHER

KINDS = ("state", "reward", "odom")
# The pairing's drops reported under the part's topic.
DROPS = {LATE: "late", DUPLICATE: "duplicate", AHEAD: "stamp far ahead", BEHIND: "stamp far behind"}


class FrameInput(NamedTuple):
    """One frame's inputs, in boat order, for ``SharedAgent.step(states, rewards, applied, present)``."""

    stamp: int            # the frame's stamp, integer ns
    states: np.ndarray    # (B, D) float64; zeros for absent boats
    rewards: np.ndarray   # (B,) float64; 0 for absent boats
    applied: np.ndarray   # (B,) int64 action applied during the last frame; STRAIGHT for absent boats
    present: np.ndarray   # (B,) bool
    after_jump: bool = False  # the first frame after the stamps jumped (a restarted sim): nothing spans it
    teacher_actions: np.ndarray | None = None  # (B,) int64 the teacher's action for a robot it sails, else -1


def mispaired(frame: Frame) -> bool:
    """Whether a part of ``frame`` carries a stamp of its own other than the frame's."""
    return any(stamp != frame.stamp for stamp, _ in frame.parts.values())


class FrameInputs:
    """Pairs the boats' messages by stamp; ``state``, ``reward``, ``odom`` and ``poll`` return released frames."""

    def __init__(self, boat_names: Sequence[str], state_size: int, turn_rate_radps: float,
                 clock: Callable[[], float], timeout_s: float, on_fault: Callable[[str, str], None],
                 takeover_boats: Sequence[int] = ()):
        self.boat_names = tuple(boat_names)
        self.state_size = int(state_size)
        self.turn_rate_radps = float(turn_rate_radps)
        self._on_fault = on_fault
        self.takeover_boats = tuple(sorted(int(b) for b in takeover_boats))
        parts = [(i, kind) for i in range(len(self.boat_names)) for kind in KINDS]
        parts += [(i, "takeover") for i in self.takeover_boats]
        self.assembler = FrameAssembler(parts, clock, timeout_s=timeout_s, keep_incomplete=True,
                                        window_ns=FRAME_WINDOW_NS)

    def state(self, boat: int, stamp: int, values, fault: str | None = None) -> list[FrameInput]:
        """Boat ``boat``'s state for frame ``stamp`` (``fault``: why its message is malformed, values unused)."""
        if fault is None:
            x = np.asarray(values, dtype=np.float64)
            if x.shape != (self.state_size,):
                fault = f"{x.size} values, expected {self.state_size}"
            elif not np.all(np.isfinite(x)):
                fault = "non-finite value"
        return self._offer(boat, "state", stamp, None if fault else x, fault)

    def reward(self, boat: int, stamp: int, reward: float, fault: str | None = None) -> list[FrameInput]:
        """Boat ``boat``'s reward of the frame that ended at ``stamp``."""
        if fault is None and not np.isfinite(reward):
            fault = "non-finite reward"
        return self._offer(boat, "reward", stamp, None if fault else float(reward), fault)

    def odom(self, boat: int, stamp: int, yaw_rate_radps: float, fault: str | None = None) -> list[FrameInput]:
        """Boat ``boat``'s odom of frame ``stamp``: the yaw rate applied during the last frame gives its action."""
        if fault is None and not np.isfinite(yaw_rate_radps):
            fault = "non-finite yaw rate"
        action = None if fault else action_of_yaw_rate(yaw_rate_radps, self.turn_rate_radps)
        return self._offer(boat, "odom", stamp, action, fault)

    def takeover(self, boat: int, stamp: int, in_control: float, yaw_rate_radps: float,
                 fault: str | None = None) -> list[FrameInput]:
        """The teacher's takeover record of robot ``boat`` for frame ``stamp``: whether it sails the robot, and
        with what yaw rate."""
        if fault is None and not (np.isfinite(yaw_rate_radps) and in_control in (0.0, 1.0)):
            fault = "in_control not 0 or 1, or a non-finite yaw rate"
        action = NO_TEACHER if fault or not in_control else action_of_yaw_rate(yaw_rate_radps, self.turn_rate_radps)
        return self._offer(boat, "takeover", stamp, None if fault else action, fault)

    def restart(self) -> list[FrameInput]:
        """A sim (re)started the world: the frames of its that came before the news (``FrameAssembler.restart``)."""
        return self._inputs(self.assembler.restart())

    def poll(self) -> list[FrameInput]:
        """Frames whose timeout has run out (call it often, from a steady-clock timer)."""
        return self._inputs(self.assembler.poll())

    def _offer(self, boat: int, kind: str, stamp: int, value, fault: str | None) -> list[FrameInput]:
        topic = f"{self.boat_names[boat]}/{kind}"
        if fault is not None:
            self._on_fault(topic, fault)
        counts = self.assembler.counts
        before = {kind: counts[kind] for kind in DROPS}
        frames = self.assembler.offer(stamp, (boat, kind), (stamp, value))
        for drop, fault in DROPS.items():
            if counts[drop] > before[drop]:
                self._on_fault(topic, fault)
        return self._inputs(frames)

    def _inputs(self, frames: list[Frame]) -> list[FrameInput]:
        return [self._input(frame) for frame in frames]

    def _input(self, frame: Frame) -> FrameInput:
        n = len(self.boat_names)
        states = np.zeros((n, self.state_size))
        rewards = np.zeros(n)
        applied = np.full(n, STRAIGHT, dtype=np.int64)
        present = np.zeros(n, dtype=np.bool_)
        if mispaired(frame):
            self._on_fault("frame", "mispaired")
        for i in range(n):
            parts = [frame.parts.get((i, kind), (None, None))[1] for kind in KINDS]
            if all(p is not None for p in parts):
                states[i], rewards[i], applied[i] = parts
                present[i] = True
        if not present.all():
            missing = ", ".join(self.boat_names[i] for i in np.flatnonzero(~present))
            self._on_fault("frame", f"went on without {missing}")
        return FrameInput(frame.stamp, states, rewards, applied, present, frame.after_jump, self._teacher(frame))

    def _teacher(self, frame: Frame) -> np.ndarray | None:
        """(B,) the teacher's actions of the frame's takeover records (-1: none), None when no robot is watched."""
        if not self.takeover_boats:
            return None
        actions = np.full(len(self.boat_names), NO_TEACHER, dtype=np.int64)
        missing = []
        for i in self.takeover_boats:
            value = frame.parts.get((i, "takeover"), (None, None))[1]
            if value is None:
                missing.append(self.boat_names[i])
            else:
                actions[i] = value
        if missing:
            self._on_fault("frame", f"went on without the takeover of {', '.join(missing)}")
        return actions
